"""Controller benchmarks (prints figures; not a test).

1. Per-tick compute time of the controller core (contacts -> Jacobians -> QP -> command) with
   0, 1, 2 and 4 contacts, p50/p99/max, and the QP solve time alone; and with the impact bound
   (the stowing scene's cabinet, the hand just above the bay floor) with 0 and 4 contacts;
2. realtime mode against the simulator with the estimator running: the simulator's
   state -> command latency and the share of 1 kHz states answered within 1 ms, late steps,
   and the controller's own late ticks; with the estimator and the controller in two processes
   and in one (``control_container``, one executor), each in turn (``--container``);
3. the pause of a full garbage collection in a process holding the controller's imports and
   core, before and after ``gc.freeze()`` (what ``ros_interface.run_node`` does after start-up).

    python -m contact_aware_bringup.bench_controller [--ticks 5000] [--seconds 10]
        [--container no|yes|both] [--realtime-only]
"""
from __future__ import annotations

import argparse
import re
import time

import numpy as np

from contact_aware_common.ros_interface import ensure_local_discovery

ensure_local_discovery()


def in_the_bay(robot, ctl):
    """A configuration with the hand inside the stowing bay, just above its floor (a scan of
    joints 2 and 4 from home), where the impact bound makes rows."""
    ib = ctl.impact_bound
    for a in np.linspace(0.2, 1.0, 17):
        for b in np.linspace(-2.6, -1.2, 15):
            q = robot.home.copy()
            q[1], q[3] = a, b
            ctl.model.update(q)
            ib.rows(10.0)
            if any(bx == "bay_floor" and l == "panda_hand" and 0.01 < d < 0.03 for l, bx, d in ib.last):
                return q
    raise RuntimeError("no configuration with the hand just above the bay floor")


def core_ticks(n_contacts, ticks, impact_bound=False):
    from contact_aware_common.config import load_robot, load_scene

    from contact_aware_control.controller import ContactInput, ControllerCore
    from contact_aware_control.trajectory import JointTrajectory

    robot = load_robot("panda")
    ctl = ControllerCore(robot, law="qp", f_max=10.0,
                         impact_bound={"scene": load_scene("stowing")} if impact_bound else None)
    q0 = in_the_bay(robot, ctl) if impact_bound else robot.home
    ctl.start(JointTrajectory([0.0, 100.0], [q0, q0 + 0.3]), 0.0)
    rng = np.random.default_rng(0)
    links = ["panda_link4", "panda_link5", "panda_link6", "panda_hand"]
    contacts = []
    for i in range(n_contacts):
        n = rng.normal(size=3)
        contacts.append(ContactInput(links[i], np.array([0.3, 0.0, 0.5]) + 0.05 * rng.normal(size=3),
                                     n / np.linalg.norm(n), 3.0 + i, 400.0 if i % 2 else float("inf"), "x"))
    q = q0.copy()
    total, qp = [], []
    for k in range(ticks):
        t0 = time.perf_counter()
        out = ctl.tick(k * 1e-3, q, contacts)
        total.append(time.perf_counter() - t0)
        qp.append(out.result.solve_time)
        q = 0.9 * q + 0.1 * out.q_cmd
    total, qp = np.array(total[100:]), np.array(qp[100:])
    return total, qp


def gc_pauses(repeats=5):
    """(min, max) ms of ``gc.collect()`` before and after ``gc.freeze()``."""
    import gc

    import contact_aware_control.controller_node  # noqa: F401  - the node's imports

    core_ticks(4, 100)

    def pause():
        ts = []
        for _ in range(repeats):
            t = time.perf_counter()
            gc.collect()
            ts.append(time.perf_counter() - t)
        return 1e3 * min(ts), 1e3 * max(ts)

    before = pause()
    gc.freeze()
    after = pause()
    gc.unfreeze()
    return before, after


def realtime_run(seconds, container=False):
    from contact_aware_bringup.control_stack import start_stack, stop_stack

    procs = start_stack("stowing", mode="realtime", law="qp", force_limit=10.0,
                        sim_params={"duration": seconds}, container=container)
    sim = procs[-1]
    sim.wait(60 + 3 * seconds)
    stop_stack(procs)
    return {p.name: p.output for p in procs}


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--ticks", type=int, default=5000)
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--container", choices=["no", "yes", "both"], default="both",
                    help="realtime loop with the estimator and the controller in two processes (no), "
                         "in one (yes: control_container), or each in turn (both)")
    ap.add_argument("--realtime-only", action="store_true", help="skip the tick and gc figures")
    a = ap.parse_args()
    if not a.realtime_only:
        print("controller core tick (state in -> command out), microseconds:")
        for m, impact in ((0, False), (1, False), (2, False), (4, False), (0, True), (4, True)):
            tot, qp = core_ticks(m, a.ticks, impact)
            where = " in the bay, impact bound on" if impact else ""
            print(f"  {m} contacts{where}: tick p50 {1e6 * np.median(tot):6.1f} p99 {1e6 * np.percentile(tot, 99):6.1f} "
                  f"max {1e6 * tot.max():7.1f} | QP p50 {1e6 * np.median(qp):6.1f} p99 {1e6 * np.percentile(qp, 99):6.1f}")
        (b0, b1), (a0, a1) = gc_pauses()
        print(f"full garbage collection: {b0:.1f}-{b1:.1f} ms; after gc.freeze(): {a0:.2f}-{a1:.2f} ms")
    for container in {"no": (False,), "yes": (True,), "both": (False, True)}[a.container]:
        out = realtime_run(a.seconds, container)
        how = "estimator and controller in one process" if container else "estimator and controller in two processes"
        for name in ("sim", "controller"):
            m = re.findall(r"(summary: .*|\d+ ticks, .*late.*)", out.get(name, ""))
            print(f"realtime ({how}), {name}: " + (m[-1][:600] if m else out.get(name, "")[-400:]))

if __name__ == "__main__":
    main()
