"""Planner benchmarks (prints figures; not a test).

Over ``--seeds`` seeds of the stowing scene:
* the contact-aware BiTRRT, modes ABOVE and BELOW: success within the time limit, median and
  p90 planning time, band stretch (L / L_max) of the result;
* OMPL's own C++ RRTConnect to the same goal configuration (a) with the bands as obstacles (any
  band deformation is invalid) and (b) with the bands ignored, whose paths are then checked
  with the band model: how often they break the band limit or the allowed-link rule, or need
  the band to pass through the robot;
* time per band-model evaluation (both bands) and per collision check;
* mode ANY (all modes within one time limit) over ``--any-seeds`` seeds: success, and the
  median and largest planning time against the limit (does ANY honour its time limit?).

    python -m contact_aware_planning.benchmark [--seeds 50] [--time-limit 10] [--any-seeds 8]
"""
from __future__ import annotations

import argparse
import time

import numpy as np
from ompl import base as ob
from ompl import geometric as og
from ompl import util as ou

from contact_aware_common.config import load_robot, load_scene

from contact_aware_common.band_model import ABOVE, BELOW
from .ompl_objects import BandDeformationObjective, band_aware_space_information
from .planner import ANY, PlanRequest, ReachPlanner
from .postprocess import densify


def band_check_of_path(ev, path):
    """'ok', or why the path is not acceptable for the bands, the band sides taken from
    continuity (the side on which the band deforms continuously along the path)."""
    states = densify(path, 0.01)
    verdicts = []
    for sides in ((ABOVE, ABOVE), (ABOVE, BELOW), (BELOW, BELOW), (BELOW, ABOVE)):
        prev, ok, why = None, True, "ok"
        for q in states:
            e = ev.evaluate(q, sides)
            L = np.array([b.length for b in e.bands]) if e.bands else None
            if L is not None and prev is not None and np.any(np.abs(L - prev) > 0.02):
                ok, why = False, "band passes through the robot"
                break
            if not e.valid:
                ok, why = False, e.reason
                break
            prev = L
        if ok:
            return "ok"
        verdicts.append(why)
    return min(verdicts, key=lambda w: w != "band passes through the robot")


def rrtconnect(planner, q_start, q_goal, time_limit, bands_as_obstacles):
    ev = planner.ev
    si = ob.SpaceInformation(planner.space)
    n = planner.robot.n

    def valid(s):
        q = np.array([s[i] for i in range(n)])
        if ev.ps.in_collision(q):
            return False
        if bands_as_obstacles:
            for sides in ((ABOVE, ABOVE), (BELOW, BELOW)):
                if any(st.deformation_length > 1e-6 for st in ev.band_states(q, sides)):
                    return False
        return True

    si.setStateValidityChecker(valid)
    si.setStateValidityCheckingResolution(0.005)
    si.setup()
    return _solve_rrtconnect(si, ob.ProblemDefinition(si), q_start, q_goal, time_limit)


def _solve_rrtconnect(si, pdef, q_start, q_goal, time_limit, step=None):
    """OMPL's RRTConnect from q_start to q_goal on ``si``: (path as joint vectors, or None; s)."""
    n = si.getStateDimension()
    s, g = si.allocState(), si.allocState()
    for i in range(n):
        s[i], g[i] = float(q_start[i]), float(q_goal[i])
    pdef.setStartAndGoalStates(s, g)
    rrt = og.RRTConnect(si)
    if step is not None:
        rrt.setRange(step)
    rrt.setProblemDefinition(pdef)
    rrt.setup()
    t0 = time.perf_counter()
    status = rrt.solve(time_limit)
    dt = time.perf_counter() - t0
    if str(status) != "Exact solution":
        return None, dt
    path = pdef.getSolutionPath()
    return [np.array([path.getState(i)[j] for j in range(n)]) for i in range(path.getStateCount())], dt


def rrtconnect_band_aware(planner, q_start, q_goal, mode, time_limit):
    """OMPL's RRTConnect swapped in for the contact-aware BiTRRT: the same space information,
    band-aware validity checker and motion validator (``ompl_objects``) for the mode's sides."""
    sides = planner.ev.sides_for(q_goal, mode)
    si, checker, motion = band_aware_space_information(planner.space, planner.ev, sides, no_contact=False,
                                                       resolution=planner.params.resolution)
    pdef = ob.ProblemDefinition(si)
    pdef.setOptimizationObjective(BandDeformationObjective(si, checker))
    return _solve_rrtconnect(si, pdef, q_start, q_goal, time_limit, step=planner.params.step)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seeds", type=int, default=50)
    ap.add_argument("--time-limit", type=float, default=10.0)
    ap.add_argument("--rrt-runs", type=int, default=20, help="RRTConnect runs per variant (unseeded)")
    ap.add_argument("--skip-bitrrt", action="store_true")
    ap.add_argument("--any-seeds", type=int, default=8, help="seeds of mode ANY (0: skip)")
    a = ap.parse_args()
    for name in ("seeds", "rrt_runs", "any_seeds"):
        if getattr(a, name) < 0:
            ap.error(f"--{name.replace('_', '-')} must be >= 0")
    ou.setLogLevel(ou.LogLevel.LOG_NONE)  # RRTConnect's per-run chatter
    robot, scene = load_robot("panda"), load_scene("stowing")
    planner = ReachPlanner(robot, scene)
    ev = planner.ev
    q = planner.robot.home
    # component timings
    goal_q = None
    r0 = planner.plan(q, PlanRequest(scene.goal.position, scene.goal.orientation, mode=BELOW, seed=0))
    if r0.code == 0:
        goal_q = r0.positions[-1]
    qs = [goal_q if goal_q is not None else q] * 500
    t = time.perf_counter()
    for i, qq in enumerate(qs):
        ev.band_states(qq + (i % 2) * 1e-6, (BELOW, BELOW))
    t_band = (time.perf_counter() - t) / len(qs)
    t = time.perf_counter()
    for i, qq in enumerate(qs):
        ev.ps.in_collision(qq + (i % 2) * 1e-6)
    t_col = (time.perf_counter() - t) / len(qs)
    print(f"band model (2 bands, in contact): {1e6 * t_band:.0f} us per evaluation; "
          f"collision check: {1e6 * t_col:.1f} us")
    goals = {}
    for mode in (ABOVE, BELOW):
        cands, _ = planner.goal_candidates(q, PlanRequest(scene.goal.position, scene.goal.orientation,
                                                          mode=mode), np.random.default_rng(0))
        if mode in cands:
            goals[mode] = cands[mode][0][0]
        if a.skip_bitrrt or a.seeds == 0:
            continue
        times, stretch, ok = [], [], 0
        for seed in range(a.seeds):
            r = planner.plan(q, PlanRequest(scene.goal.position, scene.goal.orientation, mode=mode,
                                            seed=seed, time_limit=a.time_limit))
            times.append(r.planning_time)
            if r.code == 0:
                ok += 1
                stretch.append(r.max_band_stretch)
        times = np.array(times)
        print(f"contact-aware BiTRRT, mode {mode}: success {ok}/{a.seeds} ({100 * ok / a.seeds:.0f} %), "
              f"time median {np.median(times):.2f} s p90 {np.percentile(times, 90):.2f} s, "
              f"band stretch of the result median {np.median(stretch) if stretch else float('nan'):.3f} "
              f"max {max(stretch) if stretch else float('nan'):.3f}", flush=True)
    if a.any_seeds > 0:
        times, ok = [], 0
        for seed in range(a.any_seeds):
            r = planner.plan(q, PlanRequest(scene.goal.position, scene.goal.orientation, mode=ANY,
                                            seed=seed, time_limit=a.time_limit))
            times.append(r.planning_time)
            ok += r.code == 0
        print(f"contact-aware planner, mode ANY, time limit {a.time_limit:g} s: success {ok}/{a.any_seeds}, "
              f"planning time median {np.median(times):.2f} s max {max(times):.2f} s "
              f"({sum(t > a.time_limit for t in times)} over the limit)", flush=True)
    if a.rrt_runs == 0:
        return
    for label, obstacles in (("bands as obstacles", True), ("bands ignored", False)):
        for mode, q_goal in goals.items():
            found, verdicts, times = 0, {}, []
            n = a.rrt_runs
            for _ in range(n):
                path, dt = rrtconnect(planner, q, q_goal, a.time_limit, obstacles)
                times.append(dt)
                if path is not None:
                    found += 1
                    v = band_check_of_path(ev, path)
                    verdicts[v] = verdicts.get(v, 0) + 1
            print(f"OMPL RRTConnect, {label}, goal of mode {mode}: path found {found}/{n}, "
                  f"time median {np.median(times):.2f} s; band check of the paths: {verdicts or '-'}", flush=True)
    for mode, q_goal in goals.items():
        found, verdicts, times = 0, {}, []
        for _ in range(a.rrt_runs):
            path, dt = rrtconnect_band_aware(planner, q, q_goal, mode, a.time_limit)
            times.append(dt)
            if path is not None:
                found += 1
                v = band_check_of_path(ev, path)
                verdicts[v] = verdicts.get(v, 0) + 1
        print(f"OMPL RRTConnect on the band-aware validity checker and motion validator, goal of mode {mode}: "
              f"path found {found}/{a.rrt_runs}, time median {np.median(times):.2f} s; band check of the paths: "
              f"{verdicts or '-'}", flush=True)


if __name__ == "__main__":
    main()
