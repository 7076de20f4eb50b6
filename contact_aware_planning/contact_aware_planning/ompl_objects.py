"""The band-aware validity as OMPL's own objects (Li, Zamora, Zheng, Coros, "Embracing Safe
Contacts with Contact-aware Planning and Control"; docs/method.md, M6 and M8), ROS-free.

* :class:`BandAwareValidityChecker` (``ob.StateValidityChecker``): a state is valid when
  ``StateEvaluator.evaluate`` says so for the plan's band sides (no collision with the nominal
  cabinet, ``L <= L_max`` for every band, only allowed links deform a band). Evaluations are
  cached per state: the planner asks for the same states in its validity, motion, transition
  and post-processing checks.
* :class:`BandAwareMotionValidator` (``ob.MotionValidator``): a motion is valid when its states
  at the checking resolution are, and the band deforms continuously between them (a jump of a
  band's length means a part of the robot crossed the band's plane on the wrong side, or the
  band would slip off the robot and snap back). ``first_invalid_motion`` checks a whole path
  more closely, where a point far out of a band's plane may join it between two checked states;
  the planner runs it on the path it returns.
* :class:`BandDeformationObjective` (``ob.OptimizationObjective``): the state cost is the band
  deformation ``sum_b (L_b - |b1 - b0|)`` (m), the cost the BiTRRT's transition test uses; the
  motion cost is its mean over the motion times the motion's length.

Set on a ``SpaceInformation`` and a ``ProblemDefinition``, they let any OMPL planner plan with
the band model: ``og.RRTConnect(si)`` sees the same validity as ``ContactAwareBiTRRT``.
"""
from __future__ import annotations

import collections
import math
import time

import numpy as np
from ompl import base as ob

from .validity import Evaluation, StateEvaluator

CACHE_SIZE = 200000  # evaluations kept per checker (one plan, one mode)
# The change of a band's length (m) the band model makes where a link starts or stops touching
# it within 1 mrad: the model samples the robot's surface, so a contact's onset is a step of up
# to about 1 mm. A larger step is a jump (the band caught on a corner and let go).
ONSET_JUMP = 5e-3
# The final-path check's jump (m): a point whose joining a band's path would lengthen it by more
# than this, and a step of the length beyond twice the surface's displacement plus this at
# 1 mrad. It is the tests' and the benchmark's jump ("band passes through the robot": more than
# 2 cm between states 0.01 rad apart); the contact-aware BiTRRT's paths in mode BELOW have steps
# of 1.2 cm within 0.5 mrad on one link, which a 1 cm threshold refused.
JOIN_JUMP = 2e-2


def _coarse_to_fine(k: int):
    """The indices 1..k of a motion's states, ``k`` first, then the middles of the intervals
    left, breadth first: each index once."""
    yield k
    queue = collections.deque([(0, k)])
    while queue:
        lo, hi = queue.popleft()
        if hi - lo < 2:
            continue
        mid = (lo + hi) // 2
        yield mid
        queue.append((lo, mid))
        queue.append((mid, hi))


def state_vector(state, n: int) -> np.ndarray:
    return np.array([state[i] for i in range(n)])


class BandAwareValidityChecker(ob.StateValidityChecker):
    def __init__(self, si, evaluator: StateEvaluator, sides, no_contact: bool = False):
        super().__init__(si)
        self.ev, self.sides, self.no_contact = evaluator, tuple(sides), bool(no_contact)
        self.n = si.getStateDimension()
        self._cache: dict[bytes, Evaluation] = {}

    def evaluation(self, q: np.ndarray) -> Evaluation:
        """The evaluation of joint vector ``q`` (rad), from the cache when it was asked before."""
        q = np.asarray(q, float)
        key = q.tobytes()
        e = self._cache.get(key)
        if e is None:
            e = self.ev.evaluate(q, self.sides, no_contact=self.no_contact)
            if len(self._cache) < CACHE_SIZE:
                self._cache[key] = e
        return e

    def isValid(self, state) -> bool:  # noqa: N802 - OMPL's name
        return self.evaluation(state_vector(state, self.n)).valid

    def clear(self):
        self._cache.clear()


class DeadlinePassed(Exception):
    """A motion check stopped at the validator's ``deadline``: its verdict is unknown."""


class BandAwareMotionValidator(ob.MotionValidator):
    def __init__(self, si, checker: BandAwareValidityChecker, resolution: float):
        super().__init__(si)
        self.checker, self.resolution = checker, float(resolution)
        self.n = si.getStateDimension()
        self._joins: dict[bytes, float] = {}  # BandModel.join_clearance per state (final-path check)
        # ``time.perf_counter`` time after which ``check`` raises DeadlinePassed before its next
        # state evaluation (None: never); ``check_within`` sets it for one check (the planner's
        # shortcutting and final check: one motion of a final check took 0.8 s, past the end
        # of a mode's share)
        self.deadline: float | None = None

    def _in_time(self):
        if self.deadline is not None and time.perf_counter() > self.deadline:
            raise DeadlinePassed

    def check(self, q1, q2, joins: bool = False) -> tuple[bool, float]:
        """(valid, the largest state cost along the motion from q1 to q2, rad); ``joins``: also
        bisect where a point far out of a band's plane may join its path (``_continuous``)."""
        q1, q2 = np.asarray(q1, float), np.asarray(q2, float)
        d = float(np.linalg.norm(q2 - q1))
        k = max(1, int(math.ceil(d / self.resolution)))
        qs = [q1] + [q1 + (q2 - q1) * (i / k) for i in range(1, k + 1)]
        # the states first, coarse to fine (the end, the middle, the quarters, ...), as OMPL's
        # DiscreteMotionValidator orders them: an invalid state is met after a few evaluations,
        # where in order it was met after half the motion on average (most of the shortcuts
        # tried are invalid). Then the continuity of each step (from state i - 1 to i), in the
        # same order: each step's test needs only its two states. The verdict is that of
        # checking in order.
        order = list(_coarse_to_fine(k))
        evals = [self.checker.evaluation(q1)] + [None] * k
        for i in order:
            self._in_time()
            evals[i] = self.checker.evaluation(qs[i])
            if not evals[i].valid:
                return False, math.inf
        for i in order:
            if not self._continuous(qs[i - 1], evals[i - 1], qs[i], evals[i], 0, joins=joins):
                return False, math.inf
        return True, max(e.cost for e in evals[1:])

    def _continuous(self, qa, ea, qb, eb, depth, onset=False, joins=False) -> bool:
        """Between two checked states whose band length changes by more than 1 cm, the motion is
        bisected down to steps of 5 mrad, where a change larger than twice the largest
        displacement of the robot's surface is a jump.

        Between two states whose set of touching links differs, the motion is bisected down to
        steps of 1 mrad whatever the change of length: the band may pass over a third link in
        between (a corner of the hand caught for a few mrad on the way from no contact to link
        6, a 3.5 cm jump of the length that the endpoints 0.02 rad apart do not show). Within
        that bisection (``onset``) a step of up to ``ONSET_JUMP`` beyond twice the surface's
        displacement is a contact's onset, not a jump.

        Where a link that may not touch a band (a finger) comes within twice the surface's
        displacement (plus the evaluator's ``graze``) of a band at either end, the motion is
        bisected down to 1 mrad as well, each state checked: between two valid states 0.02 rad
        apart a finger pressed a band for a few mrad (an OMPL RRTConnect path in mode ABOVE,
        one in 60 seeds, caught by the 0.01 rad check of the test, not by the validator).

        With ``joins`` (the planner's check of its final path, ``first_invalid_motion``) the
        same 1 mrad bisection runs where a surface point whose joining would lengthen a band by
        more than ``JOIN_JUMP`` (2 cm) is within that reach of touching it at either end, and a
        step there is a jump when it exceeds twice the displacement by more than ``JOIN_JUMP``
        (``BandModel.join_clearance``): link 7 joined the band on link 6 for 3.5-12.5 mrad
        between two checked states with the band on link 6 alone, its point 8 cm out of the
        band's plane, a 2.2-3.2 cm jump of the length (OMPL RRTConnect paths in mode ABOVE, 3 of
        400; README "Known weaknesses"). In the search it cost a third of the plans within 10 s,
        so only the final path gets it."""
        if not (ea.bands and eb.bands):
            return True
        step = float(np.linalg.norm(qb - qa))
        relink = any(set(sa.contact_links) != set(sb.contact_links) for sa, sb in zip(ea.bands, eb.bands))
        onset = onset or relink
        dl = max(abs(sb.length - sa.length) for sa, sb in zip(ea.bands, eb.bands))
        ev = self.checker.ev
        Pa, Pb = ev.ps.surface_points(qa), ev.ps.surface_points(qb)  # cached: just evaluated
        D = Pb - Pa   # the largest point displacement: the root of the largest squared norm
        disp = math.sqrt(float(np.max(np.add.reduce(D * D, axis=1))))
        reach = 2.0 * disp + ev.graze
        near = min(ea.restricted_clearance, eb.restricted_clearance) < reach or \
            (joins and min(self._join_clearance(qa, ea), self._join_clearance(qb, eb)) < reach)
        if dl <= 1e-4 and not relink and not near:
            return True
        if not relink and not near and dl <= 2.0 * disp + 1e-4 and (dl <= 1e-2 or step <= 5e-3):
            return True
        if step < 1e-3 or depth > 12:
            return dl <= 2.0 * disp + (JOIN_JUMP if joins else ONSET_JUMP if onset else 1e-4)
        qm = 0.5 * (qa + qb)
        self._in_time()
        em = self.checker.evaluation(qm)
        return em.valid and self._continuous(qa, ea, qm, em, depth + 1, onset, joins) and \
            self._continuous(qm, em, qb, eb, depth + 1, onset, joins)

    def _join_clearance(self, q, e) -> float:
        key = q.tobytes()
        c = self._joins.get(key)
        if c is None:
            ev = self.checker.ev
            P = ev.ps.surface_points(q)
            c = min(bm.join_clearance(P, st, side, robot_side=rs, detour=JOIN_JUMP, upto=ev.clearance_horizon)
                    for bm, st, side, rs in zip(ev.bands, e.bands, self.checker.sides, ev.robot_side))
            if len(self._joins) < CACHE_SIZE:
                self._joins[key] = c
        return c

    def first_invalid_motion(self, path, deadline: float | None = None) -> int | None:
        """Index ``i`` of the first motion ``path[i] -> path[i + 1]`` that is not valid when
        checked with ``joins`` (``_continuous``), -1 if none is: the planner's check of its
        final path. The search's motions are checked without it (its cost there, README "Known
        weaknesses"); one path's motions cost 0.5-2 s (ROS-free, trials variants), so the check
        stops at ``deadline`` (``time.perf_counter`` time), within a motion too, and returns
        None if a motion is left unchecked then: a path not checked within the planner's time
        limit is no plan (mode ANY ran 3.5 s past its 30 s limit on this check in a trial)."""
        for i, (a, b) in enumerate(zip(path[:-1], path[1:])):
            verdict = self.check_within(a, b, deadline, joins=True)
            if verdict is None:
                return None
            if not verdict[0]:
                return i
        return -1

    def check_within(self, q1, q2, deadline: float | None, joins: bool = False):
        """``check(q1, q2, joins)`` stopped at ``deadline`` (``time.perf_counter`` time, None:
        never) before its next state evaluation: None if it did not finish by then."""
        previous, self.deadline = self.deadline, deadline
        try:
            return self.check(q1, q2, joins)
        except DeadlinePassed:
            return None
        finally:
            self.deadline = previous

    def checkMotion(self, s1, s2, *last_valid) -> bool:  # noqa: N802 - OMPL's name
        return self.check(state_vector(s1, self.n), state_vector(s2, self.n))[0]


class BandDeformationObjective(ob.OptimizationObjective):
    def __init__(self, si, checker: BandAwareValidityChecker):
        super().__init__(si)
        self.checker = checker
        self.n = si.getStateDimension()

    def stateCost(self, state):  # noqa: N802 - OMPL's name
        return ob.Cost(self.checker.evaluation(state_vector(state, self.n)).cost)

    def motionCost(self, s1, s2):  # noqa: N802 - OMPL's name
        q1, q2 = state_vector(s1, self.n), state_vector(s2, self.n)
        c = 0.5 * (self.checker.evaluation(q1).cost + self.checker.evaluation(q2).cost)
        return ob.Cost(c * float(np.linalg.norm(q2 - q1)))


def band_aware_space_information(space, evaluator: StateEvaluator, sides, *, no_contact: bool, resolution: float):
    """A SpaceInformation of ``space`` with the band-aware checker and motion validator set."""
    si = ob.SpaceInformation(space)
    checker = BandAwareValidityChecker(si, evaluator, sides, no_contact)
    motion = BandAwareMotionValidator(si, checker, resolution)
    si.setStateValidityChecker(checker)
    si.setMotionValidator(motion)
    si.setup()
    return si, checker, motion
