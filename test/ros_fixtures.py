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
    """An rclpy node spinning in a background thread, for subscribing and publishing in tests."""

    def __init__(self, rclpy):
        from rclpy.executors import SingleThreadedExecutor

        self.node = rclpy.create_node(f"test_probe_{int(time.monotonic() * 1e6) % 10**9}")
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)
        self._stop = False
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    def _spin(self):
        while not self._stop:
            self.executor.spin_once(timeout_sec=0.02)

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
        self._stop = True
        self.thread.join(timeout=5)
        self.executor.remove_node(self.node)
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
