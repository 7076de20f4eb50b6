"""Fixtures for multi-node tests: nodes as child processes and an in-process probe node."""
from __future__ import annotations

import threading
import time

import pytest

from contact_aware_bringup.processes import NodeProcess


@pytest.fixture(scope="session")
def rclpy_session():
    import rclpy

    rclpy.init()
    yield rclpy
    rclpy.try_shutdown()


class Probe:
    """An rclpy node spinning in a background thread, for subscribing and publishing in tests.
    Action requests go through :meth:`call` (see contact_aware_bringup.spinner)."""

    def __init__(self, rclpy):
        from contact_aware_bringup.spinner import Spinner

        self.node = rclpy.create_node(f"test_probe_{int(time.monotonic() * 1e6) % 10**9}")
        self.spinner = Spinner(self.node)

    def call(self, fn, *args):
        return self.spinner.call(fn, *args)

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
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if predicate():
                return True
            time.sleep(period)
        return predicate()

    def close(self):
        self.spinner.close()
        self.node.destroy_node()


@pytest.fixture
def probe(rclpy_session):
    p = Probe(rclpy_session)
    yield p
    p.close()


@pytest.fixture
def launch(tmp_path):
    """launch(module, params) -> NodeProcess; every process is stopped after the test."""
    procs: list[NodeProcess] = []

    def _launch(module, params=None, **kw):
        name = kw.pop("name", None) or module.rsplit(".", 1)[-1]
        p = NodeProcess(module, params, name=name, log_path=tmp_path / f"{name}_{len(procs)}.log", **kw)
        procs.append(p)
        return p

    yield _launch
    for p in procs:
        p.stop()
