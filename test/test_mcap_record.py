"""Recorder and reader: every message comes back equal, in order, with its time; the bag is a
rosbag2 bag directory (metadata.yaml next to a valid MCAP file) that an independent reader, the
rosbags library, opens and decodes; action feedback is recorded; a topic that cannot be recorded
makes the recorder fail loudly; a recorder killed with SIGKILL leaves a readable file whose
metadata ``bag reindex`` rebuilds."""
import os
import signal
import time

import numpy as np
from mcap.reader import make_reader
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
import yaml
from std_msgs.msg import Float64MultiArray

from contact_aware_bringup import bag
from contact_aware_bringup.msgdefs import definition
from contact_aware_msgs.action import ExecuteTrajectory
from contact_aware_msgs.msg import Contact, ContactArray

from test.bag_helpers import rosbags_read


def test_definitions_include_dependencies():
    d = definition("contact_aware_msgs/ContactArray")
    assert d.startswith("std_msgs/Header header\nContact[] contacts")
    for dep in ("MSG: std_msgs/msg/Header", "MSG: contact_aware_msgs/msg/Contact",
                "MSG: builtin_interfaces/msg/Time", "MSG: geometry_msgs/msg/Point"):
        assert dep in d


def test_definition_of_an_action_feedback_message():
    d = definition("contact_aware_msgs/action/ExecuteTrajectory_FeedbackMessage")
    assert d.startswith("unique_identifier_msgs/UUID goal_id\n"
                        "contact_aware_msgs/ExecuteTrajectory_Feedback feedback\n")
    assert "MSG: contact_aware_msgs/msg/ExecuteTrajectory_Feedback\nfloat64 progress" in d
    assert "MSG: unique_identifier_msgs/msg/UUID" in d


TOPICS = ["/rec/joint_states", "/rec/commands", "/rec/contacts"]


def _publishers(probe):
    return (probe.node.create_publisher(JointState, TOPICS[0], 10),
            probe.node.create_publisher(Float64MultiArray, TOPICS[1], 10),
            probe.node.create_publisher(ContactArray, TOPICS[2], 10))


def _publish(pubs, n):
    js_pub, cmd_pub, c_pub = pubs
    sent = {"/rec/joint_states": [], "/rec/commands": [], "/rec/contacts": []}
    for i in range(n):
        js = JointState(name=[f"j{k}" for k in range(7)], position=[0.01 * i + k for k in range(7)])
        js.header.stamp.sec = i
        cmd = Float64MultiArray(data=[float(i), -float(i)])
        ca = ContactArray(contacts=[Contact(link="panda_link5", object="band_low", force=0.5 * i,
                                            stiffness=float("inf"))])
        for topic, pub, m in (("/rec/joint_states", js_pub, js), ("/rec/commands", cmd_pub, cmd),
                              ("/rec/contacts", c_pub, ca)):
            pub.publish(m)
            sent[topic].append(m)
        time.sleep(0.005)
    return sent


def _wait_subscribed(probe, rec, pubs, topics=TOPICS):
    # the recorder's own word first: a subscriber count can include a SIGKILLed recorder whose
    # DDS lease has not run out yet
    for topic in topics:
        assert rec.wait_for_output(f"subscribed to {topic}", 30), rec.output
    assert probe.wait_for(lambda: all(p.get_subscription_count() > 0 for p in pubs), 30), rec.output
    time.sleep(0.5)


FEEDBACK = "/rec/execute/_action/feedback"


def test_record_then_read_back(probe, launch, tmp_path):
    out = tmp_path / "rec"
    topics = TOPICS + [FEEDBACK]
    pubs = _publishers(probe)  # publishers first, so that the recorder discovers them
    fb_pub = probe.node.create_publisher(ExecuteTrajectory.Impl.FeedbackMessage, FEEDBACK, 10)
    rec = launch("contact_aware_bringup.record", {"output": str(out), "topics": topics}, name="recorder")
    _wait_subscribed(probe, rec, pubs + (fb_pub,), topics)
    sent = _publish(pubs, 50)
    for i in range(5):
        fb = ExecuteTrajectory.Impl.FeedbackMessage()
        fb.goal_id.uuid = [i] * 16
        fb.feedback.progress = 0.2 * i
        fb_pub.publish(fb)
    time.sleep(1.0)
    assert rec.stop() == 0, rec.output
    assert "wrote 155 messages" in rec.output, rec.output
    # a rosbag2 bag directory: the storage file named as ros2 bag names it, and metadata.yaml
    assert sorted(f.name for f in out.iterdir()) == ["metadata.yaml", "rec_0.mcap"]
    info = yaml.safe_load((out / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert info["version"] == 9 and info["storage_identifier"] == "mcap" and info["message_count"] == 155
    assert info["relative_file_paths"] == ["rec_0.mcap"]
    by_name = {t["topic_metadata"]["name"]: t for t in info["topics_with_message_count"]}
    assert by_name["/rec/joint_states"]["message_count"] == 50
    assert by_name["/rec/joint_states"]["topic_metadata"]["type"] == "sensor_msgs/msg/JointState"
    assert by_name["/rec/joint_states"]["topic_metadata"]["type_description_hash"].startswith("RIHS01_")
    assert by_name[FEEDBACK]["topic_metadata"]["type"] == "contact_aware_msgs/action/ExecuteTrajectory_FeedbackMessage"
    assert by_name["/rec/joint_states"]["topic_metadata"]["offered_qos_profiles"][0]["reliability"] == "reliable"
    got = {t: [] for t in topics}
    times = []
    for m in bag.messages(out):
        got[m.topic].append(m)
        times.append(m.log_time)
    types = {"/rec/joint_states": JointState, "/rec/commands": Float64MultiArray, "/rec/contacts": ContactArray}
    for t in TOPICS:  # equal and in order (compared as messages: CDR padding bytes may differ)
        assert [deserialize_message(m.data, types[t]) for m in got[t]] == sent[t], t
    assert times == sorted(times) and times[0] > 1e18  # nanoseconds since the epoch
    js = got["/rec/joint_states"][7].message
    assert js.header.stamp.sec == 7 and list(js.position)[:2] == [0.07, 1.07]
    assert got["/rec/contacts"][3].message.contacts[0].object == "band_low"
    assert [round(m.message.feedback.progress, 6) for m in got[FEEDBACK]] == [0.0, 0.2, 0.4, 0.6, 0.8]
    assert list(got[FEEDBACK][3].message.goal_id.uuid) == [3] * 16
    meta = got["/rec/joint_states"][0].channel_metadata
    assert "offered_qos_profiles" in meta and "reliability" in meta["offered_qos_profiles"]
    # the file passes the MCAP reader's validation (summary, CRCs, chunk indexes)
    with open(out / "rec_0.mcap", "rb") as f:
        reader = make_reader(f, validate_crcs=True)
        header = reader.get_header()
        assert header.profile == "ros2"
        s = reader.get_summary()
        assert s.statistics.message_count == 155
        assert {sc.encoding for sc in s.schemas.values()} == {"ros2msg"}
        assert {ch.message_encoding for ch in s.channels.values()} == {"cdr"}
        assert sum(1 for _ in reader.iter_messages()) == 155
    # an independent reader opens the directory and decodes every message
    decoded, counts = rosbags_read(out)
    assert {t: n for t, (_, n) in counts.items()} == {t: len(got[t]) for t in topics}
    assert [list(m.position)[:2] for m in decoded["/rec/joint_states"]][7] == [0.07, 1.07]
    assert decoded["/rec/contacts"][3].contacts[0].object == "band_low"
    assert [round(m.feedback.progress, 6) for m in decoded[FEEDBACK]] == [0.0, 0.2, 0.4, 0.6, 0.8]


def test_a_topic_that_cannot_be_recorded_fails_the_recorder(probe, launch, tmp_path):
    """A message type without a definition (here an action's service request published on a
    topic) is an error: the other topics are recorded, the exit status is 1 and names it."""
    out = tmp_path / "partial"
    bad_topic = "/rec/undefinable"
    pub = probe.node.create_publisher(Float64MultiArray, "/rec/fine", 10)
    bad = probe.node.create_publisher(ExecuteTrajectory.Impl.SendGoalService.Request, bad_topic, 10)
    rec = launch("contact_aware_bringup.record", {"output": str(out), "topics": ["/rec/fine", bad_topic]},
                 name="recorder")
    assert rec.wait_for_output("subscribed to /rec/fine", 30), rec.output
    assert rec.wait_for_output(f"cannot record {bad_topic}", 30), rec.output
    for i in range(5):
        pub.publish(Float64MultiArray(data=[float(i)]))
        bad.publish(ExecuteTrajectory.Impl.SendGoalService.Request())
        time.sleep(0.05)
    time.sleep(0.5)
    assert rec.stop() == 1, rec.output
    assert "FAILED to record 1 topics" in rec.output and bad_topic in rec.output
    assert bag.summary(out)["topics"]["/rec/fine"]["count"] == 5


def test_a_run_whose_bag_is_empty_fails(launch, tmp_path):
    """The demo's check of a run's bag: a recorder that recorded nothing fails the run."""
    from contact_aware_bringup.demo import _check_bag

    out = tmp_path / "empty"
    rec = launch("contact_aware_bringup.record", {"output": str(out), "topics": ["/rec/nobody"]}, name="recorder")
    assert rec.wait_for_output("recording", 30), rec.output
    assert rec.stop() == 0, rec.output
    n, error = _check_bag([rec], out)
    assert n == 0 and "holds no messages" in error


def test_recorder_refuses_to_overwrite_a_bag(launch, tmp_path):
    out = tmp_path / "old"
    out.mkdir()
    (out / "old_0.mcap").write_bytes(b"")
    rec = launch("contact_aware_bringup.record", {"output": str(out)}, name="recorder")
    assert rec.wait(30) == 2 and "is not an empty directory without a bag" in rec.output


def test_sigkill_leaves_a_readable_file(probe, launch, tmp_path):
    out = tmp_path / "killed"
    topics = TOPICS
    pubs = _publishers(probe)
    rec = launch("contact_aware_bringup.record", {"output": str(out), "topics": topics, "chunk_size": 4096},
                 name="recorder")
    _wait_subscribed(probe, rec, pubs)
    sent = _publish(pubs, 300)
    time.sleep(1.0)
    os.killpg(rec.proc.pid, signal.SIGKILL)
    rec.proc.wait(10)
    msgs = list(bag.messages(out))
    assert len(msgs) > 100  # everything up to the last complete chunk
    types = {"/rec/joint_states": JointState, "/rec/commands": Float64MultiArray, "/rec/contacts": ContactArray}
    by_topic = {}
    for m in msgs:
        by_topic.setdefault(m.topic, []).append(deserialize_message(m.data, types[m.topic]))
    for t, got in by_topic.items():
        assert got == sent[t][:len(got)]  # a prefix of what was sent, intact
    # no metadata.yaml (the recorder had no chance to write it): reindex rebuilds it
    assert not (out / "metadata.yaml").exists()
    assert bag.main(["reindex", str(out)]) == 0
    info = yaml.safe_load((out / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert info["message_count"] == len(msgs) and info["relative_file_paths"] == ["killed_0.mcap"]
    decoded, counts = rosbags_read(out)
    assert sum(n for _, n in counts.values()) == len(msgs)
    assert sum(len(v) for v in decoded.values()) == len(msgs)


def test_player_reproduces_count_and_timing(probe, launch, tmp_path):
    out = tmp_path / "timed"
    # a topic of its own: the recorder SIGKILLed in the test before stays matched as a subscriber
    # of its topics until its DDS lease runs out
    topic = "/rec/timed"
    pub = probe.node.create_publisher(Float64MultiArray, topic, 10)
    rec = launch("contact_aware_bringup.record", {"output": str(out), "topics": [topic]}, name="recorder")
    assert rec.wait_for_output(f"subscribed to {topic}", 30), rec.output
    # warm-up messages (-1) until the recorder says data arrive: matching the reader and the
    # writer can take longer than the subscriber count suggests on a loaded machine
    end = time.monotonic() + 30
    while "first message on" not in rec.output and time.monotonic() < end:
        pub.publish(Float64MultiArray(data=[-1.0]))
        time.sleep(0.05)
    assert "first message on" in rec.output, rec.output
    time.sleep(0.3)
    gaps = [0.01, 0.03, 0.02] * 20   # a recognisable, uneven rhythm
    for i, g in enumerate(gaps):
        pub.publish(Float64MultiArray(data=[float(i)]))
        time.sleep(g)
    time.sleep(0.5)
    rec.stop()
    recorded = [m for m in bag.messages(out) if m.message.data[0] >= 0]
    assert len(recorded) == len(gaps)
    rec_dt = np.diff([m.log_time * 1e-9 for m in recorded])
    probe.call(probe.node.destroy_publisher, pub)  # in the spin thread (see spinner.py)
    got, stamps = [], []

    def cb(m):
        if m.data[0] < 0:
            return  # a warm-up message
        got.append(m.data[0])
        stamps.append(time.perf_counter())

    probe.node.create_subscription(Float64MultiArray, topic, cb, 100)
    # the player sees this subscriber first; the delay lets this side match the player's writer
    play = launch("contact_aware_bringup.play", {"input": str(out), "wait_for_subscribers": 10.0, "delay": 1.0},
                  name="player")
    assert play.wait(60) == 0, play.output
    assert probe.wait_for(lambda: len(got) == len(gaps), 10), f"received {got}"
    assert got == [float(i) for i in range(len(gaps))]
    play_dt = np.diff(stamps)
    # each recorded gap reproduced within 10 % (median), and the total duration within 10 %
    # leaving out the one gap that deviates most: a single scheduling stall of the recorder, the
    # player or this probe on a loaded 2-core machine is not a timing error of the player, but
    # a player that drifts or sleeps too long deviates on every gap
    assert np.median(np.abs(play_dt - rec_dt) / rec_dt) < 0.1
    keep = np.argsort(np.abs(play_dt - rec_dt))[:-1]
    assert abs(play_dt[keep].sum() - rec_dt[keep].sum()) < 0.1 * rec_dt[keep].sum()
