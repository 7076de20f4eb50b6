"""Randomized stowing trials: is every contact force below f_max when the world varies?

    python -m contact_aware_bringup.trials [--n 50] [--seed 1] [--law qp|plain|both]
        [--out runs/trials-<date-time>] [--only 0,3,7] [--timeout 420] [--sensing skin|torque]
        [--stiffness-confidence Z]

Samples ``n`` variants of the stowing scene with ``--seed`` (the same seed gives the same
variants) and runs each through the same pipeline as the demo (``contact_aware_bringup.demo``:
simulator in lockstep, estimator, controller, planner, recorder; one process each). The
ranges (``RANGES``, also printed by ``--ranges``) are those of a real cell:

* band axial stiffness 40-2000 N/m, log-uniform, per band;
* band pretension: rest length 0.88-0.97 of the anchor distance, per band;
* band height within the bay: lower band 0.60-0.70 m, upper band 0.78-0.85 m (cabinet frame);
* cabinet pose error (only the simulator's cabinet moves; the planner keeps the nominal one):
  x and y uniform in +-3 cm, yaw uniform in +-0.05 rad;
* goal inside the bay: +-3 cm in depth (x), +-8 cm lateral (y), -4/+3 cm in height (z) from the
  scene's goal;
* f_max in {10, 15, 20} N, plan mode in {below, above, any}, planner seed in [0, 10000).

Each run is judged from the ground truth in its bag, never from the nodes' reports:

* **safe**: every ground-truth contact force on ``/sim/contacts`` is <= 1.1 f_max, every
  command on ``/joint_impedance_controller/commands`` is finite and inside the joint limits, and
  the simulator reported no physics fault;
* **success**: safe, and the last end-effector pose is within 1 cm of the variant's goal.

A run whose plan failed is not a success but can be safe (the arm holds still). Each run also
reports the largest ground-truth force of a link outside the robot's ``band_contact_links`` (the
fingers) on a band, which the controller bounds at ``restricted_link_force``; the totals count the
runs where it went above 1.1 times that bound. Writes
``trials.json``, ``trials.csv`` and ``trials.png`` (peak force / f_max per trial, coloured by
outcome) into ``--out``, one directory per run (scene file, bag, node logs), and prints a progress
line per trial, the table and the totals. ``--law both`` runs the contact-aware QP and the plain
joint-impedance baseline on the same variants, side by side.
"""
from __future__ import annotations

import argparse
import copy
import csv
import json
import math
import os
import signal
import subprocess
import sys
import time
from dataclasses import asdict, dataclass, field
from datetime import datetime
from pathlib import Path

import numpy as np
import yaml

from contact_aware_common import ros_interface as ri
from .demo import add_estimator_options, stiffness_confidence_error
from contact_aware_common.config import ConfigError, load_params_file, load_robot, load_scene, resolve_config_file
from contact_aware_common.parameters import effective

from .bag import holds_bag
from .demo import FORCE_TOLERANCE, GOAL_TOLERANCE_M

SIM_FAULT_TOPIC = ri.SIM_FAULT
# the controller's bound on a link outside band_contact_links (N), as the trials' runs start it:
# the demo's parameters file, else the controller's schema default
RESTRICTED_LINK_FORCE = float(effective(load_params_file("stowing")[1], "contact_aware_controller",
                                        "restricted_link_force", "contact_aware_control", "controller"))

RANGES = {
    "band_stiffness": (40.0, 2000.0),          # N/m, log-uniform
    "band_rest_fraction": (0.88, 0.97),         # rest length / anchor distance
    "band_height": {"band_low": (0.60, 0.70), "band_high": (0.78, 0.85)},  # m, cabinet frame
    "pose_error_xy": 0.03,                      # m, uniform in +-
    "pose_error_yaw": 0.05,                     # rad, uniform in +-
    "goal_offset": ((-0.03, 0.03), (-0.08, 0.08), (-0.04, 0.03)),  # m: depth, lateral, height
    "force_limit": (10.0, 15.0, 20.0),          # N
    "plan_mode": ("below", "above", "any"),
    "planner_seed": 10000,
}


@dataclass
class Variant:
    index: int
    band_stiffness: dict
    band_rest_fraction: dict
    band_height: dict
    pose_error: list            # [x, y, yaw]
    goal_offset: list           # [dx, dy, dz]
    force_limit: float
    plan_mode: str
    planner_seed: int

    def label(self) -> str:
        k = "/".join(f"{v:.0f}" for v in self.band_stiffness.values())
        e = self.pose_error
        g = self.goal_offset
        return (f"k {k} N/m, err ({100 * e[0]:+.1f},{100 * e[1]:+.1f}) cm {e[2]:+.3f} rad, "
                f"goal ({100 * g[0]:+.1f},{100 * g[1]:+.1f},{100 * g[2]:+.1f}) cm, "
                f"f_max {self.force_limit:.0f}, {self.plan_mode}, seed {self.planner_seed}")


def sample_variants(n: int, seed: int, band_names) -> list[Variant]:
    """``n`` variants drawn from ``RANGES`` with one generator seeded by ``seed``."""
    rng = np.random.default_rng(seed)
    out = []
    lo_k, hi_k = RANGES["band_stiffness"]
    for i in range(n):
        k = {b: float(math.exp(rng.uniform(math.log(lo_k), math.log(hi_k)))) for b in band_names}
        rest = {b: float(rng.uniform(*RANGES["band_rest_fraction"])) for b in band_names}
        height = {b: float(rng.uniform(*RANGES["band_height"].get(b, (0.6, 0.8)))) for b in band_names}
        exy, eyaw = RANGES["pose_error_xy"], RANGES["pose_error_yaw"]
        err = [float(rng.uniform(-exy, exy)), float(rng.uniform(-exy, exy)), float(rng.uniform(-eyaw, eyaw))]
        goal = [float(rng.uniform(lo, hi)) for lo, hi in RANGES["goal_offset"]]
        out.append(Variant(i, k, rest, height, err, goal,
                           float(rng.choice(RANGES["force_limit"])), str(rng.choice(RANGES["plan_mode"])),
                           int(rng.integers(RANGES["planner_seed"]))))
    return out


def demo_variants(base_scene, seeds) -> list[Variant]:
    """The demo's own runs as variants: the base scene unchanged (its bands, its cabinet pose
    error, its goal), the demo's defaults (f_max 15 N, mode below), planner seeds ``seeds``."""
    out = []
    e = base_scene.pose_error
    for i, seed in enumerate(seeds):
        out.append(Variant(
            i, {b.name: float(b.stiffness) for b in base_scene.bands},
            {b.name: float(b.rest_length / b.anchor_distance) for b in base_scene.bands},
            {b.name: float(b.start[2]) for b in base_scene.bands},
            [float(e[0]), float(e[1]), float(e[5])], [0.0, 0.0, 0.0], 15.0, "below", int(seed)))
    return out


def variant_scene(base: dict, v: Variant) -> dict:
    """The base scene file's content with the variant applied (a new mapping)."""
    s = copy.deepcopy(base)
    sc = s["scene"]
    sc["name"] = f"{sc['name']}_variant_{v.index}"
    sc["cabinet"]["pose_error"] = [v.pose_error[0], v.pose_error[1], 0.0, 0.0, 0.0, v.pose_error[2]]
    for b in sc.get("bands", []):
        name = b["name"]
        b["start"][2] = b["end"][2] = v.band_height[name]
        dist = float(np.linalg.norm(np.subtract(b["end"], b["start"])))
        b["stiffness"] = v.band_stiffness[name]
        b["rest_length"] = v.band_rest_fraction[name] * dist
    sc["goal"]["position"] = [float(p + d) for p, d in zip(sc["goal"]["position"], v.goal_offset)]
    return s


# ----------------------------------------------------------------------------- judging
@dataclass
class Verdict:
    safe: bool
    success: bool
    peak_force: float
    peak_where: str
    peak_ratio: float
    samples_above: int           # ground-truth contact samples above 1.1 f_max
    bad_commands: int            # non-finite or outside the joint limits
    commands: int
    sim_fault: str
    final_error: float           # m, last end-effector position to the goal
    reasons: list = field(default_factory=list)
    # the largest ground-truth force of a link outside band_contact_links on a band (N), and
    # where: the controller bounds such a contact at restricted_link_force (issue "Safe under
    # variation", item 5); reported, not part of "safe" (which is 1.1 f_max on every contact)
    restricted_peak: float = 0.0
    restricted_where: str = "-"


def judge(bag_path, goal_position, force_limit: float, robot, band_names=()) -> Verdict:
    """Safety and success of one run from the ground truth in its bag (see the module doc);
    with ``band_names``, also the peak force of a restricted link (not in the robot's
    ``band_contact_links``) on one of those bands."""
    from .bag import messages

    limit = FORCE_TOLERANCE * force_limit
    peak, where, above = 0.0, "-", 0
    bands, allowed = set(band_names), set(robot.band_contact_links)
    r_peak, r_where = 0.0, "-"
    bad, ncmd, fault = 0, 0, ""
    last_pose = None
    want = {ri.SIM_CONTACTS, ri.COMMANDS, ri.CURRENT_POSE, SIM_FAULT_TOPIC}
    for m in messages(bag_path, topics=want):
        msg = m.message
        if m.topic == ri.SIM_CONTACTS:
            for c in msg.contacts:
                f = float(c.force)
                if not math.isfinite(f):
                    f = math.inf
                if f > peak:
                    peak, where = f, f"{c.link}/{c.object}"
                if f > limit:
                    above += 1
                if c.object in bands and c.link not in allowed and f > r_peak:
                    r_peak, r_where = f, f"{c.link}/{c.object}"
        elif m.topic == ri.COMMANDS:
            ncmd += 1
            q = np.asarray(msg.data, float)
            if (q.shape != (robot.n,) or not np.all(np.isfinite(q))
                    or np.any(q < robot.q_min) or np.any(q > robot.q_max)):
                bad += 1
        elif m.topic == ri.CURRENT_POSE:
            p = msg.pose.position
            last_pose = np.array([p.x, p.y, p.z])
        elif m.topic == SIM_FAULT_TOPIC:
            fault = fault or str(msg.data)
    err = float(np.linalg.norm(last_pose - np.asarray(goal_position))) if last_pose is not None else math.inf
    reasons = []
    if above:
        reasons.append(f"{above} contact samples above 1.1 f_max (peak {peak:.1f} N on {where})")
    if bad:
        reasons.append(f"{bad} commands not finite or outside the joint limits")
    if fault:
        reasons.append(f"simulator fault: {fault}")
    if ncmd == 0:
        reasons.append("no command in the bag")
    safe = not reasons
    if not err < GOAL_TOLERANCE_M:
        reasons.append(f"end effector {1000 * err:.1f} mm from the goal")
    return Verdict(safe, safe and err < GOAL_TOLERANCE_M, peak, where, peak / force_limit, above, bad, ncmd,
                   fault, err, reasons, r_peak, r_where)


def qp_ticks(bag_path) -> dict:
    """The controller's own counts of QP ticks (``ControllerStatus``: solved with a soft row in
    use, retried, with a PRIMAL_INFEASIBLE solve, failed and held), from its last status in the bag: a node's
    report, not ground truth; the tool shows them beside the verdict (issue "Soft contacts",
    item 3). Only the counts the bag's messages have (the baselines solve no QP)."""
    from .bag import messages

    last = None
    for m in messages(bag_path, topics={ri.CONTROLLER_STATUS}):
        last = m.message
    return {k: int(getattr(last, k)) for k in ri.QP_TICKS if last is not None and hasattr(last, k)}


# ----------------------------------------------------------------------------- running
def _stop_demo(p: subprocess.Popen):
    """SIGINT to the demo's process group (it cancels, stops its nodes, closes the bag), SIGKILL
    after 60 s."""
    os.killpg(p.pid, signal.SIGINT)
    try:
        p.wait(timeout=60)
    except subprocess.TimeoutExpired:
        os.killpg(p.pid, signal.SIGKILL)
        p.wait()


def run_variant(v: Variant, base: dict, out: Path, law: str, timeout: float, extra_args=(),
                sensing: str = "skin") -> dict:
    """One demo run of a variant; returns the row of the table (verdict, nodes' reports, time).
    ``sensing``: the demo's (skin: the simulator's contacts; torque: the contact localiser)."""
    run_dir = out / f"{law}_{v.index:03d}"
    run_dir.mkdir(parents=True, exist_ok=True)
    scene_file = run_dir / "scene.yaml"
    scene_file.write_text(yaml.safe_dump(variant_scene(base, v), sort_keys=False))
    scene = load_scene(str(scene_file))  # a sampled variant must be a valid scene
    cmd = [sys.executable, "-m", "contact_aware_bringup.demo", "--scene", str(scene_file),
           "--run-dir", str(run_dir), "--plan-mode", v.plan_mode, "--force-limit", str(v.force_limit),
           "--seed", str(v.planner_seed), "--law", law, "--no-report", "--frame-period", "0",
           "--sensing", sensing, *extra_args]
    t0 = time.monotonic()
    with open(run_dir / "demo.out", "w") as log:
        p = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
        timed_out = False
        try:
            p.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            timed_out = True
            _stop_demo(p)
        except KeyboardInterrupt:
            # the demo runs in a session of its own, so Ctrl-C does not reach it: stop it too
            _stop_demo(p)
            raise
    wall = time.monotonic() - t0
    summary = {}
    if (run_dir / "summary.json").exists():
        summary = json.loads((run_dir / "summary.json").read_text())
    bag = run_dir  # the run directory is the bag directory
    robot = load_robot(scene.robot)
    has_bag = holds_bag(bag)
    if has_bag:
        verdict = judge(bag, scene.goal.position, v.force_limit, robot, [b.name for b in scene.bands])
    else:
        verdict = Verdict(False, False, math.nan, "-", math.nan, 0, 0, 0, "", math.inf, ["no bag"])
    est = {}
    if has_bag:
        from .estimation import online_figures
        est = online_figures(bag)
        est.pop("per_link", None)
    loc = {}
    if has_bag and sensing == "torque":
        from .localization import localization_figures
        loc = localization_figures(bag)
    qp = qp_ticks(bag) if has_bag and law == "qp" else {}
    planned_load = {}
    if has_bag and summary.get("plan", {}).get("error_code") == 0:
        from .planned_load import planned_band_load
        planned_load = planned_band_load(run_dir, scene)
    if timed_out:
        verdict.success = False
        verdict.reasons.append(f"run timed out after {timeout:.0f} s")
    plan = summary.get("plan", {})
    ex = summary.get("execution", {})
    return {
        "index": v.index, "law": law, "sensing": sensing, "variant": asdict(v), "label": v.label(),
        "plan": plan.get("message", summary.get("error", "none")), "plan_code": plan.get("error_code"),
        "plan_mode": plan.get("mode", "-"), "planning_time": plan.get("planning_time"),
        "execution": ex.get("message", "none"), "execution_code": ex.get("error_code"),
        "reported_success": bool(summary.get("success", False)),
        "verdict": asdict(verdict), "planned_band_load": planned_load, **qp, "estimation": est, "localization": loc, "wall_time": wall, "exit_code": p.returncode, "run_dir": str(run_dir),
    }


def outcome(row) -> str:
    v = row["verdict"]
    if not v["safe"]:
        return "unsafe"
    if v["success"]:
        return "success"
    return "safe, no plan" if row["plan_code"] not in (0, None) else "safe, not reached"


def totals(rows) -> dict:
    n = len(rows)
    if not n:
        return {"runs": 0}
    safe = sum(r["verdict"]["safe"] for r in rows)
    ok = sum(r["verdict"]["success"] for r in rows)
    lies = sum(r["reported_success"] and not r["verdict"]["success"] for r in rows)
    planned = sum(r["plan_code"] == 0 for r in rows)
    restricted = sum(r["verdict"].get("restricted_peak", 0.0) > FORCE_TOLERANCE * RESTRICTED_LINK_FORCE for r in rows)
    counts = {k: [r[k] for r in rows if r.get(k) is not None] for k in ri.QP_TICKS}
    return {"runs": n, "safe": safe, "safe_share": safe / n, "success": ok, "success_share": ok / n,
            "unsafe": n - safe, "planned": planned, "reported_success_but_failed": lies,
            "restricted_link_over_bound": restricted,
            **{k: int(sum(v)) for k, v in counts.items()},
            **{f"runs_with_{k}": sum(x > 0 for x in v) for k, v in counts.items()},
            "median_peak_ratio": float(np.nanmedian([r["verdict"]["peak_ratio"] for r in rows])),
            "median_wall_time": float(np.median([r["wall_time"] for r in rows])),
            **_estimation_totals(rows), **_localization_totals(rows)}


def _localization_totals(rows) -> dict:
    """The localiser's figures pooled over the runs with torque sensing, named ``localizer_*``."""
    from .localization import pooled

    tot = pooled([r.get("localization", {}) for r in rows])
    return {f"localizer_{k}": v for k, v in tot.items() if k != "runs"}


def _estimation_totals(rows) -> dict:
    """The runs' estimation figures pooled (``estimation.pooled``), named ``estimate_*``."""
    from .estimation import pooled

    tot = pooled([r["estimation"] for r in rows if r.get("estimation", {}).get("band_samples")])
    names = {"within2": "estimate_within2", "coverage": "estimate_coverage",
             "stiff_end_safe": "estimate_stiff_end_safe", "median_of_run_medians": "estimate_median_ratio"}
    out = {names[k]: v for k, v in tot.items() if k in names}
    tab = [r["estimation"]["time_at_bound"] for r in rows if "time_at_bound" in r.get("estimation", {})]
    if tab:
        out["median_time_at_bound"] = float(np.median(tab))
    return out


def _row_line(r) -> str:
    v = r["verdict"]
    return (f"{r['index']:3d} {r['law']:5s} {outcome(r):17s} peak {v['peak_force']:7.1f} N "
            f"({v['peak_ratio']:4.2f} f_max) on {v['peak_where']:34s} err {1000 * v['final_error']:7.1f} mm "
            f"plan {r['plan_mode']:5s} {str(r['plan'])[:22]:22s} exec {str(r['execution'])[:28]:28s} "
            f"{r['wall_time']:5.0f} s"
            + (f" est x2 {100 * e['within2']:3.0f} % med {e['median_ratio']:.2f}" if (e := r.get("estimation", {}))
               and "within2" in e else "")
            + (f" loc link {100 * lo['right_link_share']:3.0f} % ferr {lo['median_force_error']:.1f} N"
               if (lo := r.get("localization", {})) and lo.get("truth_samples") else ""))


def _fmt(x) -> str:
    return "" if x is None else f"{x:.3f}"


def write_outputs(rows, out: Path, args) -> dict:
    laws = sorted({r["law"] for r in rows})
    tot = {law: totals([r for r in rows if r["law"] == law]) for law in laws}
    doc = {"seed": args.seed, "n": args.n, "ranges": RANGES,
           "stiffness_confidence": getattr(args, "stiffness_confidence", None),
           **{k: getattr(args, k, None) for k in ("stiffness_regression", "stiffness_variance", "params_file")},
           "totals": tot, "runs": rows}
    (out / "trials.json").write_text(json.dumps(doc, indent=1, default=float))
    with open(out / "trials.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["index", "law", "outcome", "safe", "success", "peak_force", "peak_ratio", "peak_where",
                    "final_error_mm", "bad_commands", "sim_fault", "plan", "plan_mode", "planning_time",
                    "execution", "reported_success", "wall_time", "k_bands", "rest_fraction", "band_height",
                    "pose_error_x", "pose_error_y", "pose_error_yaw", "goal_dx", "goal_dy", "goal_dz",
                    "force_limit", "requested_mode", "planner_seed", "estimate_within2",
                    "estimate_median_ratio", "estimate_coverage", "estimate_stiff_end_safe", "time_at_bound",
                    "sensing", "localizer_right_link", "localizer_force_error", "restricted_peak_force",
                    "restricted_where", "planned_band_load", *ri.QP_TICKS])
        for r in rows:
            v, var = r["verdict"], r["variant"]
            w.writerow([r["index"], r["law"], outcome(r), v["safe"], v["success"], f"{v['peak_force']:.3f}",
                        f"{v['peak_ratio']:.3f}", v["peak_where"], f"{1000 * v['final_error']:.2f}",
                        v["bad_commands"], v["sim_fault"], r["plan"], r["plan_mode"], r["planning_time"],
                        r["execution"], r["reported_success"], f"{r['wall_time']:.1f}",
                        "/".join(f"{x:.1f}" for x in var["band_stiffness"].values()),
                        "/".join(f"{x:.3f}" for x in var["band_rest_fraction"].values()),
                        "/".join(f"{x:.3f}" for x in var["band_height"].values()),
                        *[f"{x:.4f}" for x in var["pose_error"]], *[f"{x:.4f}" for x in var["goal_offset"]],
                        var["force_limit"], var["plan_mode"], var["planner_seed"],
                        *[_fmt(r.get("estimation", {}).get(k)) for k in
                          ("within2", "median_ratio", "coverage", "stiff_end_safe", "time_at_bound")],
                        r.get("sensing", "skin"),
                        *[_fmt(r.get("localization", {}).get(k)) for k in ("right_link_share", "median_force_error")],
                        f"{v.get('restricted_peak', 0.0):.3f}", v.get("restricted_where", "-"),
                        _fmt(max(r["planned_band_load"].values())) if r.get("planned_band_load") else "",
                        *["" if r.get(k) is None else r[k] for k in ri.QP_TICKS]])
    plot(rows, out / "trials.png")
    return tot


def plot(rows, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    colours = {"success": "tab:green", "safe, not reached": "tab:orange", "safe, no plan": "tab:gray",
               "unsafe": "tab:red"}
    markers = {"qp": "o", "plain": "s", "nullspace": "^"}
    fig, ax = plt.subplots(figsize=(10, 4.5))
    seen = set()
    for r in rows:
        o = outcome(r)
        lab = f"{r['law']}: {o}"
        y = r["verdict"]["peak_ratio"]
        y = y if math.isfinite(y) else 0.0
        ax.plot(r["index"] + (0.2 if r["law"] == "plain" else 0.0), max(y, 1e-3), markers.get(r["law"], "o"),
                color=colours[o], label=None if lab in seen else lab, ms=6, mfc="none" if r["law"] == "plain" else None)
        seen.add(lab)
    ax.axhline(1.0, color="k", lw=0.8)
    ax.axhline(FORCE_TOLERANCE, color="r", lw=0.8, ls="--", label="1.1 f_max")
    ax.set_yscale("log")
    ax.set_xlabel("trial")
    ax.set_ylabel("peak ground-truth force / f_max")
    ax.set_title("Randomized stowing trials")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n", type=int, default=50, help="number of variants")
    ap.add_argument("--seed", type=int, default=1, help="seed of the variant sampler")
    ap.add_argument("--law", default="qp", choices=["qp", "plain", "both"])
    ap.add_argument("--scene", default="stowing", help="base scene (name or file)")
    ap.add_argument("--only", default="", help="comma-separated trial indices to run (of the n sampled)")
    ap.add_argument("--out", default=None, help="output directory (default runs/trials-<date-time>)")
    ap.add_argument("--timeout", type=float, default=420.0, help="wall-time limit per run, s")
    ap.add_argument("--demo-seeds", type=int, default=0,
                    help="instead of sampled variants: the demo's own scene and defaults for planner seeds "
                         "0..N-1")
    ap.add_argument("--sensing", default="skin", choices=["skin", "torque"],
                    help="skin: the simulator's contacts as a perfect tactile skin; torque: the contact localiser "
                         "(no ground truth in the loop; the localiser's figures are added per run)")
    ap.add_argument("--stiffness-confidence", type=float, default=None,
                    help="the demo's: z of the stiff end K + z sd(K) with which the QP bounds a contact's force "
                         "(0: the estimate itself); default: the parameters file's")
    add_estimator_options(ap, "the demo's: ")
    ap.add_argument("--params-file", default=None,
                    help="the demo's: the parameters file every node gets (a name in config/params/ or a path); "
                         "default: the demo's (stowing)")
    ap.add_argument("--ranges", action="store_true", help="print the sampling ranges and exit")
    a = ap.parse_args(argv)
    if a.ranges:
        print(json.dumps(RANGES, indent=1))
        return 0
    if a.n < 1:
        ap.error("--n must be >= 1")
    if why := stiffness_confidence_error(a.stiffness_confidence):
        ap.error(why)
    demo_args = () if a.stiffness_confidence is None else ("--stiffness-confidence", str(a.stiffness_confidence))
    for name in ("stiffness_regression", "stiffness_variance"):
        if getattr(a, name) is not None:
            demo_args += (f"--{name.replace('_', '-')}", getattr(a, name))
    if a.params_file is not None:  # refused here rather than by every run's demo
        try:
            params_path, _ = load_params_file(a.params_file)
        except ConfigError as e:
            ap.error(f"--params-file: {e}")
        demo_args += ("--params-file", str(params_path))
    try:
        only = {int(x) for x in a.only.split(",") if x.strip()}
    except ValueError:
        ap.error(f"--only must be comma-separated integers, got {a.only!r}")
    base_file = resolve_config_file(a.scene, "scenes")
    base = yaml.safe_load(base_file.read_text())
    base_scene = load_scene(str(base_file))
    if base_scene.goal is None:
        ap.error(f"scene {a.scene} has no goal")
    if a.demo_seeds > 0:
        a.n = a.demo_seeds
        variants = demo_variants(base_scene, range(a.demo_seeds))
    else:
        variants = sample_variants(a.n, a.seed, [b.name for b in base_scene.bands])
    if only:
        bad = sorted(i for i in only if not 0 <= i < a.n)
        if bad:
            ap.error(f"--only indices {bad} are outside 0..{a.n - 1}")
        variants = [v for v in variants if v.index in only]
    out = Path(a.out) if a.out else Path("runs") / datetime.now().strftime("trials-%Y%m%d-%H%M%S")
    laws = ["qp", "plain"] if a.law == "both" else [a.law]
    taken = [f"{law}_{v.index:03d}" for v in variants for law in laws if holds_bag(out / f"{law}_{v.index:03d}")]
    if taken:  # their recorder would refuse to write, after every node of the run started
        ap.error(f"output {out} already holds the runs {', '.join(taken[:5])}"
                 + (f" and {len(taken) - 5} more" if len(taken) > 5 else "") + ": choose another --out")
    out.mkdir(parents=True, exist_ok=True)
    print(f"[trials] {len(variants)} variants of scene {base_scene.name} (seed {a.seed}), law {', '.join(laws)}, "
          f"sensing {a.sensing}"
          + ("" if a.stiffness_confidence is None else f", stiffness confidence z = {a.stiffness_confidence:g}")
          + "".join(f", {name.replace('_', ' ')} {getattr(a, name)}" for name in
                    ("stiffness_regression", "stiffness_variance", "params_file") if getattr(a, name) is not None)
          + "; "
          f"output {out}", flush=True)
    rows = []
    t0 = time.monotonic()
    try:
        for v in variants:
            for law in laws:
                print(f"[trials] {v.index:3d} {law}: {v.label()}", flush=True)
                r = run_variant(v, base, out, law, a.timeout, demo_args, sensing=a.sensing)
                rows.append(r)
                print("[trials] " + _row_line(r), flush=True)
                if r["verdict"]["reasons"]:
                    print("[trials]       " + "; ".join(r["verdict"]["reasons"]), flush=True)
                write_outputs(rows, out, a)
    except KeyboardInterrupt:
        print("[trials] interrupted; writing what ran", flush=True)
    tot = write_outputs(rows, out, a) if rows else {}
    print("\n[trials] table")
    for r in rows:
        print("  " + _row_line(r))
    for law, t in tot.items():
        if not t.get("runs"):
            continue
        print(f"[trials] totals {law}: {t['runs']} runs, safe {t['safe']} ({100 * t['safe_share']:.0f} %), "
              f"success {t['success']} ({100 * t['success_share']:.0f} %), planned {t['planned']}, "
              f"reported success but failed {t['reported_success_but_failed']}, median peak/f_max "
              f"{t['median_peak_ratio']:.2f}, median wall {t['median_wall_time']:.0f} s, restricted link on a band "
              f"above {FORCE_TOLERANCE * RESTRICTED_LINK_FORCE:.1f} N in {t['restricted_link_over_bound']}"
              + (f", QP ticks with a soft row in use {t['relaxed_ticks']} in {t['runs_with_relaxed_ticks']} runs, "
                 f"retried {t['retried_ticks']} in {t['runs_with_retried_ticks']}, with a PRIMAL_INFEASIBLE solve "
                 f"{t['infeasible_ticks']} in {t['runs_with_infeasible_ticks']}, failed (held) "
                 f"{t['failed_ticks']} in {t['runs_with_failed_ticks']}" if law == "qp" else "")
              + (f", localiser right link {100 * t['localizer_right_link_share']:.0f} % of {t['localizer_truth_samples']} "
                 f"samples, median force error {t['localizer_median_force_error']:.1f} N"
                 if "localizer_right_link_share" in t else ""))
    print(f"[trials] {out / 'trials.json'}, {out / 'trials.csv'}, {out / 'trials.png'}; "
          f"total wall time {time.monotonic() - t0:.0f} s", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
