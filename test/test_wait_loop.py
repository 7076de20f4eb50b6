"""The 1 kHz nodes' spin loop (contact_aware_common.wait_loop) over real rclpy and DDS: every
message reaches its callback in order, the node's parameter services still answer, a
subscription made while it spins is served, and it stops when asked."""
from __future__ import annotations

import threading
import time

import pytest

from contact_aware_bringup.spinner import poll

from .ros_fixtures import Probe


@pytest.fixture
def served(rclpy_session):
    """A node spun by spin_subscriptions in a thread, and a probe node to talk to it."""
    from rclpy.executors import SingleThreadedExecutor

    from contact_aware_common.wait_loop import spin_subscriptions

    node = rclpy_session.create_node(f"wait_loop_test_{int(time.monotonic() * 1e6) % 10**9}")
    node.declare_parameter("answer", 42)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    stop = threading.Event()
    thread = threading.Thread(target=spin_subscriptions, args=([node], executor), kwargs={"until": stop.is_set},
                              daemon=True)
    probe = Probe(rclpy_session)
    yield node, thread, stop, probe
    stop.set()
    thread.join(timeout=2.0)
    probe.close()
    executor.shutdown()
    node.destroy_node()


def _reliable(depth=200):
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    return QoSProfile(depth=depth, reliability=ReliabilityPolicy.RELIABLE)


def test_messages_reach_their_callbacks_in_order_and_parameters_still_answer(served):
    from rcl_interfaces.srv import GetParameters
    from std_msgs.msg import Int32

    node, thread, stop, probe = served
    got = {"a": [], "b": []}
    topics = {k: f"/{node.get_name()}/{k}" for k in got}
    for k in got:
        node.create_subscription(Int32, topics[k], lambda m, k=k: got[k].append(m.data), _reliable())
    thread.start()
    pubs = {k: probe.call(probe.node.create_publisher, Int32, topics[k], _reliable()) for k in got}
    assert poll(lambda: all(p.get_subscription_count() == 1 for p in pubs.values()), 10.0)
    for i in range(100):
        for k, p in pubs.items():
            p.publish(Int32(data=i if k == "a" else -i))
        time.sleep(0.001)
    assert poll(lambda: len(got["a"]) == 100 and len(got["b"]) == 100, 10.0), {k: len(v) for k, v in got.items()}
    assert got["a"] == list(range(100)) and got["b"] == [-i for i in range(100)]

    # the parameter service is not in the loop's wait set: the executor's turns answer it
    client = probe.call(probe.node.create_client, GetParameters, f"/{node.get_name()}/get_parameters")
    assert client.wait_for_service(timeout_sec=10.0)
    fut = probe.call(client.call_async, GetParameters.Request(names=["answer"]))
    assert poll(fut.done, 10.0)
    assert fut.result().values[0].integer_value == 42

    stop.set()
    thread.join(timeout=2.0)
    assert not thread.is_alive()


def test_a_subscription_made_while_it_spins_is_served(served):
    from std_msgs.msg import Int32

    node, thread, stop, probe = served
    topic = f"/{node.get_name()}/late"
    thread.start()
    time.sleep(0.2)  # spinning with no subscription at all
    got = []
    node.create_subscription(Int32, topic, lambda m: got.append(m.data), _reliable())
    pub = probe.call(probe.node.create_publisher, Int32, topic, _reliable())
    assert poll(lambda: pub.get_subscription_count() == 1, 10.0)
    for i in range(20):
        pub.publish(Int32(data=i))
        time.sleep(0.002)
    assert poll(lambda: len(got) == 20, 10.0), got
    assert got == list(range(20))


@pytest.mark.parametrize("module", ["contact_aware_control.estimator_node", "contact_aware_control.controller_node"])
def test_sigint_stops_a_node_in_the_loop_cleanly(module):
    """A node started as a background job of a shell script (``node & ... kill -INT``) inherits
    SIGINT ignored: rclpy's signal handler still shuts the context down, from its own thread,
    but no KeyboardInterrupt reaches the loop. The node must still exit with status 0 and no
    traceback (the loop's next executor turn raised RCLError on the shut-down context)."""
    import signal
    import subprocess
    import sys

    for delay in (0.5, 2.0):
        p = subprocess.Popen([sys.executable, "-m", module], stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                             text=True, preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_IGN))
        lines = []
        for line in p.stdout:  # up and about to spin once it has logged its start-up line
            lines.append(line)
            if "for panda" in line:
                break
        time.sleep(delay)
        p.send_signal(signal.SIGINT)
        out, _ = p.communicate(timeout=20)
        out = "".join(lines) + out
        assert p.returncode == 0 and "Traceback" not in out, out[-2000:]
