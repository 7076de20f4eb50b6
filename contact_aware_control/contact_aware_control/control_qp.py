"""Contact-aware control QP (Li, Zamora, Zheng, Coros, "Embracing Safe Contacts with Contact-aware Planning and Control"), solved every control tick with proxsuite.

Decision variables, written as increments from the current tick so that the solver's absolute
tolerance is a tolerance on motion, not on absolute angles::

    x = [ a = q' - q,  b = q_cmd' - q_cmd,  d = f' - f,  s,  e,  t,  rho ]   (n, n, m, m, m, m, nr)

Problem (the paper's contact-aware QP, with a slack ``s`` on the force bound so that the QP
stays feasible when a force already exceeds the limit, e.g. after an impact, and soft rows
``e``, ``t`` for the two constraints that the contact model can contradict):

    min   ||q_cmd' - q_ref'||^2 + eps ||q_cmd' - q_cmd||^2 + w_s ||s||^2 + w_1 1^T s
          + w_s ||e||^2 + w_v 1^T e + w_s ||t||^2 + w_v 1^T t
          + w_s ||rho||^2 + w_1 1^T rho
    s.t.  Kq (q' - q_cmd') - Ju^T f' = 0              quasi-static impedance balance
          C (f' - f) + Ju (q' - q) = 0                contact dynamics, compliance form
          f' - s - e <= f_max,   s >= 0, e >= 0       force bound
          0 <= s <= max(0, f - f_max)                 a contact at or above its bound is
                                                      released, never pushed: f' <= f
                                                      (soft through e, priced w_v)
          f' + t >= 0,   t >= 0                       no pulling contact (only for contacts
                                                      pressing with f >= f_release; soft
                                                      through t, priced w_v)
          sum_{i in g} (f'_i - s_i - e_i) <= max(F_g, sum_{i in g} f_i)
                                                      load bound of a band g touching
                                                      several links (not in the paper)
          Z G (q' - q) - rho <= Z h,  rho >= 0        impact bound: the approach speed of
                                                      the surface near the nominal cabinet
                                                      (impact_bound, not in the paper)
          |q_cmd' - q_cmd| <= dq_max                  step bound (per tick)
          q_min <= q_cmd' <= q_max                    joint position limits

``C = diag(c_i)``, ``c_i = 1/Kc_i`` (0 = rigid, the start value for an unknown contact).

Every inequality but the command box has a slack, so the problem is always feasible (the
equalities have a solution (a, d) for every b: their matrix [[Kq, -Ju^T], [Ju, C]] has Kq > 0,
C >= 0). ``e`` and ``t`` are an exact penalty (Nocedal and Wright, section 17.2): priced far
above what the tracking gains per newton (w_v = 1000 per N against objective gradients of order
1e-3), they are zero whenever the hard rows f' <= max(f, f_max) and f' >= 0 can be met, and the
solution is then that of the hard problem; when they cannot (the quasi-static model, driven by
an imbalance of the measured state, predicts a force change that no command within one step can
undo), the solution is the command that breaks them least. ``QPResult.relaxed`` says when they
are used. (They were hard rows with a retry without them after a PRIMAL_INFEASIBLE first solve;
the retry dropped f' >= 0, the cap and the impact bound altogether.)
Each piece below says what it adds: objective terms, equalities, inequalities or bounds on the
command increment. A piece's ``*_structure`` function writes its entries that are the same on
every tick (once per problem shape: the Hessian, the impedance's ``Kq`` blocks, the slacks'
rows), the piece itself those of the tick. :meth:`ContactAwareQP.solve` assembles them and
solves, warm-started from the previous tick's solution when the problem's shape (contacts,
load-bound rows, impact rows) did not change.

A warm start takes the last tick's primal and dual solution but restarts proxsuite's proximal
parameters (``mu_eq``, ``mu_in``) from their defaults. Otherwise proxsuite goes on from those the
last solve ended with, which its augmented Lagrangian adapted to that problem; on some ticks the
solve then ran out of its budget, and the cold retry (which drops the impact rows) solved the
same problem in 9-18 iterations. Measured ROS-free on ``test_closed_loop_core``'s scenes, ticks
retried without the reset -> with it: band push 7 -> 1 of 3500 (the estimator's force form 8 ->
0 with the mean variance, 8 -> 2-3 with the sample variance), rigid contact 2 -> 0 of 9000; the
most iterations of a tick 220 -> 87.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
import proxsuite

_SOLVED = proxsuite.proxqp.QPSolverOutput.PROXQP_SOLVED
_INFEASIBLE = proxsuite.proxqp.QPSolverOutput.PROXQP_PRIMAL_INFEASIBLE
_WARM = proxsuite.proxqp.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT
_COLD = proxsuite.proxqp.InitialGuess.NO_INITIAL_GUESS
NO_ROW = 1e20  # the bound of an unused impact-bound row
RELAXED_FORCE = 1e-6  # N: a soft row's violation above this marks the tick relaxed
RETRY_IMPACT_TOLERANCE = 1e-3  # m/s: how far the retry's predicted approach may pass an impact row


@dataclass
class ContactTerm:
    """One contact as the QP sees it: reduced Jacobian, measured force, compliance."""

    Ju: np.ndarray          # (n,) = n_i^T J(q, p_i)
    force: float            # measured normal force f_i (N)
    compliance: float = 0.0  # c_i = 1/Kc_i (m/N), 0 = rigid
    f_max: float | None = None  # this contact's bound (N); None = the QP's f_max
    group: str = ""          # the deformable object (band) of the contact; "" = none


@dataclass
class QPResult:
    q_cmd: np.ndarray       # next command q_cmd'
    q_pred: np.ndarray      # predicted q'
    f_pred: np.ndarray      # predicted f'
    status: int             # 0 solved, 1 fallback (hold)
    message: str
    solve_time: float       # s, wall time of assembly + solve
    slack: float = 0.0
    iterations: int = 0     # the solver's inner iterations this tick, over both solves
    relaxed: bool = False   # the solution uses the soft rows e or t (above RELAXED_FORCE N)
    retried: bool = False   # the first solve did not succeed; the retry ran
    infeasible: bool = False  # a solve of this tick ended PRIMAL_INFEASIBLE (none should)


@dataclass
class _Problem:
    """The arrays of one problem shape (contacts ``m``, load-bound rows ``ng``, impact rows
    ``nr``). Made once per shape: the entries that do not change from tick to tick (the
    objective's Hessian, the impedance's ``Kq`` blocks, the slacks' rows) are written then by
    the pieces' ``*_structure`` functions, and each tick's pieces write only what changes."""

    n: int
    m: int
    ng: int = 0  # load-bound rows (bands touching several links)
    nr: int = 0  # impact-bound rows (impact_bound.ImpactBound)
    H: np.ndarray = field(init=False)
    g: np.ndarray = field(init=False)
    A: np.ndarray = field(init=False)
    b: np.ndarray = field(init=False)
    C: np.ndarray = field(init=False)
    l: np.ndarray = field(init=False)
    u: np.ndarray = field(init=False)

    def __post_init__(self):
        n, m = self.n, self.m
        self.nx = 2 * n + 4 * m + self.nr
        self.ia, self.ib = slice(0, n), slice(n, 2 * n)
        self.id, self.is_ = slice(2 * n, 2 * n + m), slice(2 * n + m, 2 * n + 2 * m)
        self.ie, self.it = slice(2 * n + 2 * m, 2 * n + 3 * m), slice(2 * n + 3 * m, 2 * n + 4 * m)
        self.ir = slice(2 * n + 4 * m, self.nx)
        self.H = np.zeros((self.nx, self.nx))
        self.g = np.zeros(self.nx)
        self.A = np.zeros((n + m, self.nx))
        self.b = np.zeros(n + m)
        # inequality rows: command box (n), force bound (m), slack s (m), excess e >= 0 (m),
        # no pull (m), its slack t >= 0 (m), load bound (ng), impact bound (nr), its slack >= 0
        # (nr)
        rows = n + 5 * m + self.ng + 2 * self.nr
        self.C = np.zeros((rows, self.nx))
        self.l = np.full(rows, -1e20)
        self.u = np.full(rows, 1e20)
        self.C[:n, self.ib] = np.eye(n)
        # flat indices of the diagonals the pieces add to (no identity matrix built per tick)
        self.diag_a = np.arange(0, n) * (self.nx + 1)
        self.diag_b = np.arange(n, 2 * n) * (self.nx + 1)
        self.diag_d = np.arange(2 * n, 2 * n + m) * (self.nx + 1)
        self.diag_s = np.arange(2 * n + m, 2 * n + 4 * m) * (self.nx + 1)  # s, e and t
        self.diag_r = np.arange(2 * n + 4 * m, self.nx) * (self.nx + 1)
        # rows of the force bound, of its slacks, of the no-pull bound and of the load bound
        self.force_rows = slice(n, n + m)
        self.slack_rows = slice(n + m, n + 2 * m)
        self.excess_rows = slice(n + 2 * m, n + 3 * m)
        self.pull_rows = slice(n + 3 * m, n + 4 * m)
        self.pull_slack_rows = slice(n + 4 * m, n + 5 * m)
        self.load_rows = slice(n + 5 * m, n + 5 * m + self.ng)
        self.impact_rows = slice(n + 5 * m + self.ng, n + 5 * m + self.ng + self.nr)
        self.impact_slack_rows = slice(n + 5 * m + self.ng + self.nr, rows)
        # flat index of A's compliance entries (row n + i, column 2 n + i)
        self.compliance_at = (n + np.arange(m)) * self.nx + 2 * n + np.arange(m)
        # the terms of the impedance balance's right-hand side, Kq (q - q_cmd) and -Ju_i f_i
        self.balance_terms = np.zeros((m + 1, n))
        self.load_groups_written = None  # the groups whose load-bound rows C holds
        self.Hflat = self.H.reshape(-1)  # a view: writes go into H
        self.Aflat = self.A.reshape(-1)


# ------------------------------------------------------------------------------ pieces
# Each piece adds one term of the problem. Its ``*_structure`` part writes the entries that are
# the same on every tick (once per problem shape), the piece itself those of the tick.
def tracking_structure(P: _Problem):
    """Objective ||q_cmd + b - q_ref||^2: H_bb += 2 I."""
    P.Hflat[P.diag_b] += 2.0


def add_tracking(P: _Problem, q_cmd, q_ref):
    """Objective ||q_cmd + b - q_ref||^2: g_b = 2 (q_cmd - q_ref)."""
    P.g[P.ib] = 2.0 * (q_cmd - q_ref)


def smoothing_structure(P: _Problem, eps):
    """Objective eps ||b||^2 (the paper's eps ||q_cmd' - q_cmd||^2): H_bb += 2 eps I."""
    P.Hflat[P.diag_b] += 2.0 * eps


def contact_dynamics_structure(P: _Problem, Kq):
    """The impedance's blocks of the equalities, ``Kq a - Kq b``, and a tiny regularisation of
    a and d (they are determined by the equalities; H stays strictly convex)."""
    Kd = np.diag(Kq)
    P.A[:P.n, P.ia] = Kd
    P.A[:P.n, P.ib] = -Kd
    P.Hflat[P.diag_a] += 1e-9
    P.Hflat[P.diag_d] += 1e-9


def add_contact_dynamics(P: _Problem, Kq, q, q_cmd, Ju, f, compliance):
    """Equalities. Impedance balance Kq (q' - q_cmd') - Ju^T f' = 0 in increments:
    Kq a - Kq b - Ju^T d = -(Kq (q - q_cmd) - Ju^T f); contact dynamics C d + Ju a = 0.
    ``Ju``: m x n reduced Jacobians, ``f``: measured forces, ``compliance``: c_i."""
    n = P.n
    P.A[:n, P.id] = -Ju.T
    P.A[n:, P.ia] = Ju
    P.Aflat[P.compliance_at] = compliance
    # r0 = Kq (q - q_cmd) - sum_i Ju_i f_i, one reduction over the rows of the terms (summed
    # row after row, in the contacts' order: the same sums every tick)
    T = P.balance_terms
    np.multiply(Kq, q - q_cmd, out=T[0])
    np.multiply(Ju, -f[:, None], out=T[1:])
    np.negative(np.add.reduce(T, axis=0), out=P.b[:n])


def force_bound_structure(P: _Problem, w_slack, w_slack_linear, w_violation):
    """Rows ``d_i - s_i - e_i`` (force bound), ``s_i`` (its slack), ``e_i`` (its excess over
    the cap), ``d_i + t_i`` (no pull) and ``t_i`` (its slack); objective w_s ||s||^2 + w_1 1^T s
    + w_s ||e||^2 + w_v 1^T e + w_s ||t||^2 + w_v 1^T t."""
    n, m = P.n, P.m
    i = np.arange(m)
    d, s, e, t = 2 * n + i, 2 * n + m + i, 2 * n + 2 * m + i, 2 * n + 3 * m + i
    P.C[P.force_rows.start + i, d] = 1.0
    P.C[P.force_rows.start + i, s] = -1.0
    P.C[P.force_rows.start + i, e] = -1.0
    P.C[P.slack_rows.start + i, s] = 1.0
    P.C[P.excess_rows.start + i, e] = 1.0
    P.C[P.pull_rows.start + i, d] = 1.0
    P.C[P.pull_rows.start + i, t] = 1.0
    P.C[P.pull_slack_rows.start + i, t] = 1.0
    P.l[P.slack_rows] = P.l[P.excess_rows] = P.l[P.pull_slack_rows] = 0.0
    P.Hflat[P.diag_s] += 2.0 * w_slack
    P.g[P.is_] += w_slack_linear
    P.g[P.ie] += w_violation
    P.g[P.it] += w_violation


def add_force_bound(P: _Problem, f, bound, f_release):
    """Inequalities f + d - s - e <= bound, 0 <= s <= max(0, f - bound), e >= 0, and
    f + d + t >= 0, t >= 0 (``f``: measured forces, ``bound``: each contact's bound).

    The slack is capped at the contact's present excess, ``s <= max(0, f - f_max)``: a contact
    that appears at or above its bound (an impact, a band that slid onto the link) may keep its
    force for a tick but never grows (``f' <= f``), and the slack's cost releases it. Force
    beyond the cap needs ``e``, priced w_v.

    The no-pull row f' >= 0 keeps the model from predicting a pulling contact (with several
    nearly parallel contact rows the split of the force would otherwise be arbitrary, and a
    negative share would let the others exceed the limit). It is left out for contacts already
    below ``f_release``, so that the arm can always leave a contact. A predicted pull needs
    ``t``, priced w_v."""
    room = np.subtract(bound, f, out=P.u[P.force_rows])
    np.maximum(0.0, -room, out=P.u[P.slack_rows])
    pull = np.negative(f, out=P.l[P.pull_rows])
    pull[f < f_release] = -1e20


def load_groups(contacts) -> list[list[int]]:
    """The contacts of each band that touches more than one link (``ContactTerm.group``)."""
    groups: dict[str, list[int]] = {}
    for i, c in enumerate(contacts):
        if c.group:
            groups.setdefault(c.group, []).append(i)
    return [ix for ix in groups.values() if len(ix) > 1]


def add_load_bound(P: _Problem, groups, f, bound):
    """Inequalities sum_{i in g} (f_i + d_i - s_i) <= max(F_g, sum_{i in g} f_i), one per band g
    that touches several links, with ``F_g`` the smallest bound of its contacts.

    A band's load is not tied to the links that carry it: it slides along the arm (the hand's
    share of 15 N went onto link 7, which then held 19.5 N against f_max 15 N in a trial). The
    per-contact bound f'_i <= f_max holds whatever the band does only if the band's whole load
    does, because all of it can end up on one link. A band already above it may keep its load
    but not add to it (as the per-contact cap ``f' <= f``); the contacts' slacks (s capped, e
    priced w_v) are the rows' slack too. The rows' entries are written when the groups change
    (they seldom do from one tick to the next), their bounds every tick."""
    n, m = P.n, P.m
    if groups != P.load_groups_written:
        for k, ix in enumerate(groups):
            row = P.load_rows.start + k
            P.C[row, :] = 0.0
            P.C[row, [2 * n + i for i in ix]] = 1.0
            P.C[row, [2 * n + m + i for i in ix]] = -1.0
            P.C[row, [2 * n + 2 * m + i for i in ix]] = -1.0
        P.load_groups_written = groups
    forces, bounds = f.tolist(), bound.tolist()
    for k, ix in enumerate(groups):
        row = P.load_rows.start + k
        total = 0.0
        for i in ix:
            total += forces[i]
        P.u[row] = max(0.0, min(bounds[i] for i in ix) - total)


def impact_bound_structure(P: _Problem, w_slack, w_slack_linear):
    """The slack rho of the impact rows: ``-rho`` in each row, rows ``rho >= 0``; objective
    w_s ||rho||^2 + w_1 1^T rho."""
    r = np.arange(P.nr)
    P.C[P.impact_rows.start + r, P.ir.start + r] = -1.0
    P.C[P.impact_slack_rows.start + r, P.ir.start + r] = 1.0
    P.l[P.impact_slack_rows] = 0.0
    P.Hflat[P.diag_r] += 2.0 * w_slack
    P.g[P.ir] += w_slack_linear


def add_impact_bound(P: _Problem, G, h, Z):
    """Inequalities Z G a - rho <= Z h and rho >= 0 (``impact_bound``, (2): the approach speed
    of the robot's surface near the nominal cabinet, G a <= h in m/s, written as the impact
    force Z G a in N); objective w_s ||rho||^2 + w_1 1^T rho (``impact_bound_structure``): a
    speed above the bound costs as the force ``rho`` an impact at that speed adds, priced as
    the force bound's slack. (With the slack in m/s its weight w_s Z^2, about 1e8, made the
    problem so ill-conditioned that proxsuite ran out of iterations where a band contact
    appeared: trial variant 37.)"""
    if not P.nr:
        return
    P.C[P.impact_rows, P.ia] = Z * G
    P.u[P.impact_rows] = np.where(h >= NO_ROW, NO_ROW, Z * h)


def command_box(q_cmd, dq_max_tick, q_min, q_max):
    """Bounds on b from the step bound |b| <= dq_max and the joint limits q_min <= q_cmd + b <= q_max."""
    lo = np.maximum(-dq_max_tick, q_min - q_cmd)
    hi = np.minimum(dq_max_tick, q_max - q_cmd)
    return lo, hi


def all_finite(x: np.ndarray) -> bool:
    """Every entry finite (one reduction: a NaN or an infinity makes the sum of squares
    non-finite; one that overflows, with entries above 1e150, counts as non-finite too, which
    only holds the arm)."""
    return math.isfinite(np.vdot(x, x))


# ------------------------------------------------------------------------------ solver
class ContactAwareQP:
    def __init__(self, Kq, q_min, q_max, dq_max_tick, *, eps=1e-4, w_slack=100.0,
                 w_slack_linear=100.0, w_violation=1000.0, f_release=0.5, max_iter=20, max_iter_in=10,
                 retry_max_iter=50, retry_max_iter_in=20):
        """``w_violation``: the price per newton of the soft rows e (force above the cap) and t
        (a predicted pull). ``max_iter`` and ``max_iter_in`` bound proxsuite's outer and inner
        iterations of the first solve, ``retry_max_iter`` and ``retry_max_iter_in`` those of the
        retry (cold, without the impact rows; its command is kept only where its predicted
        approach keeps them, else the arm holds) after a first solve that did not succeed, and so
        the tick's time. With proxsuite's defaults (1000 / 1500) an input
        inconsistent with the model (a phantom contact whose force does not answer the arm's
        motion) took up to 1269 iterations and seconds. Measured on the closed-loop scenes of
        ``test_closed_loop_core`` (band push, rigid contact, band and wall; 25 000 ticks): a
        well-posed first solve takes at most 14 iterations, and the few first solves that ran
        to 50 / 20 (500-750 iterations) failed anyway, their relaxed retry then solving in 8-26
        iterations and up to 21 outer ones. So the first solve gets 20 / 10 (at most about 220
        iterations) and the retry 50 / 20; with 200 contradicting contacts merged to 10 a tick
        takes a median of 90 and at most about 310 iterations instead of 1100
        (``test_controller_bounds``). (Those figures are of the hard rows and their relaxed
        retry, before the soft rows e and t.)"""
        self.Kq = np.asarray(Kq, float)
        self.n = self.Kq.size
        self.q_min, self.q_max = np.asarray(q_min, float), np.asarray(q_max, float)
        self.dq_max_tick = np.broadcast_to(np.asarray(dq_max_tick, float), (self.n,)).copy()
        self.eps, self.w_slack, self.w_slack_linear = eps, w_slack, w_slack_linear
        self.w_violation = w_violation
        self.f_release = f_release
        self.budget = {False: (int(max_iter), int(max_iter_in)),
                       True: (int(retry_max_iter), int(retry_max_iter_in))}
        # one problem, solver and warm-start flag per shape (contacts, load-bound rows)
        self._problems: dict[tuple, _Problem] = {}
        self._solvers: dict[tuple, object] = {}
        self._warm: dict[tuple, bool] = {}
        self._guess: dict[tuple, object] = {}     # each solver's initial-guess setting
        self._budget_of: dict[tuple, bool] = {}   # and its budget (True: the retry's)
        # proxsuite's initial proximal parameters, restored on every warm start (otherwise it
        # goes on from those the last solve ended with; module docstring)
        defaults = proxsuite.proxqp.dense.QP(1, 0, 0).settings
        self.mu_eq, self.mu_in = float(defaults.default_mu_eq), float(defaults.default_mu_in)

    def _new_solver(self, P):
        qp = proxsuite.proxqp.dense.QP(P.nx, P.A.shape[0], P.C.shape[0])
        qp.settings.eps_abs = 1e-8
        qp.settings.eps_rel = 0.0
        # proxsuite's default infeasibility tolerance (1e-4) declared feasible problems of a
        # band touching two links PRIMAL_INFEASIBLE (checked against an LP feasibility test
        # on a recorded tick); the problems here are well scaled, so a strict one is safe
        qp.settings.eps_primal_inf = 0.0
        qp.settings.eps_dual_inf = 1e-9
        qp.settings.verbose = False
        qp.settings.compute_timings = False
        return qp

    def _solver(self, shape, fresh=False):
        if shape not in self._solvers or fresh:
            P = self._problems.get(shape) or self._new_problem(shape)
            self._problems[shape], self._solvers[shape], self._warm[shape] = P, self._new_solver(P), False
            self._guess[shape] = None
            self._budget_of.pop(shape, None)
        return self._problems[shape], self._solvers[shape]

    def _new_problem(self, shape) -> _Problem:
        """A problem of this shape with every piece's constant entries written."""
        P = _Problem(self.n, *shape)
        tracking_structure(P)
        smoothing_structure(P, self.eps)
        contact_dynamics_structure(P, self.Kq)
        force_bound_structure(P, self.w_slack, self.w_slack_linear, self.w_violation)
        impact_bound_structure(P, self.w_slack, self.w_slack_linear)
        return P

    def _set_guess(self, shape, qp, guess):
        """proxsuite's initial guess, written only when it changes (a setting's write costs
        microseconds through the binding)."""
        if self._guess[shape] is not guess:  # the binding's enum values are single objects
            qp.settings.initial_guess = guess
            self._guess[shape] = guess

    def _set_budget(self, shape, qp, retry: bool):
        """The iteration budget of the first solve or of the retry, written only when it
        changes."""
        if self._budget_of.get(shape) != retry:
            qp.settings.max_iter, qp.settings.max_iter_in = self.budget[retry]
            self._budget_of[shape] = retry

    def hold(self, q_cmd, msg, t0, iterations=0) -> QPResult:
        """Fallback: the last command (clipped to the limits) with status 1. The controller core
        (``ControllerCore.tick``) holds at the measured state on any failed law, so this command
        matters only to callers of the QP alone."""
        q_hold = np.clip(np.nan_to_num(q_cmd, nan=0.0), self.q_min, self.q_max)
        return QPResult(q_hold, q_hold.copy(), np.zeros(0), 1, msg, time.perf_counter() - t0, 0.0, iterations)

    def _assemble(self, P, q, q_cmd, q_ref, Ju, f, compliance, bound, groups, retry, lo, hi, impact):
        add_tracking(P, q_cmd, q_ref)
        add_contact_dynamics(P, self.Kq, q, q_cmd, Ju, f, compliance)
        add_force_bound(P, f, bound, self.f_release)
        add_load_bound(P, groups, f, bound)
        if impact is not None:
            # the retry releases the contacts without the impact rows: with them and a rigid
            # contact appearing while the command ran ahead of the arm, proxsuite did not
            # converge in 5000 iterations on a recorded tick of a trial (variant 13; of the hard
            # rows' relaxed retry)
            G, h = (impact[0], impact[1]) if not retry else (np.zeros_like(impact[0]), np.full_like(impact[1], NO_ROW))
            add_impact_bound(P, G, h, impact[2])
        P.l[:self.n], P.u[:self.n] = lo, hi

    def solve(self, q, q_cmd, q_ref, contacts: list[ContactTerm], f_max: float, impact=None) -> QPResult:
        """One tick of the contact-aware QP (docs/method.md, M3-M4).

        ``q``: measured joint positions (rad); ``q_cmd``: the last command (rad); ``q_ref``: the
        reference to track at the next tick, q_ref' (rad); ``contacts``: one ContactTerm per
        contact (reduced Jacobian Ju_i = n_i^T J(q, p_i), measured force f_i in N, compliance
        c_i = 1/Kc_i in m/N, optional own bound); ``f_max``: the force bound (N) of contacts
        without their own; ``impact``: ``(G, h, Z)``, the rows ``G (q' - q) <= h`` of the impact
        bound (``impact_bound.ImpactBound.rows``) and the impact impedance (N s/m) that prices
        their slack, or None. Returns the next command q_cmd' (rad), the predicted q' (rad) and f'
        (N), status 0 (solved) or 1 (held: the last command, with the reason in ``message``),
        and the wall time of assembly and solve (s). Any non-finite input holds."""
        t0 = time.perf_counter()
        q, q_cmd, q_ref = np.asarray(q, float), np.asarray(q_cmd, float), np.asarray(q_ref, float)
        if not all_finite(q_cmd) or not math.isfinite(np.vdot(q, q) + np.vdot(q_ref, q_ref)):
            return self.hold(q_cmd if np.isfinite(q_cmd).all() else q, "non-finite input", t0)
        if not math.isfinite(f_max) or f_max <= 0:
            return self.hold(q_cmd, "invalid force limit", t0)
        m = len(contacts)
        try:
            forces = [float(c.force) for c in contacts]
            compliances = [float(c.compliance) for c in contacts]
            Ju = np.array([c.Ju for c in contacts], float) if m else np.zeros((0, self.n))
        except (TypeError, ValueError) as e:
            return self.hold(q_cmd, f"malformed contact data ({e})", t0)
        if Ju.shape != (m, self.n):
            return self.hold(q_cmd, f"contact Jacobians of shape {Ju.shape}, expected ({m}, {self.n})", t0)
        if not (all_finite(Ju) and math.isfinite(sum(forces)) and math.isfinite(sum(compliances))) or (
                m and min(compliances) < 0):
            return self.hold(q_cmd, "non-finite contact data", t0)
        f, compliance = np.array(forces), np.array(compliances)
        bound = np.array([f_max if c.f_max is None else min(f_max, c.f_max) for c in contacts], float)
        lo, hi = command_box(q_cmd, self.dq_max_tick, self.q_min, self.q_max)
        if (lo - hi).max() > 1e-12:
            return self.hold(q_cmd, "command outside the joint limits", t0)
        groups = load_groups(contacts)
        if impact is not None:
            G, h = np.asarray(impact[0], float), np.asarray(impact[1], float)
            if G.ndim != 2 or G.shape[1] != self.n or h.shape != (G.shape[0],) or not (
                    all_finite(G) and not np.isnan(h).any()):
                return self.hold(q_cmd, "invalid impact-bound rows", t0)
            impact = (G, h, float(impact[2]))
        shape = (m, len(groups), 0 if impact is None else impact[0].shape[0])
        P, qp = self._solver(shape)
        iters, infeasible = 0, False
        # The problem is always feasible (every row but the command box has a slack); a first
        # solve that does not succeed within its budget is retried cold with a larger budget and
        # without the impact rows rather than holding the arm, and the retry's command is kept
        # only if its predicted approach keeps the impact rows.
        for retry in (False, True):
            if retry:
                P, qp = self._solver(shape, fresh=True)  # a failed solver's state is not reused
            self._set_budget(shape, qp, retry)
            self._assemble(P, q, q_cmd, q_ref, Ju, f, compliance, bound, groups, retry, lo, hi, impact)
            if self._warm[shape] and not retry:
                self._set_guess(shape, qp, _WARM)
                # the last solution as the start, the proximal parameters from their defaults
                qp.update(P.H, P.g, P.A, P.b, P.C, P.l, P.u, mu_eq=self.mu_eq, mu_in=self.mu_in)
            else:
                self._set_guess(shape, qp, _COLD)
                qp.init(P.H, P.g, P.A, P.b, P.C, P.l, P.u)
            qp.solve()
            results = qp.results
            info = results.info
            iters += info.iter
            infeasible |= info.status == _INFEASIBLE
            x = results.x
            solved = info.status == _SOLVED and all_finite(x)
            if solved:
                break
            self._warm[shape] = False
            if not m and impact is None:
                break
        if solved and retry and impact is not None and (
                impact[0] @ x[P.ia] - impact[1] > RETRY_IMPACT_TOLERANCE).any():
            # The retry has no impact rows; its command is taken only where it keeps them.
            # Otherwise the arm holds: in the demo's seed 7 (ed2c99a) the first solve failed on
            # most ticks of 80 ms while the hand came down at 0.3 m/s onto the bay floor, which
            # it hit at 155 N against f_max 15 N, each tick's command from the retry.
            solved, msg = False, "the retry without the impact rows breaks the impact bound"
        elif not solved:
            msg = f"QP not solved ({info.status.name})"
        if not solved:
            res = self.hold(q_cmd, msg, t0, iters)
            res.retried, res.infeasible = retry, infeasible
            return res
        self._warm[shape] = True
        b = np.minimum(np.maximum(x[P.ib], lo), hi)  # remove solver-tolerance excursions
        q_next = q_cmd + b
        f_pred = f + x[P.id]
        xs = x.tolist()  # the slacks' few entries in floats (numpy calls cost more)
        slack = max(map(float.__add__, xs[P.is_], xs[P.ie])) if m else 0.0  # the force bound's, s + e
        relaxed = bool(m) and max(xs[P.ie.start:P.it.stop]) > RELAXED_FORCE
        return QPResult(q_next, q + x[P.ia], f_pred, 0, "solved", time.perf_counter() - t0, slack, iters,
                        relaxed, retry, infeasible)
