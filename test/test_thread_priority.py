"""thread_priority: SCHED_FIFO for a node's spinning thread (``ros_interface.set_thread_priority``),
not for the threads and processes it starts, and a warning, not a failure, where the system
does not allow it."""
from __future__ import annotations

import os
import subprocess
import sys
import threading

from contact_aware_common.ros_interface import set_thread_priority


def _in_a_thread(fn):
    out = {}
    t = threading.Thread(target=lambda: out.update(fn()))  # never the test runner's own thread
    t.start()
    t.join(30)
    assert not t.is_alive()
    return out


def _policy() -> int:
    return os.sched_getscheduler(0) & ~getattr(os, "SCHED_RESET_ON_FORK", 0)


def test_fifo_for_the_calling_thread_only_and_not_for_what_it_starts(capfd):
    def run():
        got = set_thread_priority(10, "test")
        inner = {}
        t = threading.Thread(target=lambda: inner.update(policy=_policy()))
        t.start()
        t.join()
        child = subprocess.run([sys.executable, "-c", "import os; print(os.sched_getscheduler(0))"],
                               capture_output=True, text=True, check=True).stdout.strip()
        return {"got": got, "policy": _policy(), "thread": inner["policy"], "child": int(child)}

    out = _in_a_thread(run)
    err = capfd.readouterr().err
    if out["got"] == "SCHED_FIFO 10":
        assert out["policy"] == os.SCHED_FIFO and err == ""
    else:  # no permission here: the warning, and the thread stays on the normal scheduler
        assert out["got"] == "SCHED_OTHER" and out["policy"] == os.SCHED_OTHER
        assert "could not enable SCHED_FIFO at thread_priority 10" in err
    assert out["thread"] == os.SCHED_OTHER and out["child"] == os.SCHED_OTHER


def test_priority_zero_leaves_the_normal_scheduler(capfd):
    out = _in_a_thread(lambda: {"got": set_thread_priority(0, "test"), "policy": _policy()})
    assert out == {"got": "SCHED_OTHER", "policy": os.SCHED_OTHER}
    assert capfd.readouterr().err == ""


def test_an_invalid_priority_is_a_warning_and_changes_nothing(capfd):
    out = _in_a_thread(lambda: {"got": set_thread_priority(150, "test"), "policy": _policy()})
    assert out == {"got": "SCHED_OTHER", "policy": os.SCHED_OTHER}
    assert "could not enable SCHED_FIFO at thread_priority 150" in capfd.readouterr().err
