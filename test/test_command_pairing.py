"""The simulator pairs each command with the joint state it answers (the state's stamp in the
command's layout label, ``ros_interface.fill_command``), so a late answer to one state is not
counted as a quick answer to the next; a command that does not say gives no latency."""
from __future__ import annotations

import time

from std_msgs.msg import Float64MultiArray

from contact_aware_common import ros_interface as ri


def _command(q, stamp):
    return ri.fill_command(ri.command_message(len(q)), q, stamp)


def test_command_message_names_the_state_it_answers():
    from builtin_interfaces.msg import Time

    msg = ri.command_message(7)
    assert ri.fill_command(msg, [0.1] * 7, Time(sec=12, nanosec=345)) is msg  # one message, refilled
    assert list(msg.data) == [0.1] * 7
    assert msg.layout.dim[0].size == 7 and msg.layout.data_offset == 0  # a driver reads data as before
    assert ri.answered_stamp_ns(msg) == 12_000_000_345
    ri.fill_command(msg, [0.2] * 7, Time(sec=12, nanosec=1345))
    assert list(msg.data) == [0.2] * 7 and ri.answered_stamp_ns(msg) == 12_000_001_345
    assert ri.answered_stamp_ns(Float64MultiArray(data=[0.1] * 7)) is None
    msg.layout.dim[0].label = "answers soon"
    assert ri.answered_stamp_ns(msg) is None


def test_a_late_answer_is_late_for_its_own_state_not_quick_for_the_next(rclpy_session):
    from franka_sim_bridge.sim_bridge_node import SimBridgeNode, format_summary

    node = SimBridgeNode()
    try:
        node._publish()                          # state 0
        s0 = node._stamp()
        time.sleep(0.003)
        node.sim.step()
        node._publish()                          # state 1, 3 ms later
        s1 = node._stamp()
        q = node.sim.q.tolist()
        node._on_command(Float64MultiArray(data=q))   # says nothing: applied, no latency sample
        assert node.answer_latency == [] and "command_latency_p50" not in node.summary()
        node._on_command(_command(q, s0))   # state 0's answer, after state 1 went out
        node._on_command(_command(q, s1))   # state 1's, at once
        node._on_command(_command(q, s1))   # a second answer to state 1: no sample
        lat = node.answer_latency
        assert len(lat) == 2 and lat[0] > 2.5e-3 and lat[1] < 1e-3, lat
        s = node.summary()
        assert s["commands_within_1ms"] == 0.5
        assert "each state's own command" in format_summary(s)
    finally:
        node.destroy_node()
