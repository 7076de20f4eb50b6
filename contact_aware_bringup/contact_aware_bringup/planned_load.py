"""The band force a recorded plan asks for, against the ground truth of its run.

    python -m contact_aware_bringup.planned_load RUN_DIR [RUN_DIR ...]

A run directory is the demo's (or one trial's): its bag, ``scene.yaml`` (when the scene was a
file) and ``summary.json``. From the bag's latched ``/contact_aware_planner/planned_trajectory``
and the run's scene, it evaluates the planner's band model (``StateEvaluator``, the nominal
cabinet and bands) at every trajectory point, on the band sides the planner used (the plan's
mode at its goal, ``sides_for``), and prints for each band the largest *load* along the plan:
the force the band presses the robot with in the model, ``T sum_k |u_k + v_k|``
(``band_model``), next to the ground truth: the largest sum over links of the simulator's
contact forces on that band (``/sim/contacts``), at one sample. The planner bounds the load by
``band_force_limit`` (= f_max) since that parameter exists; plans recorded before it were not.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np

from contact_aware_common.config import load_robot, load_scene
from contact_aware_planning.validity import StateEvaluator

from .bag import holds_bag, messages, run_scene_file

MODES = {"NO_CONTACT": 0, "ABOVE": 1, "BELOW": 2}


def planned_band_load(run_dir, scene=None) -> dict:
    """{band name: largest load along the plan (N)}; {} when the bag holds no plan."""
    run_dir = Path(run_dir)
    summary = json.loads((run_dir / "summary.json").read_text()) if (run_dir / "summary.json").exists() else {}
    if scene is None:
        scene = load_scene(run_scene_file(run_dir))
    plan = next((m.message for m in messages(run_dir, ["/contact_aware_planner/planned_trajectory"])), None)
    if plan is None or not plan.points:
        return {}
    ev = StateEvaluator(load_robot(scene.robot), scene)
    Q = np.array([p.positions for p in plan.points], float)
    mode = MODES.get(summary.get("plan", {}).get("mode"), None)
    sides = ev.sides_for(Q[-1], mode) if mode is not None else None
    if sides is None:  # mode unknown: the side that loads each band the most (an upper bound)
        sides_list = [tuple([s] * len(scene.bands)) for s in (1, 2)]
    else:
        sides_list = [sides]
    out = {b.name: 0.0 for b in scene.bands}
    for sides in sides_list:
        for q in Q:
            for b, st in zip(scene.bands, ev.band_states(q, sides)):
                out[b.name] = max(out[b.name], float(st.load))
    return out


def measured_band_load(run_dir) -> dict:
    """{band name: largest sum over links of the ground-truth contact forces on it (N)}."""
    out = defaultdict(float)
    for m in messages(run_dir, ["/sim/contacts"]):
        per = defaultdict(float)
        for c in m.message.contacts:
            per[c.object] += c.force
        for k, v in per.items():
            out[k] = max(out[k], v)
    return dict(out)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("runs", nargs="+", help="run directories (each a bag with summary.json)")
    a = ap.parse_args(argv)
    for d in map(Path, a.runs):
        if not holds_bag(d):
            print(f"{d}: no bag", file=sys.stderr)
            continue
        summary = json.loads((d / "summary.json").read_text()) if (d / "summary.json").exists() else {}
        f_max = float(summary.get("force_limit", math.nan))
        planned = planned_band_load(d)
        if not planned:
            print(f"{d.name}: no plan")
            continue
        measured = measured_band_load(d)
        cells = ", ".join(f"{b} planned {v:6.1f} N ({v / f_max:4.2f} f_max) measured {measured.get(b, 0.0):6.1f} N"
                          for b, v in planned.items())
        print(f"{d.name}: f_max {f_max:.0f} N; {cells}; {summary.get('execution', {}).get('message', '-')}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
