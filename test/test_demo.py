"""The main job end to end: the stowing demo in lockstep, its bag, its report, and Ctrl-C."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
import uuid
from pathlib import Path

import numpy as np
import pytest

from contact_aware_bringup import bag
from contact_aware_bringup.processes import ros_env
from contact_aware_common.config import load_scene
from test.bag_helpers import rosbags_read


def _demo(run_dir, *args, tag=None):
    env = ros_env({"DEMO_TEST_TAG": tag} if tag else None)
    return subprocess.Popen([sys.executable, "-m", "contact_aware_bringup.demo", "--run-dir", str(run_dir), *args],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env,
                            start_new_session=True)


def _processes_with(tag) -> list[int]:
    found = []
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            if f"DEMO_TEST_TAG={tag}".encode() in (d / "environ").read_bytes():
                found.append(int(d.name))
        except OSError:
            continue
    return found


def _demo_to_end(run_dir, *args, timeout=1200):
    """Run the demo into ``run_dir`` until it exits (killed with its process group after
    ``timeout`` s); its exit status and output."""
    p = _demo(run_dir, *args)
    try:
        out, _ = p.communicate(timeout=timeout)
    finally:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
            p.wait()
    return p.returncode, out


@pytest.fixture(scope="module")
def demo_run(tmp_path_factory):
    run_dir = tmp_path_factory.mktemp("demo") / "run"
    rc, out = _demo_to_end(run_dir)
    (run_dir.parent / "demo.out").write_text(out)
    summary = json.loads((run_dir / "summary.json").read_text())
    return rc, out, run_dir, summary


def test_demo_reaches_the_goal_with_bounded_contact_forces(demo_run):
    rc, out, run_dir, s = demo_run
    assert rc == 0, out[-3000:]
    assert s["success"] and s["plan"]["error_code"] == 0 and s["execution"]["error_code"] == 0
    assert s["final_error"] < 0.01, s["final_error"]
    assert s["peak_force"] <= 1.1 * s["force_limit"], s["peak_forces"]
    # the path goes through the bands: there was contact to bound
    assert s["peak_force"] > 1.0 and any("band" in k for k in s["peak_forces"])
    assert "summary: success True" in out


def test_demo_bag_and_report_exist_and_match_the_summary(demo_run):
    _, out, run_dir, s = demo_run
    # the run directory is a rosbag2 bag directory
    assert (run_dir / "metadata.yaml").is_file() and (run_dir / f"{run_dir.name}_0.mcap").is_file()
    counts = bag.summary(run_dir)["topics"]
    for topic in ("/franka/joint_states", "/sim/contacts", "/contacts/estimated", "/contact_aware_controller/status",
                  "/joint_impedance_controller/commands", "/sim/bands", "/clock",
                  "/contact_aware_planner/planned_trajectory",
                  "/contact_aware_controller/execute_trajectory/_action/feedback",
                  "/contact_aware_planner/plan_reach/_action/feedback"):
        assert counts.get(topic, {}).get("count", 0) > 0, (topic, counts)
    # an independent reader (rosbags) opens the directory and decodes every message
    decoded, meta = rosbags_read(run_dir)
    # (a topic subscribed without a message, such as /sim/fault, is a connection with 0 messages)
    assert {t: n for t, (_, n) in meta.items() if n} == {t: v["count"] for t, v in counts.items()}
    assert {t: len(v) for t, v in decoded.items()} == {t: v["count"] for t, v in counts.items()}
    assert decoded["/contact_aware_controller/execute_trajectory/_action/feedback"][-1].feedback.progress > 0.9
    assert s["bag_messages"] == sum(v["count"] for v in counts.values())
    # the summary's figures, recomputed from the bag independently of the report
    peak, last_pose, planned, first_feedback = 0.0, None, None, None
    for m in bag.messages(run_dir, topics={"/sim/contacts", "/franka_robot_state_broadcaster/current_pose",
                                           "/contact_aware_planner/planned_trajectory",
                                           "/contact_aware_planner/plan_reach/_action/feedback"}):
        if m.topic == "/sim/contacts":
            peak = max([peak] + [c.force for c in m.message.contacts])
        elif m.topic == "/contact_aware_planner/planned_trajectory":
            planned = m.message
        elif m.topic == "/contact_aware_planner/plan_reach/_action/feedback":
            first_feedback = m.log_time if first_feedback is None else first_feedback
        else:
            p = m.message.pose.position
            last_pose = np.array([p.x, p.y, p.z])
    assert abs(peak - s["peak_force"]) <= 0.02 * s["force_limit"], (peak, s["peak_force"])
    assert np.linalg.norm(last_pose - np.array(s["final_position"])) < 0.002
    goal = load_scene(s["scene"]).goal.position
    assert abs(np.linalg.norm(last_pose - goal) - s["final_error"]) < 0.002
    assert len(planned.points) == s["plan"]["points"]
    # the planner keeps no clock: its trajectory has the stamp of the state it starts from, read
    # before its first feedback (the recorder's log times are the simulator's time)
    stamp_ns = planned.header.stamp.sec * 10**9 + planned.header.stamp.nanosec
    assert 0 < stamp_ns <= first_feedback, (stamp_ns, first_feedback)
    rep = run_dir / "report"
    for name in ("forces.png", "tracking.png", "stiffness.png", "bands.png", "joints.png", "report.txt"):
        assert (rep / name).is_file() and (rep / name).stat().st_size > 200, name
    assert abs(s["report"]["bag_peak_force"] - peak) < 1e-9
    text = (rep / "report.txt").read_text()
    assert f"peak contact force {peak:.2f} N" in text


@pytest.mark.parametrize("how", ["sigint", "sigterm", "closed_pipe"])
def test_stopping_the_demo_leaves_no_process_and_a_readable_bag(tmp_path, how):
    """Ctrl-C, SIGTERM, or the reader of its output going away (make demo | head)."""
    tag = uuid.uuid4().hex
    p = _demo(tmp_path / "run", "--no-report", tag=tag)
    lines = []
    rest = ""
    try:
        end = time.monotonic() + 300
        for line in p.stdout:  # wait until every node is up and the planner works
            lines.append(line)
            if "planning to" in line or time.monotonic() > end:
                break
        assert any("planning to" in l for l in lines), "".join(lines)
        assert len(_processes_with(tag)) >= 6  # demo, recorder, planner, estimator, controller, sim
        if how == "closed_pipe":
            p.stdout.close()
            p.wait(timeout=300)
        else:
            os.kill(p.pid, signal.SIGINT if how == "sigint" else signal.SIGTERM)
            rest, _ = p.communicate(timeout=120)
    finally:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
            p.wait()
    time.sleep(0.5)
    assert _processes_with(tag) == [], "processes left behind"
    assert p.returncode == 130, rest[-2000:]
    if how != "closed_pipe":
        assert "interrupted" in rest
    s = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert s["interrupted"] and not s["success"]
    assert (tmp_path / "run" / "metadata.yaml").is_file()  # the recorder stopped cleanly
    bag.summary(tmp_path / "run")  # readable (it may be empty: the stop can come before the first message)



def test_a_node_that_exits_ends_the_run_at_once_and_is_named(tmp_path):
    """The planner killed while it plans: the demo does not wait out the plan's timeout
    (time limit + 120 s) but ends the run with the node's name, and leaves no process."""
    tag = uuid.uuid4().hex
    p = _demo(tmp_path / "run", "--no-report", "--frame-period", "0", tag=tag)
    lines = []
    try:
        end = time.monotonic() + 300
        for line in p.stdout:
            lines.append(line)
            if "planning to" in line or time.monotonic() > end:
                break
        assert any("planning to" in l for l in lines), "".join(lines)
        planner = [pid for pid in _processes_with(tag)
                   if b"contact_aware_planning.planner_node" in Path(f"/proc/{pid}/cmdline").read_bytes()]
        assert len(planner) == 1
        os.kill(planner[0], signal.SIGKILL)
        rest, _ = p.communicate(timeout=300)
    finally:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
            p.wait()
    assert p.returncode == 1, rest[-2000:]
    assert "failed: the planner exited by itself (status -9)" in rest, rest[-2000:]
    s = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert not s["success"] and "the planner exited by itself" in s["error"] and "execution" not in s
    time.sleep(0.5)
    assert _processes_with(tag) == [], "processes left behind"


def test_demo_refuses_a_run_directory_that_holds_a_bag(demo_run):
    _, _, run_dir, summary = demo_run
    tag = uuid.uuid4().hex
    p = _demo(run_dir, tag=tag)
    out, _ = p.communicate(timeout=60)
    assert p.returncode == 2 and "already holds a bag" in out, out
    assert json.loads((run_dir / "summary.json").read_text()) == summary   # nothing changed
    assert _processes_with(tag) == []

def test_report_of_a_file_that_is_no_bag_is_a_clear_error(tmp_path):
    bad = tmp_path / "notes.mcap"
    bad.write_text("this is not an MCAP file\n")
    r = subprocess.run([sys.executable, "-m", "contact_aware_bringup.report", str(bad)],
                       capture_output=True, text=True, env=ros_env())
    assert r.returncode == 2 and "holds no message" in r.stderr
    assert not (tmp_path / "report").exists()


@pytest.mark.parametrize("args, message", [
    (["--scene", "no_such_scene"], "no scene file 'no_such_scene'"),
    (["--force-limit", "nan"], "--force-limit must be a positive number"),
    (["--velocity-scale", "3"], "--velocity-scale must be at most 1"),
    (["--stiffness-confidence", "-1"], "--stiffness-confidence must be a finite number >= 0"),
])
def test_demo_rejects_bad_arguments_before_starting_anything(tmp_path, args, message):
    tag = uuid.uuid4().hex
    p = _demo(tmp_path / "run", *args, tag=tag)
    out, _ = p.communicate(timeout=60)
    assert p.returncode == 2 and message in out, out
    assert not (tmp_path / "run").exists()
    assert _processes_with(tag) == []


def test_a_failed_plan_is_reported_and_nothing_moves(tmp_path):
    p = _demo(tmp_path / "run", "--time-limit", "0.001")
    out, _ = p.communicate(timeout=600)
    assert p.returncode == 1, out[-2000:]
    s = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert s["plan"]["error_code"] in (3, 4) and s["plan"]["mode"] == "-"  # NO_PATH or TIMEOUT
    assert "execution" not in s and not s["success"]
    # the arm held its start: the final pose is the first one of the bag
    poses = [m.message.pose.position for m in bag.messages(tmp_path / "run",
                                                           topics={"/franka_robot_state_broadcaster/current_pose"})]
    assert len(poses) >= 2  # lockstep: how many depends on how long the failed plan took
    assert np.linalg.norm([poses[-1].x - poses[0].x, poses[-1].y - poses[0].y, poses[-1].z - poses[0].z]) < 1e-3
    assert (tmp_path / "run" / "report" / "report.txt").is_file()


@pytest.fixture(scope="module")
def torque_run(tmp_path_factory):
    """``make demo DEMO_ARGS="--sensing torque"``: the contact localiser's contacts, from the
    biased, noisy, lagging external torques, drive the loop; the ground truth stays in the bag."""
    from contact_aware_bringup.trials import judge
    from contact_aware_common.config import load_robot

    run_dir = tmp_path_factory.mktemp("demo_torque") / "run"
    rc, out = _demo_to_end(run_dir, "--sensing", "torque", "--no-report", "--frame-period", "0")
    s = json.loads((run_dir / "summary.json").read_text())
    scene = load_scene("stowing")
    return rc, out, run_dir, s, judge(run_dir, scene.goal.position, s["force_limit"], load_robot(scene.robot))


def test_demo_with_torque_sensing_has_no_ground_truth_in_the_loop(torque_run):
    """The loop runs on the localiser: every contact the estimator passes on is a joint-torque
    contact, the localiser names contacts during the band passage, and the demo's verdict is
    the ground truth's (no success after a force above the limit)."""
    from contact_aware_bringup.localization import localization_figures

    rc, out, run_dir, s, v = torque_run
    assert s["sensing"] == "torque" and "plan" in s, out[-3000:]
    assert s["plan"]["error_code"] == 0, out[-3000:]
    sources = {c.source for m in bag.messages(run_dir, topics={"/contacts/estimated"}) for c in m.message.contacts}
    assert sources == {2}, sources  # Contact.SOURCE_JOINT_TORQUE
    figs = localization_figures(run_dir)
    assert figs["truth_samples"] > 100 and figs["right_link_share"] > 0.2, figs
    assert "localizer: summary" in out, out[-2000:]
    assert v.peak_force > 1.0  # the path goes through the bands
    assert v.success or not s["success"], v.reasons  # never a success the ground truth denies
    assert (rc == 0) == s["success"]


def test_the_estimation_replay_feeds_the_measured_contacts_only_of_a_run_that_has_them(demo_run, torque_run):
    """``estimation --contacts measured`` replays what the run's controller was fed: the
    localiser's contacts of a torque run, each paired with the truth on its link and object;
    a skin run has no /contacts/measured (its estimator reads /sim/contacts), a clear error."""
    from contact_aware_bringup.estimation import recorded_ticks

    with pytest.raises(ValueError, match="/contacts/measured"):
        recorded_ticks(demo_run[2], "measured")
    ticks = recorded_ticks(torque_run[2], "measured")
    assert ticks
    contacts = [c for _, _, cs in ticks for c in cs]
    paired = [c for c in contacts if not np.isnan(c[5])]  # the truth's stiffness (inf: rigid)
    assert any(c[6] > 0.5 for c in paired)  # a paired contact carries the truth's force
    assert all(c[6] == 0.0 for c in contacts if np.isnan(c[5]))  # an unpaired one is not judged


def test_the_localisation_replay_runs_with_the_nominal_or_the_real_cabinet(torque_run):
    """``localization --replay`` runs this checkout's localiser on the run's torques against the
    same truth; ``--known-pose`` gives it the simulator's real cabinet (the scene file's pose
    error), a diagnostic that needs ``--replay``."""
    from contact_aware_bringup.bag import run_scene_file
    from contact_aware_bringup.localization import main, replay_figures

    run_dir = torque_run[2]
    real = load_scene(run_scene_file(run_dir))
    nominal, known = replay_figures(run_dir), replay_figures(run_dir, known_pose=True)
    np.testing.assert_allclose(nominal["cabinet_pose"], real.cabinet_pose)
    np.testing.assert_allclose(known["cabinet_pose"], real.with_known_pose().cabinet_pose)
    assert not np.allclose(known["cabinet_pose"], nominal["cabinet_pose"])
    assert nominal["truth_samples"] == known["truth_samples"] > 100  # the same truth judges both
    assert 0.0 <= known["right_link_share"] <= 1.0
    assert main(["--known-pose", str(run_dir)]) == 2


def test_demo_with_torque_sensing_keeps_the_forces_bounded(torque_run):
    """On the localiser's contacts the default scene's run is safe by the ground truth (every
    true contact force below f_max, no finger on a band above its bound) and reaches the goal."""
    rc, out, run_dir, s, v = torque_run
    assert v.safe, v.reasons
    assert v.peak_force < s["force_limit"], v.peak_force
    assert v.success and s["success"] and rc == 0, (v.reasons, out[-2000:])
