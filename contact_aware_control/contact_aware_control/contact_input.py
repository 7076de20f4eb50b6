"""What the control tick accepts as contacts (ROS-free): checks, clamps and a bound on the count.

Every contact estimate passes :func:`admit` before it reaches the QP, so that the tick's time and
the QP's numbers stay bounded whatever arrives:

* **Rejected** (the tick holds, and says why): a link the robot does not have, a position or
  normal that is not finite, a normal that is not a direction (``|n| < 0.5``), a position
  farther than ``max_distance`` from the robot's base (outside any reach), a force that is not
  a number. These are not contacts the controller can reason about; the robot holds still.
* **Clamped** (used, and counted): a negative force (to 0), a force above ``max_force`` (to
  ``max_force``: any force that large is far above every f_max, so the QP releases the contact
  either way, with numbers it can handle), a stiffness that is not positive or a variance that is negative (to rigid, the safe start; ``nan`` is "unknown" by the message's contract and is
  rigid too, without a word).
* **Rejected as a whole**: more than ``max_input`` contacts in one estimate (the check costs
  nothing, so the tick stays bounded whatever arrives).
* **Merged** when there are more than ``max_contacts``: per (link, object), or per link when
  that still leaves more.
  A merged contact has the force-weighted mean point, the direction of the summed force vectors
  and their magnitude, and the stiffest member's stiffness. The QP's size is then bounded by
  ``max_contacts`` (or the number of links, if that is larger).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .controller import ContactInput


@dataclass
class ContactLimits:
    max_force: float = 200.0      # N; a Panda's own collision reflex thresholds are below 100 N
    max_distance: float = 2.0     # m from the base; a Panda reaches 0.855 m
    max_contacts: int = 16        # the QP's contacts, after merging
    max_input: int = 256          # contacts in one estimate; more are rejected

    def __post_init__(self):
        if not (self.max_force > 0 and self.max_distance > 0 and 1 <= self.max_contacts <= self.max_input):
            raise ValueError("contact limits: max_force > 0, max_distance > 0 and "
                             "1 <= max_contacts <= max_input are required")


@dataclass
class Admission:
    contacts: list | None            # None: reject the whole set (hold)
    rejected: str = ""               # why the set was rejected
    clamped: list = None             # what was clamped, one line per issue
    merged: int = 0                  # contacts merged into others

    def __post_init__(self):
        self.clamped = self.clamped or []


def _merge_arrays(keys, P, N, F, K, V, objects):
    """Merge the rows with equal ``keys``: summed force vector (its norm and direction), the
    force-weighted mean point, the stiffest member's stiffness and variance."""
    uniq, inv = np.unique(np.asarray(keys, dtype=object).astype(str), return_inverse=True)
    g = len(uniq)
    FV = np.zeros((g, 3))
    np.add.at(FV, inv, F[:, None] * N)
    W = np.zeros(g)
    np.add.at(W, inv, F)
    PW = np.zeros((g, 3))
    np.add.at(PW, inv, F[:, None] * P)
    cnt = np.zeros(g)
    np.add.at(cnt, inv, 1.0)
    PM = np.zeros((g, 3))
    np.add.at(PM, inv, P)
    f = np.linalg.norm(FV, axis=1)
    pos = np.where(W[:, None] > 0, PW / np.where(W > 0, W, 1.0)[:, None], PM / cnt[:, None])
    first = np.zeros(g, int)
    first[inv[::-1]] = np.arange(len(inv))[::-1]
    nrm = np.where(f[:, None] > 1e-12, FV / np.where(f > 1e-12, f, 1.0)[:, None], N[first])
    Ks = np.where(np.isnan(K), np.inf, K)
    best = np.full(g, -1)
    for i in np.argsort(Ks):  # the stiffest member last: it wins
        best[inv[i]] = i
    objects = np.asarray(objects, dtype=object)
    mixed = np.zeros(g, bool)
    np.logical_or.at(mixed, inv, objects != objects[first][inv])
    objs = [("" if mixed[j] else objects[first[j]]) for j in range(g)]
    return first, pos, nrm, f, K[best], V[best], objs


def _group_keys(links, objects, max_contacts):
    """Keys to merge by: per (link, object), or per link if that still leaves too many."""
    keys = [f"{l}\0{o}" for l, o in zip(links, objects)]
    return keys if len(set(keys)) <= max_contacts else list(links)


def merge_contacts(contacts: list[ContactInput], max_contacts: int) -> tuple[list[ContactInput], int]:
    """Merge per (link, object), or per link, when there are more than ``max_contacts`` (for
    callers of the merge alone; :func:`admit` merges the arrays it has already checked)."""
    if len(contacts) <= max_contacts:
        return contacts, 0
    P, N, F, K, V = (np.array([getattr(c, a) for c in contacts], float)
                     for a in ("position", "normal", "force", "stiffness", "stiffness_variance"))
    return _merged(P, N, F, K, V, [c.link for c in contacts], [c.object for c in contacts], max_contacts)


def _merged(P, N, F, K, V, links, objects, max_contacts):
    first, pos, nrm, f, k, v, objs = _merge_arrays(_group_keys(links, objects, max_contacts), P, N, F, K, V,
                                                   objects)
    out = [ContactInput(links[first[j]], pos[j], nrm[j], float(f[j]), float(k[j]), objs[j], float(v[j]))
           for j in range(len(f))]
    return out, len(P) - len(out)


def _non_finite(link):
    return f"contact on '{link}' with a non-finite position or normal"


def _short_normal(link, length):
    return f"contact on '{link}' with a normal of length {length:.3g}"


def _too_far(link, dist, limits):
    return f"contact on '{link}' {dist:.3g} m from the base, beyond {limits.max_distance:g} m"


def _nan_force(link):
    return f"contact on '{link}' with a force that is not a number"


def _negative(link, f):
    return f"negative force {f:.3g} N on '{link}' clamped to 0"


def _too_strong(link, f, limits):
    return f"force {f:.3g} N on '{link}' clamped to {limits.max_force:g} N"


def _bad_stiffness(link, k, var):
    return f"stiffness {k:.3g} N/m (variance {var:.3g}) on '{link}' treated as rigid"


def admit(contacts: list[ContactInput], links, limits: ContactLimits) -> Admission:
    """Check, clamp and bound the contact estimates of one tick (module docstring).

    One scalar pass over the contacts (a tick has a handful: numpy's per-call overhead would cost
    more than the checks); the given contacts are adjusted in place (normal normalised, force and
    stiffness clamped) and returned, so nothing is built twice. A set above ``max_contacts`` is
    checked on arrays and merged (:func:`_admit_many`)."""
    m = len(contacts)
    if m > limits.max_input:
        return Admission(None, f"{m} contacts in one estimate, more than the {limits.max_input} accepted")
    if m > limits.max_contacts:
        return _admit_many(contacts, links, limits)
    clamped = []
    for c in contacts:
        if c.link not in links:
            return Admission(None, f"contact on unknown link '{c.link}'")
        px, py, pz = (float(v) for v in c.position)
        nx, ny, nz = (float(v) for v in c.normal)
        if not all(map(math.isfinite, (px, py, pz, nx, ny, nz))):
            return Admission(None, _non_finite(c.link))
        nn = math.sqrt(nx * nx + ny * ny + nz * nz)
        if nn < 0.5:
            return Admission(None, _short_normal(c.link, nn))
        dist = math.sqrt(px * px + py * py + pz * pz)
        if dist > limits.max_distance:
            return Admission(None, _too_far(c.link, dist, limits))
        f = float(c.force)
        if math.isnan(f):
            return Admission(None, _nan_force(c.link))
        if f < 0.0:
            clamped.append(_negative(c.link, f))
            f = 0.0
        elif f > limits.max_force:
            clamped.append(_too_strong(c.link, f, limits))
            f = limits.max_force
        k, var = float(c.stiffness), float(c.stiffness_variance)
        if k <= 0 or var < 0:  # nan is "unknown" (rigid) by the message's contract, not an error
            clamped.append(_bad_stiffness(c.link, k, var))
            k, var = math.inf, math.inf
        c.position = np.array((px, py, pz))
        c.normal = np.array((nx / nn, ny / nn, nz / nn))
        c.force, c.stiffness, c.stiffness_variance = f, k, var
    return Admission(list(contacts), "", clamped[:3], 0)


def _admit_many(contacts: list[ContactInput], links, limits: ContactLimits) -> Admission:
    """:func:`admit` for more than ``max_contacts`` contacts: the same checks and clamps on
    arrays (200 contacts: 0.3 ms instead of 3 ms for the scalar pass), then the merge."""
    names = [c.link for c in contacts]
    for name in names:
        if name not in links:
            return Admission(None, f"contact on unknown link '{name}'")
    P = np.array([c.position for c in contacts], float).reshape(len(contacts), -1)
    N = np.array([c.normal for c in contacts], float).reshape(len(contacts), -1)
    F, K, V = (np.array([getattr(c, a) for c in contacts], float)
               for a in ("force", "stiffness", "stiffness_variance"))
    if P.shape[1] != 3 or N.shape[1] != 3:
        return Admission(None, "contact positions and normals must have 3 components")
    bad = ~(np.isfinite(P).all(axis=1) & np.isfinite(N).all(axis=1))
    if bad.any():
        return Admission(None, _non_finite(names[int(np.argmax(bad))]))
    nn = np.linalg.norm(N, axis=1)
    if (nn < 0.5).any():
        i = int(np.argmax(nn < 0.5))
        return Admission(None, _short_normal(names[i], nn[i]))
    dist = np.linalg.norm(P, axis=1)
    if (dist > limits.max_distance).any():
        i = int(np.argmax(dist > limits.max_distance))
        return Admission(None, _too_far(names[i], dist[i], limits))
    if np.isnan(F).any():
        return Admission(None, _nan_force(names[int(np.argmax(np.isnan(F)))]))
    clamped = []
    for i in np.flatnonzero(F < 0.0)[:3]:
        clamped.append(_negative(names[i], F[i]))
    for i in np.flatnonzero(F > limits.max_force)[:3]:
        clamped.append(_too_strong(names[i], F[i], limits))
    soft_bad = (K <= 0) | (V < 0)
    for i in np.flatnonzero(soft_bad)[:3]:
        clamped.append(_bad_stiffness(names[i], K[i], V[i]))
    F = np.clip(F, 0.0, limits.max_force)
    K, V = np.where(soft_bad, np.inf, K), np.where(soft_bad, np.inf, V)
    out, merged = _merged(P, N / nn[:, None], F, K, V, names, [c.object for c in contacts], limits.max_contacts)
    return Admission(out, "", clamped[:3], merged)
