"""Benchmark of the contact localiser (ROS-free): compute per state and accuracy.

    python -m contact_aware_bringup.bench_localizer [--states 4000] [--refresh 10]
        [--particle-filter] [--candidate-points 3]

The simulator (stowing scene, with its cabinet pose error and the robot file's torque sensor
model: bias, noise, filter lag) pushes the arm with a plain joint impedance ramp (shoulder and
elbow forward) through both bands into the bay. Every state goes through
``ContactLocalizer.update`` as in the node: the per-state path (NNLS on the candidates) is timed
apart from the candidate refresh (band model and box distances), which the node runs in a child
process every time it is free; here the refresh runs every ``--refresh`` states and is timed on
its own. Printed: p50/p99/max of both (the per-state path also in the thread's CPU time, which
a loaded machine does not inflate), and the accuracy against the simulator's contacts (right
link for true contacts above 2 N, median force error per link and for the whole arm).
"""
from __future__ import annotations

import argparse
import time

import numpy as np

from contact_aware_control.contact_localization import ContactLocalizer
from franka_sim_bridge.simulator import make_sim


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--states", type=int, default=4000)
    ap.add_argument("--refresh", type=int, default=10, help="states between candidate refreshes")
    ap.add_argument("--prune-torque", type=float, default=None,
                    help="the localiser's prune_torque (N m; default: the localiser's; 0: no finger pruning)")
    ap.add_argument("--particle-filter", action="store_true",
                    help="the contact particle filter instead of NNLS over all candidates and the pruning")
    ap.add_argument("--candidate-points", type=int, default=1, help="surface points per link and object")
    a = ap.parse_args(argv)
    sim = make_sim("panda", "stowing")
    opts = {} if a.prune_torque is None else {"prune_torque": a.prune_torque}
    opts.update(candidate_points=a.candidate_points, particle_filter={} if a.particle_filter else None)
    loc = ContactLocalizer(sim.robot, sim.scene, refresh_states=0, **opts)
    q0 = sim.robot.home.copy()
    q1 = q0.copy()
    q1[1], q1[3] = 0.2, -1.2  # shoulder and elbow forward: the hand goes through the bands
    per_state, per_state_cpu, refresh = [], [], []
    samples = named = 0
    err, total_err = [], []
    for k in range(a.states):
        sim.set_command(q0 + (q1 - q0) * min(1.0, max(0, k - 300) / 2000))
        sim.step()
        if k % a.refresh == 0:
            t0 = time.perf_counter()
            loc.use_candidates(loc.candidates_at(sim.q))
            refresh.append(time.perf_counter() - t0)
        t0, c0 = time.perf_counter(), time.thread_time()
        out = loc.update(sim.q, sim.external_torques())
        per_state.append(time.perf_counter() - t0)
        per_state_cpu.append(time.thread_time() - c0)
        truth = {}
        for c in sim.contacts():
            truth[c.link] = truth.get(c.link, 0.0) + c.force
        found = {}
        for c in out:
            found[c.link] = found.get(c.link, 0.0) + c.force
        for link, f in truth.items():
            if f > 2.0:
                samples += 1
                named += link in found
                err.append(abs(found.get(link, 0.0) - f))
        if sum(truth.values()) > 2.0:
            total_err.append(abs(sum(found.values()) - sum(truth.values())))
    us = lambda x: np.asarray(x) * 1e6  # noqa: E731
    for name, x in (("per state (NNLS), wall", per_state), ("per state (NNLS), CPU of the thread", per_state_cpu),
                    ("candidate refresh, wall", refresh)):
        x = us(x)
        print(f"[bench_localizer] {name}: p50 {np.percentile(x, 50):.0f} us, p99 {np.percentile(x, 99):.0f} us, "
              f"max {x.max():.0f} us over {len(x)}")
    print(f"[bench_localizer] accuracy: {samples} true contact samples > 2 N, right link "
          f"{100 * named / max(samples, 1):.1f} %, median force error {np.median(err) if err else float('nan'):.2f} N "
          f"per link, {np.median(total_err) if total_err else float('nan'):.2f} N for the arm; "
          f"bias error {np.abs(loc.bias - sim.torque_bias).max():.3f} N m")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
