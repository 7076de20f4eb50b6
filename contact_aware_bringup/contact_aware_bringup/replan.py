"""Planning time in the node against ROS-free, for the same goal, scene, parameters and seed.

    python -m contact_aware_bringup.replan TRIALS_DIR [--only 3,7]

For every run of a trials directory (``trials.csv`` of ``contact_aware_bringup.trials``) the
planner is built as the planner node builds it (the demo's parameters file, the run's
``scene.yaml``, ``impact_force`` and ``band_force_limit`` = the run's f_max, as the demo passes
them) and asked the demo's request (the scene's goal, the run's mode and planner seed,
``optimize_goal``, the demo's time limit) from the robot's home posture, the state the arm holds
before its plan. It prints, per run, the node's planning time (from the trials table), the
ROS-free time, the paths the ROS-free plan's final check refused in its returned mode, and the
result, then the median ratio (over all runs, the runs whose ROS-free plan searched paths, and
the runs planned by both); issue 13's target is a ratio of at most 1.5.

The start differs from the node's by the holding arm's sag (about 1e-4 rad), and a plan within
a time limit depends on wall time, so single runs may differ in result; the ratio is the
figure. Run it alone: it measures wall time.
"""
from __future__ import annotations

import argparse
import csv
import math
import sys
from pathlib import Path

import numpy as np

from contact_aware_common.config import load_params_file, load_robot, load_scene
from contact_aware_common.parameters import effective

from .demo import PLAN_MODES

NODE, PKG, SCHEMA = "contact_aware_planner", "contact_aware_planning", "planner"


def planner_for(scene_file: str, force_limit: float, params: dict):
    """The planner node's ReachPlanner (``ReachPlanner.from_parameters``) for a scene and f_max,
    with ``impact_force`` and ``band_force_limit`` set to f_max as the demo sets them."""
    from contact_aware_planning.planner import ReachPlanner

    overrides = {"impact_force": float(force_limit), "band_force_limit": float(force_limit)}
    get = lambda n: overrides[n] if n in overrides else effective(params, NODE, n, PKG, SCHEMA)  # noqa: E731
    scene = load_scene(scene_file)
    robot = load_robot(get("robot") or scene.robot)
    return ReachPlanner.from_parameters(robot, scene, get), scene, robot


def replan(run_dir: Path, row: dict, params: dict, time_limit: float):
    from contact_aware_planning.planner import PlanRequest

    planner, scene, robot = planner_for(str(run_dir / "scene.yaml"), float(row["force_limit"]), params)
    req = PlanRequest(scene.goal.position, scene.goal.orientation, mode=PLAN_MODES[row["requested_mode"]],
                      time_limit=time_limit, optimize_goal=True, seed=int(row["planner_seed"]))
    return planner.plan(robot.home.copy(), req)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("trials_dir", help="a trials output directory (trials.csv and the runs' scene.yaml)")
    ap.add_argument("--params-file", default="stowing", help="the demo's parameters file (as the trials ran it)")
    ap.add_argument("--time-limit", type=float, default=30.0, help="the demo's planning time limit, s")
    ap.add_argument("--only", default="", help="comma-separated variant indices")
    a = ap.parse_args(argv)
    out = Path(a.trials_dir)
    with open(out / "trials.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    only = {int(x) for x in a.only.split(",") if x.strip()}
    _, params = load_params_file(a.params_file)
    ratios = []
    print(f"{'run':>8} {'mode':>6} {'node s':>8} {'ROS-free s':>10} {'ratio':>6} {'refused':>7}  "
          "node result / ROS-free result")
    for row in rows:
        if only and int(row["index"]) not in only:
            continue
        t_node = float(row.get("planning_time") or "nan")
        if not math.isfinite(t_node) or t_node <= 0:
            continue
        run_dir = out / f"{row['law']}_{int(row['index']):03d}"
        if not (run_dir / "scene.yaml").exists():
            print(f"{run_dir.name}: no scene.yaml, skipped", file=sys.stderr)
            continue
        r = replan(run_dir, row, params, a.time_limit)
        ratio = t_node / r.planning_time if r.planning_time > 0 else math.nan
        # runs that both refuse at once (no valid goal) measure the goal search only
        both = r.code == 0 and row["plan"].startswith("planned")
        ratios.append((ratio, r.code == 0 or "time limit" in r.message, both))
        print(f"{run_dir.name:>8} {row['requested_mode']:>6} {t_node:8.2f} {r.planning_time:10.2f} "
              f"{ratio:6.2f} {r.refused_paths:7d}  {row['plan'][:40]} / {r.message[:40]}", flush=True)
    if ratios:
        all_r = np.array([x for x, _, _ in ratios])
        searched = np.array([x for x, s, _ in ratios if s])
        both = np.array([x for x, _, b in ratios if b])
        print(f"node / ROS-free planning time: median {np.median(all_r):.2f} over {len(all_r)} runs"
              + (f"; {np.median(searched):.2f} over the {len(searched)} whose ROS-free plan searched paths "
                 f"(planned or timed out)" if len(searched) else "")
              + (f"; {np.median(both):.2f} over the {len(both)} planned by both" if len(both) else "")
              + " (target at most 1.5)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
