"""Fixtures for multi-node tests: nodes as child processes and an in-process probe node."""
from __future__ import annotations

import threading
import time

import pytest

from contact_aware_bringup.processes import NodeProcess
from contact_aware_bringup.spinner import poll


@pytest.fixture(scope="session")
def rclpy_session():
    import rclpy

    rclpy.init()
    yield rclpy
    rclpy.try_shutdown()


class Probe:
    """An rclpy node spinning in a background thread, for subscribing and publishing in tests.
    Action requests go through :meth:`action` or :meth:`call` (see contact_aware_bringup.spinner)."""

    def __init__(self, rclpy):
        from contact_aware_bringup.spinner import Spinner

        self.node = rclpy.create_node(f"test_probe_{int(time.monotonic() * 1e6) % 10**9}")
        self.spinner = Spinner(self.node)
        self._actions = {}

    def call(self, fn, *args):
        return self.spinner.call(fn, *args)

    def action(self, action_type, name):
        """The probe's one ActionCaller for an action (see contact_aware_bringup.spinner); it is
        destroyed with the probe."""
        from contact_aware_bringup.spinner import ActionCaller

        if name not in self._actions:
            self._actions[name] = ActionCaller(self.spinner, action_type, name)
        return self._actions[name]

    def record(self, msg_type, topic, qos=None, *, keep=100000):
        from rclpy.qos import QoSProfile, ReliabilityPolicy

        msgs: list = []
        lock = threading.Lock()
        qos = qos or QoSProfile(depth=100, reliability=ReliabilityPolicy.BEST_EFFORT)

        def cb(m):
            with lock:
                msgs.append(m)
                if len(msgs) > keep:
                    del msgs[0]

        self.node.create_subscription(msg_type, topic, cb, qos)
        return msgs

    def wait_for(self, predicate, timeout=30.0, period=0.02) -> bool:
        return poll(predicate, timeout, period)

    def close(self):
        self.spinner.close()
        self.node.destroy_node()


@pytest.fixture
def probe(rclpy_session):
    p = Probe(rclpy_session)
    yield p
    p.close()


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    outcome = yield
    if call.when == "call":
        item.call_failed = outcome.get_result().failed


@pytest.fixture
def launch(tmp_path, request):
    """launch(module, params) -> NodeProcess; every process is stopped after the test, and when
    the test failed, the end of each process's output is printed (CI shows it)."""
    procs: list[NodeProcess] = []

    def _launch(module, params=None, **kw):
        name = kw.pop("name", None) or module.rsplit(".", 1)[-1]
        p = NodeProcess(module, params, name=name, log_path=tmp_path / f"{name}_{len(procs)}.log", **kw)
        procs.append(p)
        return p

    yield _launch
    for p in procs:
        p.stop()
    if getattr(request.node, "call_failed", False):
        for p in procs:
            print(f"----- end of the output of {p.name} -----\n{p.output[-3000:]}")
