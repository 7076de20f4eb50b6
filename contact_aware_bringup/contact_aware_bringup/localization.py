"""Figures of the contact localiser from a bag, ROS-free: its ``/contacts/measured`` (source
``SOURCE_JOINT_TORQUE``) against the simulator's ground truth ``/sim/contacts`` of the same
state (same stamp).

Per ground-truth sample, a link whose contacts sum to more than ``min_force`` (2 N) is a
*truth sample*; it is *named* when the localiser reports a contact on that link for the same
state, and its *force error* is |localised force on the link - true force on the link|. The
*total error* compares the sums over the arm. A localised contact on a link with no true
contact is *spurious*.

    python -m contact_aware_bringup.localization <bag> [<bag> ...]
"""
from __future__ import annotations

import sys

import numpy as np

from contact_aware_common import ros_interface as ri

SOURCE_JOINT_TORQUE = 2


def _stamp(h) -> int:
    return h.stamp.sec * 1_000_000_000 + h.stamp.nanosec


def _per_link(contacts) -> dict:
    out = {}
    for c in contacts:
        out[c.link] = out.get(c.link, 0.0) + float(c.force)
    return out


def localization_figures(bag_path, min_force: float = 2.0) -> dict:
    """{} when the bag holds no localised contacts; else the counts and medians above."""
    from .bag import messages

    truth, found = {}, {}
    for m in messages(bag_path, topics={ri.SIM_CONTACTS, ri.CONTACTS_MEASURED}):
        msg = m.message
        if m.topic == ri.SIM_CONTACTS:
            truth[_stamp(msg.header)] = _per_link(msg.contacts)
        elif all(c.source == SOURCE_JOINT_TORQUE for c in msg.contacts):
            found[_stamp(msg.header)] = _per_link(msg.contacts)
    if not found:
        return {}
    samples = named = spurious = reported = 0
    err, total_err = [], []
    for t, loc in found.items():
        tr = truth.get(t)
        if tr is None:
            continue
        reported += len(loc)
        spurious += sum(1 for l in loc if tr.get(l, 0.0) <= 0.0)
        for link, f in tr.items():
            if f > min_force:
                samples += 1
                named += link in loc
                err.append(abs(loc.get(link, 0.0) - f))
        if sum(tr.values()) > min_force:
            total_err.append(abs(sum(loc.values()) - sum(tr.values())))
    med = lambda x: float(np.median(x)) if x else float("nan")  # noqa: E731
    return {"states": len(found), "truth_samples": samples,
            "right_link_share": named / samples if samples else float("nan"),
            "median_force_error": med(err), "median_total_force_error": med(total_err),
            "spurious_share": spurious / reported if reported else 0.0}


def pooled(figs: list[dict]) -> dict:
    """The figures of several runs, weighted by their truth samples (medians: of the runs')."""
    figs = [f for f in figs if f.get("truth_samples")]
    if not figs:
        return {}
    n = sum(f["truth_samples"] for f in figs)
    return {"runs": len(figs), "truth_samples": n,
            "right_link_share": sum(f["right_link_share"] * f["truth_samples"] for f in figs) / n,
            "median_force_error": float(np.median([f["median_force_error"] for f in figs])),
            "median_total_force_error": float(np.nanmedian([f["median_total_force_error"] for f in figs]))}


def main(argv=None) -> int:
    paths = sys.argv[1:] if argv is None else argv
    if not paths:
        print(__doc__)
        return 2
    figs = []
    for p in paths:
        f = localization_figures(p)
        figs.append(f)
        if not f:
            print(f"{p}: no contacts from the localiser")
            continue
        print(f"{p}: {f['truth_samples']} truth samples > 2 N, right link {100 * f['right_link_share']:.1f} %, "
              f"median force error {f['median_force_error']:.2f} N (total {f['median_total_force_error']:.2f} N), "
              f"spurious {100 * f['spurious_share']:.1f} % of localised contacts")
    if len(paths) > 1 and pooled(figs):
        t = pooled(figs)
        print(f"pooled over {t['runs']} runs: right link {100 * t['right_link_share']:.1f} %, median of the runs' "
              f"median force errors {t['median_force_error']:.2f} N")
    return 0


if __name__ == "__main__":
    sys.exit(main())
