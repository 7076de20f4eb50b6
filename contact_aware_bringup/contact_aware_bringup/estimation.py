"""Stiffness estimation judged against the simulator's truth, replayed from bags (ROS-free).

``python -m contact_aware_bringup.estimation RUN_DIR_OR_BAG ...`` reads each bag's ground-truth
contacts (``/sim/contacts``: force, point, normal and the true normal stiffness of every contact)
and joint states, feeds them to the estimator core (:class:`StiffnessEstimator`, the same object
the ``stiffness_estimator`` node runs) tick by tick, and compares its estimate of every band
contact with that contact's true stiffness. The replay is open loop (the arm moved as it did in
the recorded run), so estimator variants can be compared on the same data.

Figures, over the band contact samples with a force above ``--min-force``:

* ``within2``: share of samples whose estimate is within a factor 2 of the truth;
* ``median_ratio``: median of estimate / truth (a rigid estimate counts as +inf);
* ``coverage``: share of samples whose truth lies inside the estimate's 2-sigma interval
  ``K +- 2 sd`` (the variance is honest when this is near 95 %);
* ``stiff_end_safe``: share of samples whose truth is at most the stiff end ``K + 2 sd`` that
  the controller's QP uses (``stiffness_estimation.stiff_end``): where the force bound's model
  is not softer than the contact;
* ``stiff_end_ratio``: median of ``(K + 2 sd) / K`` over the samples with a finite estimate and
  variance: how much stiffer than the estimate the QP's bound takes the contact;
* ``rigid_rise_ms``: for cabinet contacts, the time after a contact appears until the estimate
  is above 10 x the largest band stiffness of the run (0 when the estimate starts rigid).

``--oracle`` adds a windowed least-squares reference on the same samples: for each sample the
stiffness fitted over the centred window of the size (from ``ORACLE_WINDOWS``) that is best
*for that sample in hindsight*. No causal estimator can do better than this from the same data
with a window of those sizes; it shows how much of the truth's variation the data can follow.

``--regression`` and ``--variance`` replay the estimator with those options
(``stiffness_estimation``; the defaults are the node's, ``force`` and ``sample``).

``--contacts measured`` feeds the replayed estimator the contacts the run's controller was fed
(``/contacts/measured``; with torque sensing, the localiser's) instead of the ground truth, and
judges each against the truth contact on the same link and object.

``--online`` judges instead the estimates the node published during the run (closed loop), and
adds ``time_at_bound``: the share of the execution's ticks with a force at >= 0.9 f_max.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np

from contact_aware_common.robot_model import RobotModel
from contact_aware_control.stiffness_estimation import REGRESSIONS, VARIANCES, StiffnessEstimator
from contact_aware_common import ros_interface as ri
from contact_aware_common.config import load_robot

from .bag import messages
from .report import RunData, match_estimates, within_factor

ORACLE_WINDOWS = (20, 50, 100, 200, 500)  # ticks
RIGID_FACTOR = 10.0


def _contacts(msg):
    return [(c.link, c.object, np.array([c.position.x, c.position.y, c.position.z]),
             np.array([c.normal.x, c.normal.y, c.normal.z]), float(c.force), float(c.stiffness))
            for c in msg.contacts]


def _truth_of(c, truth):
    """The truth contact paired with the measured contact ``c``: the nearest one (in position)
    on the same link and object; None if there is none (the localiser named the wrong link or
    object, or a contact that is not there)."""
    same = [t for t in truth if t[0] == c[0] and t[1] == c[1]]
    return min(same, key=lambda t: float(np.linalg.norm(t[2] - c[2]))) if same else None


def recorded_ticks(bag, contacts="truth"):
    """[(t, q, contacts)] with contacts [(link, object, point, normal, force, true_k, true_force)],
    one per contact message, paired with the joint state of the same stamp; ``force`` is what
    the estimator is fed, ``true_force`` what the sample is judged by.

    ``contacts="truth"``: the estimator is fed the ground truth (``/sim/contacts``).
    ``contacts="measured"``: it is fed what the controller was fed in the run
    (``/contacts/measured``: the localiser's contacts with torque sensing); each measured
    contact keeps its measured force and carries the stiffness and force of its paired truth
    contact (:func:`_truth_of` at the same stamp), or nan and 0 where it has none, so
    the judged samples (truth force >= ``--min-force``) are those of contacts that are there,
    on the link the localiser named."""
    topics = {ri.JOINT_STATES, ri.SIM_CONTACTS} | ({ri.CONTACTS_MEASURED} if contacts == "measured" else set())
    states, truth, measured = {}, {}, {}
    for m in messages(bag, topics=topics):
        key = round(ri.seconds_from_stamp(m.message.header.stamp) * 1e6)
        if m.topic == ri.JOINT_STATES:
            states[key] = np.array(m.message.position, float)
        elif m.topic == ri.SIM_CONTACTS:
            truth[key] = _contacts(m.message)
        else:
            measured[key] = _contacts(m.message)
    if contacts == "measured" and not measured:
        raise ValueError(f"{bag}: no {ri.CONTACTS_MEASURED} in the bag (with sensing skin the estimator is fed "
                         f"{ri.SIM_CONTACTS} by a remap, so nothing is published there: replay it with --contacts truth)")
    out = []
    for key in sorted(truth if contacts == "truth" else measured):
        q = states.get(key)
        if q is None:
            continue
        if contacts == "truth":
            cs = [c + (c[4],) for c in truth[key]]
        else:
            cs = []
            for c in measured[key]:
                t = _truth_of(c, truth.get(key, []))
                cs.append(c[:5] + ((t[5], t[4]) if t is not None else (math.nan, 0.0)))
        out.append((key * 1e-6, q, cs))
    return out


def replay(ticks, robot, make_estimator=StiffnessEstimator):
    """Runs the estimator over the recorded ticks. Returns samples per contact key
    ``link/object``: arrays t, force, truth, estimate, variance, y (Ju dq per tick), f."""
    model = RobotModel(robot)
    est = make_estimator()
    series = defaultdict(lambda: defaultdict(list))
    for t, q, cs in ticks:
        model.update(q)
        Ju = [model.reduced_jacobian(link, p, n) for link, _, p, n, *_ in cs]
        ks = est.update(q, [(link, obj, p, f) for link, obj, p, _, f, *_ in cs], lambda i: Ju[i])
        for (link, obj, p, n, f, k_true, f_true), (k, var), J in zip(cs, ks, Ju):
            s = series[f"{link}/{obj}"]
            s["t"].append(t)
            s["force"].append(f_true)
            s["truth"].append(k_true)
            s["estimate"].append(k)
            s["variance"].append(var)
            s["Ju"].append(J)
            s["q"].append(q)
    return {key: {k: np.array(v) for k, v in s.items()} for key, s in series.items()}


def _segments(t, gap=0.0015):
    """Index ranges of the contiguous stretches of a contact (a new contact after a gap)."""
    breaks = np.flatnonzero(np.diff(t) > gap) + 1
    edges = np.concatenate([[0], breaks, [len(t)]])
    return list(zip(edges[:-1], edges[1:]))


def oracle_stiffness(s, interval=10, windows=ORACLE_WINDOWS):
    """Per sample, the windowed LS stiffness closest to the truth over ``windows`` (hindsight).

    Within each contiguous stretch of a contact, the increments over ``interval`` ticks
    ``y = Ju (q(k) - q(k-N))`` and ``phi = -(f(k) - f(k-N))`` (the estimator's own samples);
    the LS stiffness of a window is ``sum(y phi) / sum(y^2)``, the best of the window sizes is
    taken for each sample."""
    n = len(s["t"])
    best = np.full(n, np.nan)
    N = interval
    for a, b in _segments(s["t"]):
        if b - a < N + 2:
            continue
        dq = s["q"][a + N:b] - s["q"][a:b - N]
        y = np.einsum("ij,ij->i", s["Ju"][a + N:b], dq)
        phi = -(s["force"][a + N:b] - s["force"][a:b - N])
        yp, yy = np.concatenate([[0], np.cumsum(y * phi)]), np.concatenate([[0], np.cumsum(y * y)])
        truth = s["truth"][a:b]
        idx = np.arange(b - a) - N
        for w in windows:
            lo = np.clip(idx - w // 2, 0, len(y))
            hi = np.clip(idx + w // 2, 0, len(y))
            den = yy[hi] - yy[lo]
            with np.errstate(invalid="ignore", divide="ignore"):
                k = np.where(den > 1e-14, (yp[hi] - yp[lo]) / den, np.nan)
                k = np.where(k > 0, k, np.nan)
                seg = best[a:b]
                take = np.isfinite(k) & ~(np.abs(np.log(seg / truth)) <= np.abs(np.log(k / truth)))
            seg[take] = k[take]
    return best


def _interval_checks(k, sd, truth, z=2.0):
    """(truth inside k +- z sd, truth <= the stiff end k + z sd); a rigid estimate (inf) covers
    nothing finite but is on the safe side; an infinite variance covers everything."""
    k, sd, truth = (np.asarray(v, float) for v in (k, sd, truth))
    with np.errstate(invalid="ignore"):
        covered = np.where(np.isfinite(k), np.abs(k - truth) <= z * sd, False) | (np.isinf(sd) & np.isfinite(k))
        safe = np.isinf(k) | np.isinf(sd) | (truth <= k + z * sd)
    return covered, safe


def _band_figures(per_key):
    """``per_key``: "link/band" -> (estimate, variance, truth) arrays of the samples to judge.
    The figures of the module docstring, pooled and per contact link."""
    per_key = {k: v for k, v in per_key.items() if len(v[0])}
    out = {"band_samples": 0, "per_link": {}}
    if not per_key:
        return out
    for key, (k, var, tr) in per_key.items():
        out["per_link"][key] = {"samples": int(len(k)), "within2": within_factor(k / tr),
                                "median_ratio": float(np.median(k / tr))}
    k, var, tr = (np.concatenate(x) for x in zip(*per_key.values()))
    cov, safe = _interval_checks(k, np.sqrt(np.maximum(var, 0.0)), tr)
    out.update(band_samples=int(len(k)), within2=within_factor(k / tr), median_ratio=float(np.median(k / tr)),
               coverage=float(np.mean(cov)), stiff_end_safe=float(np.mean(safe)))
    finite = np.isfinite(k) & (k > 0) & np.isfinite(var)
    if np.any(finite):
        out["stiff_end_ratio"] = float(np.median(1.0 + 2.0 * np.sqrt(np.maximum(var[finite], 0.0)) / k[finite]))
    return out


def figures(series, min_force=0.5, oracle=False):
    """The figures of the module docstring over one run's replay."""
    per_key, oracle_ratios = {}, []
    band_k_max = 0.0
    for key, s in series.items():
        if key.split("/", 1)[1].startswith("cabinet/"):
            continue
        ok = (s["force"] >= min_force) & np.isfinite(s["truth"]) & (s["truth"] > 0)
        if not np.any(ok):
            continue
        band_k_max = max(band_k_max, float(np.max(s["truth"][ok])))
        per_key[key] = (s["estimate"][ok], s["variance"][ok], s["truth"][ok])
        if oracle:
            oracle_ratios.append(oracle_stiffness(s)[ok] / s["truth"][ok])
    out = _band_figures(per_key)
    if oracle_ratios:
        o = np.concatenate(oracle_ratios)
        out["oracle_within2"] = within_factor(o)  # a sample without an oracle value counts as outside
        out["oracle_median_ratio"] = float(np.nanmedian(o))
    rises = []
    for key, s in series.items():
        if not key.split("/", 1)[1].startswith("cabinet/"):
            continue
        for a, b in _segments(s["t"]):
            above = np.flatnonzero(s["estimate"][a:b] > RIGID_FACTOR * max(band_k_max, 1.0))
            rises.append(1e3 * (s["t"][a + above[0]] - s["t"][a]) if len(above) else math.inf)
    if rises:
        out["rigid_rise_ms_max"] = float(max(rises))
    return out


def pooled(results):
    """Sample-weighted totals over runs."""
    n = sum(r["band_samples"] for r in results)
    tot = {"runs": len(results), "band_samples": n}
    for k in ("within2", "coverage", "stiff_end_safe", "oracle_within2"):
        w = [(r[k], r["band_samples"]) for r in results if k in r]
        if w:
            tot[k] = sum(v * m for v, m in w) / max(sum(m for _, m in w), 1)
    med = [r["median_ratio"] for r in results if "median_ratio" in r]
    if med:
        tot["median_of_run_medians"] = float(np.median(med))
    tab = [r["time_at_bound"] for r in results if "time_at_bound" in r]
    if tab:
        tot["median_time_at_bound"] = float(np.median(tab))
    ser = [r["stiff_end_ratio"] for r in results if "stiff_end_ratio" in r]
    if ser:
        tot["median_stiff_end_ratio"] = float(np.median(ser))
    rise = [r["rigid_rise_ms_max"] for r in results if "rigid_rise_ms_max" in r]
    if rise:
        tot["rigid_rise_ms_max"] = max(rise)
    return tot


def online_figures(bag, min_force=0.5):
    """The figures of the module docstring for the estimates the estimator node published
    during the run (``/contacts/estimated`` against ``/sim/contacts``, read by the report's
    ``RunData``), and ``time_at_bound`` (``RunData.time_at_bound``)."""
    d = RunData(bag)
    per_key = {}
    for key, est in d.est_k.items():
        e, tr = match_estimates(est, d.truth_k.get(key, []))
        ok = tr[:, 2] >= min_force
        per_key[key] = (e[ok, 1], e[ok, 2], tr[ok, 1])
    out = _band_figures(per_key)
    share = d.time_at_bound()[1]
    if math.isfinite(share):
        out["time_at_bound"] = share
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("runs", nargs="+", help="run directories (bag directories) or their MCAP files")
    ap.add_argument("--robot", default="panda")
    ap.add_argument("--min-force", type=float, default=0.5)
    ap.add_argument("--oracle", action="store_true")
    ap.add_argument("--online", action="store_true",
                    help="judge the estimates recorded in the bags instead of replaying the estimator")
    ap.add_argument("--regression", default=None, choices=REGRESSIONS,
                    help="the replayed estimator's regression (stiffness_estimation); default: the node's")
    ap.add_argument("--variance", default=None, choices=VARIANCES,
                    help="the replayed estimator's variance: of the window's mean, or of one sample; "
                         "default: the node's")
    ap.add_argument("--contacts", default="truth", choices=("truth", "measured"),
                    help="what the replayed estimator is fed: the ground truth (/sim/contacts), or the "
                         "contacts the run's controller was fed (/contacts/measured, judged against "
                         "the truth on the same link and object)")
    ap.add_argument("--json", type=Path)
    a = ap.parse_args(argv)
    if a.online and (a.regression or a.variance or a.contacts != "truth"):
        ap.error("--regression, --variance and --contacts set the replayed estimator; --online judges the recorded one")
    robot = load_robot(a.robot)
    options = {name: value for name, value in (("regression", a.regression), ("variance", a.variance)) if value}
    make = lambda: StiffnessEstimator(**options)  # noqa: E731
    results = []
    for run in a.runs:
        bag = Path(run)
        if not bag.exists():
            print(f"{run}: no bag", file=sys.stderr)
            continue
        if a.online:
            f = online_figures(bag, a.min_force)
        else:
            try:
                ticks = recorded_ticks(bag, a.contacts)
            except ValueError as e:
                print(e, file=sys.stderr)
                continue
            f = figures(replay(ticks, robot, make), a.min_force, a.oracle)
        f["run"] = str(run)
        results.append(f)
        line = " ".join(f"{k} {f[k]:.3g}" for k in ("band_samples", "within2", "median_ratio", "coverage",
                                                    "stiff_end_safe", "stiff_end_ratio",
                                                    "oracle_within2", "rigid_rise_ms_max", "time_at_bound")
                        if k in f)
        print(f"{run}: {line}", flush=True)
    tot = pooled(results)
    print("total: " + " ".join(f"{k} {v:.3g}" if isinstance(v, float) else f"{k} {v}" for k, v in tot.items()))
    if a.json:
        a.json.write_text(json.dumps({"runs": results, "total": tot}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
