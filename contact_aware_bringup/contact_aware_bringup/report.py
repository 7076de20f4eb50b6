"""Run report: turns a bag of a run into figures and a short text summary (ROS-free).

    python -m contact_aware_bringup.report RUN.mcap [--out DIR] [--scene stowing]

Writes into ``DIR`` (default: ``report/`` next to the bag):

* ``forces.png``: ground-truth force of every contact (link / object) over time, with f_max
  and 1.1 f_max;
* ``tracking.png``: the controller's tracking error ||q_ref - q||;
* ``stiffness.png``: the estimator's stiffness per object with its 2-sigma band, against the
  simulator's true normal stiffness of the same object's strongest contact;
* ``bands.png``: length of each band against its rest length and L_max;
* ``joints.png``: planned and executed joint paths, aligned at the start of tracking;
* ``frames.png``: a strip of the rendered frames, if the run wrote any (``frames/``);
* ``report.txt``: the figures in numbers.

Time is the stamp of each message (simulation time in lockstep runs), from the first message.
"""
from __future__ import annotations

import argparse
import math
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np

from contact_aware_msgs.msg import ControllerStatus
from contact_aware_common import ros_interface as ri

from .bag import messages

TOPICS = {
    "contacts": ri.SIM_CONTACTS,
    "estimated": ri.CONTACTS_ESTIMATED,
    "status": ri.CONTROLLER_STATUS,
    "bands": ri.SIM_BANDS,
    "planned": ri.PLANNED_TRAJECTORY,
    "pose": ri.CURRENT_POSE,
}
TRACKING = ControllerStatus.MODE_TRACKING


def _t(header) -> float:
    return ri.seconds_from_stamp(header.stamp)


class RunData:
    """The series of one run, read from its bag."""

    def __init__(self, bag):
        self.forces = defaultdict(list)        # "link/object" -> [(t, f)]
        self.truth_k = defaultdict(list)       # "link/band" -> [(t, true normal stiffness, force)]
        self.est_k = defaultdict(list)         # "link/band" -> [(t, k, variance)]
        self.status = []                       # (t, mode, tracking_error, q, q_ref, force_limit)
        self.qp_ticks = {}                     # the controller's QP tick counts (ControllerStatus)
        self.bands = defaultdict(list)         # name -> [(t, length)]
        self.band_limits = {}                  # name -> (rest_length, max_length)
        self.planned = None                    # (times, positions)
        self.pose = []                         # (t, xyz)
        self.counts = defaultdict(int)
        want = set(TOPICS.values())
        for m in messages(bag, topics=want):
            self.counts[m.topic] += 1
            msg = m.message
            if m.topic == TOPICS["planned"]:
                times = [ri.seconds_from_stamp(p.time_from_start) for p in msg.points]
                self.planned = (np.array(times), np.array([list(p.positions) for p in msg.points]))
                continue
            t = _t(msg.header)
            if m.topic == TOPICS["contacts"]:
                for c in msg.contacts:
                    self.forces[f"{c.link}/{c.object}"].append((t, c.force))
                    if c.object.startswith("band"):
                        self.truth_k[f"{c.link}/{c.object}"].append((t, c.stiffness, c.force))
            elif m.topic == TOPICS["estimated"]:
                for c in msg.contacts:
                    if c.object.startswith("band"):
                        self.est_k[f"{c.link}/{c.object}"].append((t, c.stiffness, c.stiffness_variance))
            elif m.topic == TOPICS["status"]:
                self.status.append((t, msg.mode, msg.tracking_error, np.array(msg.q), np.array(msg.q_ref),
                                    msg.force_limit))
                self.qp_ticks = {k: int(getattr(msg, k)) for k in ri.QP_TICKS if hasattr(msg, k)}  # cumulative: the last counts
            elif m.topic == TOPICS["bands"]:
                for name, length, rest, lmax in zip(msg.names, msg.length, msg.rest_length, msg.max_length):
                    self.bands[name].append((t, length))
                    self.band_limits[name] = (rest, lmax)
            elif m.topic == TOPICS["pose"]:
                p = msg.pose.position
                self.pose.append((t, np.array([p.x, p.y, p.z])))
        stamps = [s[0] for s in self.status] + [p[0] for p in self.pose]
        self.t0 = min(stamps) if stamps else 0.0
        self.f_max = next((s[5] for s in reversed(self.status) if s[5] > 0), math.nan)
        tracking = [s[0] for s in self.status if s[1] == TRACKING]
        self.t_exec = tracking[0] if tracking else None

    def time_at_bound(self, share=0.9) -> tuple[float, float]:
        """(seconds, share of the execution) with the largest ground-truth force >= share x f_max."""
        if self.t_exec is None or not math.isfinite(self.f_max):
            return math.nan, math.nan
        t1 = max(s[0] for s in self.status)
        per_tick = defaultdict(float)
        for series in self.forces.values():
            for t, f in series:
                if self.t_exec <= t <= t1:
                    per_tick[t] = max(per_tick[t], f)
        if not per_tick:
            return 0.0, 0.0
        at = sum(f >= share * self.f_max for f in per_tick.values())
        dt = (t1 - self.t_exec) / max(len(per_tick), 1)
        return at * dt, at / len(per_tick)

    def peak_force(self) -> float:
        return max((f for series in self.forces.values() for _, f in series), default=0.0)


def match_estimates(est, truth, max_gap=0.005) -> tuple[np.ndarray, np.ndarray]:
    """Rows of ``est`` ((t, k, ...)) paired with the ``truth`` row ((t, k, ...)) nearest in time,
    at most ``max_gap`` s away, where the truth is finite and positive and the estimate a
    number: (matched estimate rows, matched truth rows)."""
    if not est or not truth:
        return np.zeros((0, 3)), np.zeros((0, 3))
    e, tr = np.array(est, float), np.array(truth, float)
    tr = tr[np.argsort(tr[:, 0], kind="stable")]
    i = np.clip(np.searchsorted(tr[:, 0], e[:, 0]), 1, len(tr) - 1) if len(tr) > 1 else np.zeros(len(e), int)
    if len(tr) > 1:
        i = np.where(np.abs(tr[i - 1, 0] - e[:, 0]) < np.abs(tr[i, 0] - e[:, 0]), i - 1, i)
    ok = (np.abs(tr[i, 0] - e[:, 0]) <= max_gap) & np.isfinite(tr[i, 1]) & (tr[i, 1] > 0) & ~np.isnan(e[:, 1])
    return e[ok], tr[i[ok]]


def estimate_to_truth(est, truth, max_gap=0.005) -> np.ndarray:
    """estimate / truth at each estimate with a finite truth at most ``max_gap`` s away."""
    e, tr = match_estimates(est, truth, max_gap)
    return e[:, 1] / tr[:, 1]


def within_factor(ratio, factor=2.0) -> float:
    """Share of ``ratio`` (estimate / truth) within a factor ``factor`` of 1 (nan if empty)."""
    ratio = np.asarray(ratio, float)
    return float(np.mean(np.abs(np.log(ratio)) <= math.log(factor))) if ratio.size else math.nan


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _finish(fig, ax, ylabel, title, path, files, legend=None):
    """Labels over time, legend, and save: the tail of every time plot."""
    ax.set_xlabel("time (s)")
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    if legend is not None:
        ax.legend(**legend)
    _save(fig, path, files)


def _save(fig, path, files):
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    _plt().close(fig)
    files.append(str(path))


def plot_forces(d: RunData, path, files):
    plt = _plt()
    fig, ax = plt.subplots(figsize=(9, 4.5))
    for key, s in sorted(d.forces.items()):
        a = np.array(s)
        ax.plot(a[:, 0] - d.t0, a[:, 1], ".", ms=1.5, label=key)
    if math.isfinite(d.f_max):
        ax.axhline(d.f_max, color="r", lw=1.2, label=f"f_max {d.f_max:.1f} N")
        ax.axhline(1.1 * d.f_max, color="r", lw=0.8, ls="--", label="1.1 f_max")
    _finish(fig, ax, "contact force (N)", "Ground-truth contact forces per contact", path, files,
            dict(fontsize=7, markerscale=6, ncol=2))


def plot_tracking(d: RunData, path, files):
    plt = _plt()
    fig, ax = plt.subplots(figsize=(9, 3.5))
    if d.status:
        t = np.array([s[0] for s in d.status]) - d.t0
        ax.plot(t, [s[2] for s in d.status], lw=1)
        tracking = np.array([s[1] == TRACKING for s in d.status])
        ax.fill_between(t, 0, 1, where=tracking, transform=ax.get_xaxis_transform(), alpha=0.1,
                        label="executing a trajectory")
    _finish(fig, ax, "||q_ref - q|| (rad)", "Controller tracking error", path, files,
            dict(fontsize=8) if d.status else None)


def plot_stiffness(d: RunData, path, files):
    """One panel per band contact (link/band): the estimate with its 2-sigma interval and the
    simulator's true normal stiffness of that contact."""
    plt = _plt()
    keys = sorted(set(d.est_k) | set(d.truth_k))
    fig, axes = plt.subplots(max(len(keys), 1), 1, figsize=(9, 1.8 + 1.6 * max(len(keys), 1)), sharex=True,
                             squeeze=False)
    for ax, key in zip(axes[:, 0], keys):
        if d.est_k.get(key):
            a = np.array(d.est_k[key], float)
            t, k, sd = a[:, 0] - d.t0, a[:, 1], np.sqrt(np.maximum(a[:, 2], 0.0))
            ok = np.isfinite(k)
            ax.plot(t[ok], k[ok], ".", ms=2, color="C0", label="estimate")
            hi = np.where(np.isfinite(sd), k + 2 * sd, np.nan)
            ax.fill_between(t, np.maximum(k - 2 * sd, 1.0), hi, color="C0", alpha=0.15, lw=0,
                            label="2-sigma interval")
        if d.truth_k.get(key):
            a = np.array(d.truth_k[key], float)
            ax.plot(a[:, 0] - d.t0, a[:, 1], ".", ms=1, color="C3", alpha=0.6, label="simulator truth")
        ax.set_yscale("log")
        ax.set_ylabel(key.replace("panda_", ""), fontsize=7)
    axes[0, 0].set_title("Normal stiffness (N/m) per band contact: estimate, 2-sigma interval, truth")
    axes[0, 0].legend(fontsize=7, markerscale=4)
    axes[-1, 0].set_xlabel("time (s)")
    _save(fig, path, files)


def plot_bands(d: RunData, path, files):
    plt = _plt()
    fig, ax = plt.subplots(figsize=(9, 3.5))
    for i, (name, s) in enumerate(sorted(d.bands.items())):
        a = np.array(s)
        rest, lmax = d.band_limits[name]
        ax.plot(a[:, 0] - d.t0, a[:, 1], color=f"C{i}", label=f"{name} length")
        ax.axhline(lmax, color=f"C{i}", ls="--", lw=0.8, label=f"{name} L_max")
        ax.axhline(rest, color=f"C{i}", ls=":", lw=0.8, label=f"{name} rest length")
    _finish(fig, ax, "band length (m)", "Band stretch against L_max", path, files, dict(fontsize=7, ncol=3))


def plot_joints(d: RunData, path, files):
    plt = _plt()
    fig, axes = plt.subplots(7, 1, figsize=(9, 10), sharex=True)
    t = np.array([s[0] for s in d.status]) - d.t0 if d.status else np.zeros(0)
    q = np.array([s[3] for s in d.status if len(s[3]) == 7])
    for j, ax in enumerate(axes):
        if len(q) == len(t) and len(t):
            ax.plot(t, q[:, j], lw=1, label="executed")
        if d.planned is not None and d.t_exec is not None:
            ax.plot(d.planned[0] + d.t_exec - d.t0, d.planned[1][:, j], "--", lw=1, label="planned")
        ax.set_ylabel(f"q{j + 1}")
    axes[0].legend(fontsize=7)
    axes[0].set_title("Planned and executed joint paths (rad)")
    axes[-1].set_xlabel("time (s)")
    _save(fig, path, files)


def plot_frames(frames_dir: Path, path, files, count=6):
    frames = sorted(frames_dir.glob("frame_*.png")) if frames_dir.is_dir() else []
    if not frames:
        return
    from PIL import Image

    pick = [frames[i] for i in np.unique(np.linspace(0, len(frames) - 1, min(count, len(frames))).round().astype(int))]
    imgs = [Image.open(f).convert("RGB") for f in pick]
    w, h = imgs[0].size
    cols = min(3, len(imgs))
    rows = math.ceil(len(imgs) / cols)
    sheet = Image.new("RGB", (cols * w, rows * h), "white")
    for i, im in enumerate(imgs):
        sheet.paste(im, ((i % cols) * w, (i // cols) * h))
    sheet.save(path)
    files.append(str(path))


def text_summary(d: RunData, scene=None) -> tuple[str, dict]:
    out = {"peak_force": d.peak_force(), "f_max": d.f_max, "messages": dict(d.counts)}
    lines = [f"messages read: {sum(d.counts.values())} ("
             + ", ".join(f"{t} {n}" for t, n in sorted(d.counts.items())) + ")"]
    if d.status:
        lines.append(f"duration: {d.status[-1][0] - d.t0:.2f} s; execution started at "
                     + (f"{d.t_exec - d.t0:.2f} s" if d.t_exec is not None else "- (no trajectory executed)"))
    lines.append(f"f_max {d.f_max:.2f} N; peak contact force {out['peak_force']:.2f} N "
                 f"({out['peak_force'] / d.f_max:.2f} f_max)" if math.isfinite(d.f_max) else
                 f"peak contact force {out['peak_force']:.2f} N")
    for key, s in sorted(d.forces.items()):
        a = np.array(s)
        above = int(np.sum(a[:, 1] > d.f_max)) if math.isfinite(d.f_max) else 0
        lines.append(f"  {key}: peak {a[:, 1].max():.2f} N, {len(a)} samples, {above} above f_max")
    if d.status:
        err = np.array([s[2] for s in d.status if s[1] == TRACKING] or [math.nan])
        lines.append(f"tracking error while executing: median {np.median(err):.4f} rad, max {np.max(err):.4f} rad")
    if d.qp_ticks:
        out.update(d.qp_ticks)
        lines.append("QP ticks: " + ", ".join(f"{k.replace('_', ' ')} {v}" for k, v in d.qp_ticks.items())
                     + " (relaxed: a soft row, f' >= 0 or the cap, in use; retried: the first solve failed)")
    for key in sorted(d.est_k):
        t, k, var = d.est_k[key][-1]
        truth = d.truth_k[key][-1][1] if d.truth_k.get(key) else math.nan
        ratio = estimate_to_truth(d.est_k[key], d.truth_k.get(key, []))
        within2 = within_factor(ratio)
        median = float(np.median(ratio)) if len(ratio) else math.nan
        lines.append(f"stiffness {key}: last estimate {k:.1f} N/m (sd {math.sqrt(max(var, 0)):.1f}), "
                     f"simulator truth {truth:.1f} N/m; over the contact, estimate/truth median {median:.2f}, "
                     f"within a factor 2 {100 * within2:.0f} % of the time")
        out.setdefault("stiffness", {})[key] = {"estimate": k, "variance": var, "truth": truth,
                                                "median_ratio": median, "within_factor_2": within2}
    secs, share = d.time_at_bound()
    if math.isfinite(secs):
        lines.append(f"time at the bound (largest force >= 0.9 f_max) while executing: {secs:.2f} s "
                     f"({100 * share:.1f} % of the execution)")
        out["time_at_bound"] = {"seconds": secs, "share": share}
    for name, s in sorted(d.bands.items()):
        lmax = d.band_limits[name][1]
        peak = max(length for _, length in s)
        lines.append(f"band {name}: longest {peak:.3f} m of L_max {lmax:.3f} m ({peak / lmax:.3f})")
        out.setdefault("band_stretch", {})[name] = peak / lmax
    if d.planned is not None:
        lines.append(f"planned trajectory: {len(d.planned[0])} points over {d.planned[0][-1]:.2f} s")
    if d.pose:
        final = d.pose[-1][1]
        out["final_position"] = final.tolist()
        line = f"final end-effector position {np.round(final, 4).tolist()}"
        if scene is not None:
            out["final_error"] = float(np.linalg.norm(final - scene.goal.position))
            line += f", {1000 * out['final_error']:.1f} mm from the goal {np.round(scene.goal.position, 4).tolist()}"
        lines.append(line)
    return "\n".join(lines) + "\n", out


def make_report(bag, out_dir, scene: str | None = "stowing") -> dict:
    """Writes the report of ``bag`` into ``out_dir``; returns its numbers and ``files``."""
    from contact_aware_common.config import load_scene

    d = RunData(bag)
    if not d.counts:
        raise ValueError(f"{bag} holds no message of a run's topics ({', '.join(TOPICS.values())}): "
                         "not an MCAP bag of this project, or empty")
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    files: list[str] = []
    plot_forces(d, out_dir / "forces.png", files)
    plot_tracking(d, out_dir / "tracking.png", files)
    plot_stiffness(d, out_dir / "stiffness.png", files)
    plot_bands(d, out_dir / "bands.png", files)
    plot_joints(d, out_dir / "joints.png", files)
    plot_frames(out_dir / "frames", out_dir / "frames.png", files)
    text, numbers = text_summary(d, load_scene(scene) if scene else None)
    (out_dir / "report.txt").write_text(text)
    files.append(str(out_dir / "report.txt"))
    numbers["files"] = files
    numbers["text"] = text
    return numbers


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("bag", help="a bag directory (a run directory) or its MCAP file")
    ap.add_argument("--out", default=None, help="output directory (default: report/ in the bag directory)")
    ap.add_argument("--scene", default="stowing", help="scene of the run, for the goal ('' for none)")
    a = ap.parse_args(argv)
    bag = Path(a.bag)
    if not bag.exists():
        ap.error(f"no such bag: {bag}")
    try:
        rep = make_report(bag, a.out or (bag if bag.is_dir() else bag.parent) / "report", scene=a.scene or None)
    except ValueError as e:
        print(f"report: {e}", file=sys.stderr)
        return 2
    print(rep["text"], end="")
    print("wrote " + ", ".join(rep["files"]))
    return 0


if __name__ == "__main__":
    sys.exit(main())
