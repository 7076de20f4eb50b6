"""The report tool on a bag with known content: its numbers are the bag's."""
from __future__ import annotations

import math

import pytest
from mcap.writer import Writer
from rclpy.serialization import serialize_message

from builtin_interfaces.msg import Duration
from contact_aware_bringup.msgdefs import definition
from contact_aware_bringup.report import make_report
from contact_aware_msgs.msg import BandArray, Contact, ContactArray, ControllerStatus
from contact_aware_common import ros_interface as ri
from geometry_msgs.msg import PoseStamped
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

F_MAX = 10.0


class BagWriter:
    def __init__(self, path):
        self.f = open(path, "wb")
        self.w = Writer(self.f)
        self.w.start(profile="ros2", library="test")
        self.channels = {}

    def write(self, topic, msg, t):
        if topic not in self.channels:
            datatype = type(msg).__module__.split(".")[0] + "/msg/" + type(msg).__name__
            schema = self.w.register_schema(datatype, "ros2msg", definition(datatype).encode())
            self.channels[topic] = self.w.register_channel(topic, "cdr", schema)
        self.w.add_message(self.channels[topic], log_time=int(t * 1e9), data=serialize_message(msg),
                           publish_time=int(t * 1e9))

    def close(self):
        self.w.finish()
        self.f.close()


def _stamped(msg, t):
    msg.header.stamp = ri.stamp_from_seconds(t)
    return msg


@pytest.fixture
def known_bag(tmp_path):
    """2 s at 100 Hz: the band force ramps 0 -> 8 N with a 3-sample spike to 12 N (f_max = 10 N), a cabinet
    contact of 4 N for 0.5 s, band_low from 0.6 m to 0.78 m (L_max 0.85), tracking from 0.5 s,
    estimates 3x the truth, then within a factor of 2, the last pose 5 mm from the stowing goal."""
    path = tmp_path / "known.mcap"
    w = BagWriter(path)
    jt = JointTrajectory(joint_names=[f"panda_joint{i}" for i in range(1, 8)])
    for k in range(3):
        jt.points.append(JointTrajectoryPoint(positions=[0.1 * k] * 7, time_from_start=Duration(sec=k)))
    w.write(ri.PLANNED_TRAJECTORY, jt, 0.4)
    for k in range(200):
        t = 1.0 + 0.01 * k
        f = 12.0 if k in (150, 151, 152) else 8.0 * k / 199  # a 3-sample spike above f_max
        contacts = [Contact(link="panda_link7", object="band_low", force=f, stiffness=150.0)]
        if 100 <= k < 150:
            contacts.append(Contact(link="panda_hand", object="cabinet/left_wall", force=4.0,
                                    stiffness=float("inf")))
        w.write(ri.SIM_CONTACTS, _stamped(ContactArray(contacts=contacts), t), t)
        k_est = 450.0 if k < 100 else 160.0  # 3x the truth, then within a factor of 2
        est = [Contact(link="panda_link7", object="band_low", force=f, stiffness=k_est, stiffness_variance=25.0)]
        w.write(ri.CONTACTS_ESTIMATED, _stamped(ContactArray(contacts=est), t), t)
        w.write(ri.CONTROLLER_STATUS, _stamped(ControllerStatus(
            mode=ControllerStatus.MODE_TRACKING if k >= 50 else ControllerStatus.MODE_IDLE,
            q=[0.0] * 7, q_ref=[0.0] * 7, force_limit=F_MAX, tracking_error=0.01 * (k % 3)), t), t)
        w.write(ri.SIM_BANDS, _stamped(BandArray(names=["band_low"], length=[0.6 + 0.18 * k / 199],
                                                 rest_length=[0.55], max_length=[0.85], tension=[1.0]), t), t)
        pose = _stamped(PoseStamped(), t)
        pose.pose.position.x, pose.pose.position.y, pose.pose.position.z = 0.72, 0.005, 0.64
        w.write(ri.CURRENT_POSE, pose, t)
    w.close()
    return path


def test_report_numbers_are_those_of_the_bag(known_bag, tmp_path):
    rep = make_report(known_bag, tmp_path / "report", scene="stowing")
    assert rep["peak_force"] == pytest.approx(12.0)
    assert rep["f_max"] == F_MAX
    assert rep["band_stretch"]["band_low"] == pytest.approx(0.78 / 0.85)
    assert rep["final_error"] == pytest.approx(0.005, abs=1e-9)
    assert rep["stiffness"]["panda_link7/band_low"]["estimate"] == 160.0
    assert rep["stiffness"]["panda_link7/band_low"]["truth"] == 150.0
    # 100 of the 200 samples of the contact within a factor of 2
    assert rep["stiffness"]["panda_link7/band_low"]["within_factor_2"] == pytest.approx(100 / 200)
    assert rep["stiffness"]["panda_link7/band_low"]["median_ratio"] == pytest.approx((160.0 / 150.0 + 3.0) / 2)  # 100 at 1.07x, 100 at 3x
    # executing from k = 50: 150 ticks, of which the 3-sample spike (12 N) is at >= 0.9 f_max
    assert rep["time_at_bound"]["share"] == pytest.approx(3 / 150)
    text = rep["text"]
    assert "panda_link7/band_low: peak 12.00 N, 200 samples, 3 above f_max" in text, text
    assert "panda_hand/cabinet/left_wall: peak 4.00 N, 50 samples, 0 above f_max" in text
    assert "execution started at 0.50 s" in text
    assert "planned trajectory: 3 points over 2.00 s" in text
    assert "5.0 mm from the goal" in text
    assert math.isclose(rep["messages"][ri.SIM_CONTACTS], 200)
    for name in ("forces.png", "tracking.png", "stiffness.png", "bands.png", "joints.png", "report.txt"):
        assert (tmp_path / "report" / name).stat().st_size > 200
