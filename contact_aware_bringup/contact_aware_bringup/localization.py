"""Figures of the contact localiser from a bag, ROS-free: its ``/contacts/measured`` (source
``SOURCE_JOINT_TORQUE``) against the simulator's ground truth ``/sim/contacts`` of the same
state (same stamp).

Per ground-truth sample, a link whose contacts sum to more than ``min_force`` (2 N) is a
*truth sample*; it is *named* when the localiser reports a contact on that link for the same
state, and its *force error* is |localised force on the link - true force on the link|. The
*total error* compares the sums over the arm. A localised contact on a link with no true
contact is *spurious*.

    python -m contact_aware_bringup.localization <bag> [<bag> ...]
    python -m contact_aware_bringup.localization --replay [--options JSON] [--known-pose] <bag> [<bag> ...]

``--replay`` runs the localiser of this checkout (``ContactLocalizer``, the node's defaults,
candidates refreshed every ``REPLAY_REFRESH`` states) again on the bag's joint states and
external torques, open loop, and judges its contacts against the same ground truth: a change of
the localiser is measured on the data of a recorded run (the arm moved as the recorded localiser
let it); ``--options`` passes ``ContactLocalizer`` options to it, e.g. ``'{"particle_filter": {},
"candidate_points": 3}'``. It also prints where the spurious contacts are (link/object, share, median force).
``--known-pose`` gives that localiser the run's real cabinet (``SceneConfig.with_known_pose``: the
pose error the simulator applied, read from the bag's scene file) instead of the nominal one: a
diagnostic of what the unknown pose costs, with a measurement the robot does not have.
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
    figs = _score([(truth[t], loc) for t, loc in found.items() if t in truth], min_force)
    figs["states"] = len(found)
    return figs


REPLAY_REFRESH = 3  # states between candidate refreshes in a replay (the node's child process: 1-3)


def _score(pairs, min_force: float = 2.0) -> dict:
    """The figures of (truth per link, localised per link) pairs, as ``localization_figures``."""
    samples = named = spurious = reported = 0
    err, total_err = [], []
    for tr, loc in pairs:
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
    return {"states": len(pairs), "truth_samples": samples,
            "right_link_share": named / samples if samples else float("nan"),
            "median_force_error": med(err), "median_total_force_error": med(total_err),
            "spurious_share": spurious / reported if reported else 0.0}


def replay_figures(bag_path, robot: str = "panda", scene_file: str | None = None, known_pose: bool = False,
                   **options) -> dict:
    """Run ``ContactLocalizer`` on the bag's joint states and external torques (the latest torque
    at each state, as the node does) and score it against the bag's ground truth. The scene is
    the run's (``bag.run_scene_file``) unless ``scene_file`` names one; ``known_pose``: with its real cabinet as the nominal one. Adds
    ``spurious_by``: {"link object": (count, share, median force)}; ``cabinet_pose``: the nominal
    cabinet the localiser had; and ``false_restricted_stop_share``: the share of states with a
    localised band contact of at least 2 N (the restricted links' bound) on a link outside
    ``band_contact_links`` that has no true contact of 1 N."""
    from contact_aware_common.config import load_robot, load_scene_for
    from contact_aware_control.contact_localization import ContactLocalizer
    from contact_aware_control.localizer_node import joint_efforts

    from .bag import messages, run_scene_file

    rob = load_robot(robot)
    scene = load_scene_for(rob, scene_file or run_scene_file(bag_path))
    if known_pose:
        scene = scene.with_known_pose()
    loc = ContactLocalizer(rob, scene, refresh_states=REPLAY_REFRESH, **options)
    band_links = set(rob.band_contact_links)
    stops = 0
    truth, found, tau = {}, {}, None
    spur: dict = {}
    for m in messages(bag_path, topics={ri.SIM_CONTACTS, ri.JOINT_STATES, ri.EXTERNAL_TORQUES}):
        msg = m.message
        if m.topic == ri.SIM_CONTACTS:
            truth[_stamp(msg.header)] = _per_link(msg.contacts)
        elif m.topic == ri.EXTERNAL_TORQUES:
            tau = joint_efforts(msg, rob.joint_names)
        elif tau is not None and (q := ri.joint_positions(msg, rob.joint_names)) is not None:
            out = loc.update(q, tau)
            if loc.tared:
                found[_stamp(msg.header)] = out
    pairs = []
    for t, out in found.items():
        tr = truth.get(t)
        if tr is None:
            continue
        lf = _per_link(out)
        pairs.append((tr, lf))
        stops += any(c.link not in band_links and not c.object.startswith("cabinet/") and c.force >= 2.0
                     and tr.get(c.link, 0.0) < 1.0 for c in out)
        for c in out:
            if tr.get(c.link, 0.0) <= 0.0:
                spur.setdefault(f"{c.link} {c.object}", []).append(c.force)
    figs = _score(pairs)
    figs["false_restricted_stop_share"] = stops / len(pairs) if pairs else 0.0
    figs["cabinet_pose"] = scene.cabinet_pose.tolist()  # the localiser's nominal cabinet
    n = sum(len(v) for v in spur.values()) or 1
    figs["spurious_by"] = {k: (len(v), len(v) / n, float(np.median(v)))
                           for k, v in sorted(spur.items(), key=lambda kv: -len(kv[1]))}
    return figs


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
    paths = sys.argv[1:] if argv is None else list(argv)
    replay, known_pose = "--replay" in paths, "--known-pose" in paths
    if known_pose and not replay:
        print("--known-pose needs --replay")
        return 2
    paths = [p for p in paths if p not in ("--replay", "--known-pose")]
    options = {}
    if "--options" in paths:
        import json

        i = paths.index("--options")
        if i + 1 >= len(paths):
            print("--options needs a JSON object")
            return 2
        try:
            options = json.loads(paths[i + 1])
        except json.JSONDecodeError as e:
            print(f"--options: not JSON ({e})")
            return 2
        if not isinstance(options, dict):
            print("--options: a JSON object, e.g. '{\"particle_filter\": {}}'")
            return 2
        del paths[i:i + 2]
    if not paths:
        print(__doc__)
        return 2
    figs = []
    for p in paths:
        try:
            f = replay_figures(p, known_pose=known_pose, **options) if replay else localization_figures(p)
        except (TypeError, ValueError) as e:  # a bad option of the localiser
            print(f"{p}: {e}")
            return 2
        figs.append(f)
        if not f:
            print(f"{p}: no contacts from the localiser")
            continue
        print(f"{p}: {f['truth_samples']} truth samples > 2 N, right link {100 * f['right_link_share']:.1f} %, "
              f"median force error {f['median_force_error']:.2f} N (total {f['median_total_force_error']:.2f} N), "
              f"spurious {100 * f['spurious_share']:.1f} % of localised contacts")
        for k, (n, share, fm) in list(f.get("spurious_by", {}).items())[:6]:
            print(f"    spurious on {k}: {n} ({100 * share:.0f} %), median {fm:.1f} N")
    if len(paths) > 1 and pooled(figs):
        t = pooled(figs)
        print(f"pooled over {t['runs']} runs: right link {100 * t['right_link_share']:.1f} %, median of the runs' "
              f"median force errors {t['median_force_error']:.2f} N")
    return 0


if __name__ == "__main__":
    sys.exit(main())
