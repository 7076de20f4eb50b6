"""Controller core (ROS-free): per tick, contacts -> reduced Jacobians -> control law -> command.

Knows nothing of topics: the node feeds it states and contacts and publishes what it returns.
The command never leaves the joint limits, never moves more than the step bound per tick, and
holds the last command when an input is missing, stale or not finite.

It keeps the clocks of tracking: the tick time ``t`` (the joint states' stamps), the goal's
time (:meth:`ControllerCore.goal_time`: the tick time since the start, less the time held for
the inputs) and the trajectory's time (:meth:`ControllerCore.trajectory_time`: where along the
trajectory the reference is). The trajectory's clock runs at the rate of the goal's, except:

* it stands still while the core holds for its inputs, so that a trajectory resumes where it
  was held;
* it stands still on a tick whose control law failed (the QP not solved: the core holds at the
  measured state; or a contact it cannot take, on a link the robot model does not have), while
  the goal's clock runs on: the reference waits for the arm it no longer drives, instead of
  running up to ``max_qp_failures`` ticks ahead of it (50 ms), which the first solved tick
  would then chase;
* it advances by at most ``MAX_CLOCK_STEP`` (5 ms) from one tick to the next: after a gap in the
  stamps (a stalled process, or a simulator that fell behind real time and stamped its next
  state later than its physics had advanced) the reference goes on from where it was instead
  of jumping ahead of the arm by the gap, which a command bounded per tick then chases at full
  speed (a realtime demo whose simulator ran at 0.4 of real time with wall-clock stamps drove
  the hand into the bay floor at 141-190 N so);
* it stands still while a contact force is at its bound (``f_i >= f_bound_i``, until every
  force is ``force_margin`` times its cap under its bound): the QP is then what keeps the force, and a
  reference that runs on while the arm is blocked leaves the command ever further ahead of the
  arm (0.25 rad in a trial run), whose impedance then pushes through every error of the
  contact model (friction along a wall, a band sliding on the link) at several times f_max;
* it runs backwards, at the trajectory's own speed, while a force is above its bound by more
  than ``force_margin`` times its cap (above f_max for the links that may push): the reference
  retraces the path that led into the contact until the force is back at its bound;
* a restricted link's contact (a finger on a band, bounded at ``restricted_link_force``)
  scales the rate instead, ``clip((f_bound_i - f_lead_i) / (RESTRICTED_SLOWDOWN cap_i), -1, 1)``
  with ``f_lead = f + max_j(Dq_j / Kq_j) max(0, df/dt)`` (``_force_lead``):
  the reference slows from half the bound on, stands at the bound and retraces above it as
  fast as the force is over. Against the wrist's lag (``Dq / Kq``, 0.3 s) the stop-go rule
  above overshot both ways and cycled a finger between 1.5 and 3.4 N on a 2 N bound.

The goal monitor measures progress and settle time on the goal's clock. It also keeps the recent
joint states by stamp, so that contacts measured at an earlier state (the transport delay of
the contact estimate) are brought forward from that state (:meth:`ControllerCore.contact_terms`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from contact_aware_common.config import RobotConfig

from .control_laws import LAWS
from .control_qp import ContactTerm, QPResult, all_finite
from .impact_bound import ImpactBound
from .stiffness_estimation import stiff_end
from contact_aware_common.robot_model import RobotModel
from .trajectory import JointTrajectory


@dataclass
class ContactInput:
    link: str
    position: np.ndarray
    normal: np.ndarray
    force: float
    stiffness: float = math.nan   # N/m; inf rigid, nan unknown (treated rigid)
    object: str = ""
    stiffness_variance: float = 0.0  # (N/m)^2 of the estimate; inf or nan: unknown (rigid)


FEEDFORWARD_WINDOW = 0.05  # s, the reference velocity's forward difference
RIGID_OBJECT_PREFIX = "cabinet/"  # the scene's rigid parts (scene_builder.CABINET_PREFIX)


def is_band(obj: str) -> bool:
    """A named object that is not a rigid cabinet part: a deformable band."""
    return bool(obj) and not obj.startswith(RIGID_OBJECT_PREFIX)
MIN_COMPLIANCE = 1e-5  # m/N: "rigid" is 100 kN/m, which keeps several rigid contacts well posed
STATE_HISTORY = 50  # joint states kept by stamp (ticks) for the contact delay
# A restricted link's contact (a finger on a band) sets the trajectory clock's rate in
# proportion to its distance from its bound: 1 up to this share of its cap under the bound, 0
# at the bound, -1 this share above it (module docstring)
RESTRICTED_SLOWDOWN = 0.5
FORCE_RATE_FILTER = 0.05  # s, the time constant of a restricted contact's force-rate filter
# s, the most the trajectory's and the goal's clocks advance from one tick to the next: a larger
# gap between two ticks' stamps means states went unanswered for longer than a robot allows
# (a Franka stops after 20 missed commands), and the reference must not jump ahead of the arm by
# the gap (module docstring)
MAX_CLOCK_STEP = 0.005


def _clip(x, lo, hi):
    """np.clip without its Python-level dispatch (a few microseconds a call, per tick)."""
    return np.minimum(np.maximum(x, lo), hi)


def compliance_of(stiffness: float) -> float:
    """c = 1/Kc; unknown (nan), rigid (inf) or non-positive -> rigid (the safe start).

    Rigid is the small compliance ``MIN_COMPLIANCE`` rather than 0: with several rigid contacts
    whose reduced Jacobians are nearly parallel the split of the force among them would
    otherwise be undetermined by the model (statically indeterminate) and arbitrary in the QP."""
    if not math.isfinite(stiffness) or stiffness <= 0:
        return MIN_COMPLIANCE
    return max(1.0 / stiffness, MIN_COMPLIANCE)


@dataclass
class TickOutput:
    q_cmd: np.ndarray
    q_ref: np.ndarray
    result: QPResult
    held: bool
    reason: str = ""
    contact_forces: list = field(default_factory=list)
    clock_rate: float = 1.0  # the trajectory clock's rate this tick: 1, 0 at a force bound, -1 back

    def law_failed(self, hold_reason: str) -> bool:
        """Whether the core held because its law failed (the QP not solved, or a contact it
        cannot take), not for the caller's inputs (``hold_reason``, as given to ``tick``): the
        goal monitor's QP failures and the node's ``failed_ticks``."""
        return self.held and not hold_reason


class ControllerCore:
    def __init__(self, robot: RobotConfig, *, law="qp", rate=1000.0, velocity_scale=1.0,
                 f_max=10.0, force_margin=0.05, eps=1e-4, bias_rate=0.01, velocity_feedforward=True,
                 restricted_link_force=2.0, stiffness_confidence=2.0, band_load_bound=True,
                 model: RobotModel | None = None, impact_bound: dict | None = None, **law_kw):
        """``impact_bound``: the scene and options of the QP's impact bound
        (``impact_bound.ImpactBound``: ``{"scene": SceneConfig, "impact_distance": ...}``), or
        None for none; the baselines have none."""
        self.robot = robot
        # A band touching several links is bounded by its whole load, not link by link: the
        # load slides along the arm, and all of it can end up on one link
        # (control_qp.add_load_bound). False: each contact alone, as in the paper.
        self.band_load_bound = bool(band_load_bound)
        # The QP's contact model uses the stiff end of each estimate's interval, K + z sd(K)
        # (stiffness_estimation.stiff_end): an underestimated stiffness would let the
        # real force rise past the predicted one; an overestimated one only slows the approach.
        if not (math.isfinite(stiffness_confidence) and stiffness_confidence >= 0):
            raise ValueError("stiffness_confidence must be a finite number >= 0")
        self.stiffness_confidence = float(stiffness_confidence)
        # Links outside band_contact_links (the fingers, the base links) must not push a band:
        # whatever the planner allowed, a contact of such a link with anything but a cabinet
        # part (RIGID_OBJECT_PREFIX) is bounded at restricted_link_force instead of f_max.
        self.band_links = set(robot.band_contact_links)
        self.restricted_link_force = float(restricted_link_force)
        # The robot's joint impedance tau = Kq (q_cmd - q) - Dq dq lags a reference moving at
        # dq_ref by Kq^-1 Dq dq_ref (0.08 s x speed on the shoulder, 0.3 s on the wrist of a
        # Panda). The command aims ahead by that much, so the arm follows the planned path, not
        # a path distorted by the joints' different lags. The reference velocity is a forward
        # difference over FEEDFORWARD_WINDOW: the aim changes over that time before a waypoint,
        # and is back on the goal when the reference stops (a central or backward difference
        # would still aim past the goal after the end, and the arm would overshoot it).
        self.impedance_lag = robot.damping / robot.stiffness   # s per joint, Dq / Kq
        self.lag_time = self.impedance_lag if velocity_feedforward else None
        self.max_lag = float(self.impedance_lag.max())
        self._f_lp: dict[tuple[str, str], float] = {}   # a restricted contact's low-passed force
        self._kinds: dict[tuple[str, str], tuple[bool, bool]] = {}  # (link, object) -> _kind
        self.model = model or RobotModel(robot)
        self.dq_max_tick = robot.dq_max * velocity_scale / rate
        if law not in LAWS:
            raise ValueError(f"unknown control law '{law}' (one of {sorted(LAWS)})")
        kw = {"eps": eps} if law == "qp" else {}
        kw.update(law_kw)
        self.law = LAWS[law](robot.stiffness, robot.q_min, robot.q_max, self.dq_max_tick, **kw)
        # the approach speed of the surface near the nominal cabinet (the contact-aware law
        # only, like the force clock below: the baselines track as a joint impedance would)
        self.impact_bound = None
        if impact_bound is not None and law == "qp":
            opts = dict(impact_bound)
            self.impact_bound = ImpactBound(robot, opts.pop("scene"), self.model, **opts)
        # the trajectory clock stands at the force bound and retreats above it (module
        # docstring) for the contact-aware law only: the baselines track their trajectory as a
        # joint impedance controller would
        self.force_clock = law == "qp"
        self.f_max = float(f_max)
        # the QP bounds the predicted force at (1 - margin) f_max: a reserve for the transport
        # delay of the contact measurement and the error of the linear contact model
        self.force_margin = float(force_margin)
        # persistent prediction error per contact (measured - predicted force), learned with an
        # exponential average and subtracted from that contact's bound when positive (never
        # below a bound of zero)
        self.bias_rate = float(bias_rate)
        self._bias: dict[tuple[str, str], float] = {}
        self._pred: dict[tuple[str, str], float] = {}
        self.q_cmd: np.ndarray | None = None
        self.q_hold: np.ndarray | None = None
        self.trajectory: JointTrajectory | None = None
        self._s = 0.0          # s, trajectory time of the last tick
        self._elapsed = 0.0    # s, goal time of the last tick
        self._t_clock: float | None = None  # tick time of the last clock update
        self.clock_rate = 1.0  # +1 tracking, 0 at the force bound, -1 retreating
        self._history: dict[int, np.ndarray] = {}  # ms stamp -> joint state

    def start(self, trajectory: JointTrajectory, t_now: float):
        self.trajectory = trajectory
        self._s, self._elapsed, self._t_clock, self.clock_rate = 0.0, 0.0, float(t_now), 1.0

    def trajectory_time(self) -> float:
        """s, where along the trajectory the reference of the last tick is (module docstring)."""
        return self._s

    def goal_time(self) -> float:
        """s, the tick time since :meth:`start` less the time held for the inputs, at the last tick."""
        return self._elapsed

    def _kind(self, link: str, obj: str) -> tuple[bool, bool]:
        """``(restricted, in_load)`` of a contact: restricted, a link outside band_contact_links on
        anything but a cabinet part (a finger on a band); in_load, ``_in_load``. Worked out once
        per (link, object): they depend on the names and the constructor's options only, and
        every tick asks them of every contact two or three times."""
        key = (link, obj)
        kind = self._kinds.get(key)
        if kind is None:
            restricted = link not in self.band_links and not obj.startswith(RIGID_OBJECT_PREFIX)
            kind = self._kinds[key] = (restricted, self.band_load_bound and is_band(obj) and link in self.band_links)
        return kind

    def _bound_of(self, link: str, obj: str, f_bound: float) -> float:
        """A contact's force bound: ``f_bound`` (under f_max), at most its cap (``_cap_of``)."""
        return min(f_bound, self._cap_of(link, obj))

    def _cap_of(self, link: str, obj: str) -> float:
        """The force a contact must not pass: f_max, or ``restricted_link_force`` for a restricted
        link. A restricted contact's clock slows over RESTRICTED_SLOWDOWN times it."""
        return min(self.f_max, self.restricted_link_force) if self._kind(link, obj)[0] else self.f_max

    def _in_load(self, link: str, obj: str) -> bool:
        """Whether a contact counts in its band's load bound: a band link on a band. A
        restricted link keeps its own small bound and stays out of it: a finger grazing the
        band at 2 N would otherwise cap the band's whole load at 2 N (a trial's goal, reached
        before, then ended STUCK at 1.9 N)."""
        return self._kind(link, obj)[1]

    def _force_lead(self, c: ContactInput, t: float, lp: dict) -> float:
        """N, how far a rising contact force goes on while the arm catches up with its command:
        ``max_j(Dq_j / Kq_j) * max(0, df/dt)``, the slowest joint's impedance lag (0.3 s on a
        Panda's wrist) times the force's rate, a derivative filtered over FORCE_RATE_FILTER
        (``(f - f_lp) / T`` of a first-order low-pass ``f_lp``, kept in ``lp`` for the next
        tick). 0 for a new contact."""
        key = (c.link, c.object)
        prev = self._f_lp.get(key)
        if prev is None or self._t_clock is None:
            lp[key] = float(c.force)
            return 0.0
        dt = max(0.0, t - self._t_clock)
        lp[key] = prev + min(1.0, dt / FORCE_RATE_FILTER) * (c.force - prev)
        return self.max_lag * max(0.0, (c.force - lp[key]) / FORCE_RATE_FILTER)

    def _force_rate(self, contacts: list[ContactInput], f_bound: float, t: float) -> float:
        """The trajectory clock's rate for these measured contacts (module docstring): a band's
        load over the band links it touches counts as one force against the bound
        (``control_qp.add_load_bound``)."""
        if not contacts or not self.force_clock:
            self._f_lp = {}
            return 1.0
        # the links that may push: each force's excess over f_bound, stop-go against the margin
        # force_margin f_max; a restricted link: its own proportional rate
        margin = self.force_margin * self.f_max
        excess_of, rate, lp = [], 1.0, {}
        bound_free = min(f_bound, self.f_max)  # _bound_of, inlined: of a link that may push
        bound_restricted = min(bound_free, self.restricted_link_force)  # and of a restricted one
        loads: dict[str, float] = {}
        for c in contacts:
            restricted, in_load = self._kind(c.link, c.object)
            excess = c.force - (bound_restricted if restricted else bound_free)
            if in_load:
                loads[c.object] = loads.get(c.object, 0.0) + c.force
            if restricted:
                # a restricted link's clock is proportional (RESTRICTED_SLOWDOWN): the stop-go
                # rule of the others, with the wrist's 0.3 s lag behind the command, cycled a
                # finger on a band between 1.5 and 3.4 N (its bound 2 N) until STUCK (trial 33).
                # It acts on the force the arm's lag leads to: f + lag df/dt (a rising force only)
                excess += self._force_lead(c, t, lp)
                cap = self._cap_of(c.link, c.object)
                rate = min(rate, max(-1.0, min(1.0, -excess / (RESTRICTED_SLOWDOWN * cap))))
            else:
                excess_of.append(excess)
        self._f_lp = lp  # contacts that ended are forgotten
        excess_of += [total - f_bound for total in loads.values()]  # none without band_load_bound
        if any(e > margin for e in excess_of):  # over f_max: the reference retreats
            return -1.0
        if any(e >= 0.0 or (self.clock_rate <= 0.0 and e > -margin) for e in excess_of):
            return min(0.0, rate)
        return rate

    def _advance_clock(self, t: float, held_for_inputs: bool, rate: float):
        if self._t_clock is None:
            self._t_clock = t
        # a stamp behind the last one (reordered, or a bad stamp) moves neither clock, and the
        # clock is not set back by it (the next good stamp would then advance it twice); a gap
        # between two ticks advances them by at most MAX_CLOCK_STEP (module docstring)
        dt = min(max(0.0, t - self._t_clock), MAX_CLOCK_STEP)
        self._t_clock = max(self._t_clock, t)
        if held_for_inputs or self.trajectory is None:
            return
        self.clock_rate = rate
        self._elapsed += dt
        self._s = max(0.0, self._s + rate * dt)

    def state_at(self, t: float) -> np.ndarray | None:
        """The joint state of the tick stamped ``t`` (to the ms), if it is among the last ones."""
        return self._history.get(int(round(t * 1000)))

    def _remember(self, t: float, q: np.ndarray):
        self._history[int(round(t * 1000))] = q
        if len(self._history) > STATE_HISTORY:
            self._history.pop(next(iter(self._history)))

    def stop_tracking(self, q_measured=None):
        """Hold at the reference, where the trajectory's clock stands (the goal at its end), or
        at ``q_measured`` when given: a goal that ended blocked in a contact (STUCK, a failed
        law, a fault) holds where the arm is, not at a reference inside the contact, against
        which a held hand chattered along a cabinet wall at 24.9 N (f_max 20 N) for seconds
        after its STUCK.

        Not at the command less the feedforward's aim-ahead: the command is step-bounded and
        lags the aim when the aim jumps (the clock turning from +1 to -1 turns the aim-ahead
        round, 2 x 0.09 rad on the wrist), and a goal that ended on such a tick (a trial's, right
        after a finger's impact on the bay floor) held 0.18 rad off the arm on the wrist.
        Holding the aimed-ahead command would carry the arm past the end of its trajectory."""
        if self.q_cmd is None:
            self.q_hold = None
        elif q_measured is not None and np.isfinite(q_measured).all():
            self.q_hold = np.clip(np.asarray(q_measured, float), self.robot.q_min, self.robot.q_max)
        elif self.trajectory is not None:
            self.q_hold = np.clip(self.trajectory(self._s), self.robot.q_min, self.robot.q_max)
        self.trajectory = None

    def reference(self, t: float) -> np.ndarray:
        if self.trajectory is not None:
            return self.trajectory(self._s)
        return self.q_hold

    def aim(self, t: float, q_ref: np.ndarray) -> np.ndarray:
        """Where the command tracks: the reference plus the impedance lag of its velocity."""
        # no aim-ahead while the clock waits or retreats at a force bound: aiming behind a
        # retreating reference turned the aim round at once (2 x 0.09 rad on the wrist), and the
        # step-bounded command swung the wrist back at its velocity limit near the cabinet
        if self.trajectory is None or self.lag_time is None or self.clock_rate <= 0.0:
            return q_ref
        # the reference's velocity: the trajectory's times the clock's rate (below 1 where the
        # impact bound slows it)
        v = self.clock_rate * self._reference_velocity(q_ref)
        return _clip(q_ref + self.lag_time * v, self.robot.q_min, self.robot.q_max)

    def _reference_velocity(self, q_ref) -> np.ndarray:
        """rad/s, the trajectory's velocity at the reference (clock rate +1): a forward
        difference over FEEDFORWARD_WINDOW (``q_ref`` is the trajectory at the clock's time)."""
        h = FEEDFORWARD_WINDOW
        return (self.trajectory(self._s + h) - q_ref) / h

    def _impact_rate(self, G, h) -> float:
        """The trajectory clock's rate under the impact bound: the largest in [0, 1] at which
        the reference's approach speed keeps every row of ``impact_bound`` (``G (lag dq_ref)
        <= h``: the rows read the arm's velocity through the lag ``Dq / Kq``). Without it the
        reference runs on ahead of an arm held back by the bound, and the tracking then presses
        the arm into the contact it meets (18.6 N against f_max 15 N, test_impact)."""
        if self.trajectory is None:
            return 1.0
        u = G @ (self.impedance_lag * self._reference_velocity(self.trajectory(self._s)))
        fast = u > h
        if not fast.any():
            return 1.0
        return float(max(0.0, min(1.0, (h[fast] / u[fast]).min())))

    def contact_terms(self, q, contacts: list[ContactInput], q_contacts=None) -> list[ContactTerm]:
        """Reduced Jacobians at q. Contacts measured at an earlier state ``q_contacts`` (one or
        two ticks of transport delay) are brought forward with their own contact model,
        f(q) = f(q_c) - Kc Ju (q - q_c), for soft contacts (rigid ones need no correction:
        the robot cannot have moved along their normal). The model must be at q (``tick``
        updates it once a tick)."""
        terms = []
        if not contacts:
            return terms
        rows = self.model.reduced_jacobians([c.link for c in contacts], [c.position for c in contacts],
                                            [c.normal for c in contacts])
        for c, Ju in zip(contacts, rows):
            comp = compliance_of(stiff_end(c.stiffness, c.stiffness_variance, self.stiffness_confidence))
            f = float(c.force)
            if q_contacts is not None and comp > MIN_COMPLIANCE:
                f = max(0.0, f - float(Ju @ (q - q_contacts)) / comp)
            terms.append(ContactTerm(Ju, f, comp))
        return terms

    def tick(self, t: float, q, contacts: list[ContactInput] | None, hold_reason: str = "",
             contacts_time: float | None = None) -> TickOutput:
        """One control tick at tick time ``t`` (s) and joint state ``q`` (rad).

        ``contacts``: the contact estimates (None: none available, the core holds);
        ``hold_reason``: why the caller's inputs are not good enough (the core holds and the
        trajectory clock stands still); ``contacts_time``: the tick time at which the contacts
        were measured, whose remembered state brings them forward. Returns the command (rad, inside the joint limits and the step bound
        of the last command), the reference, the law's result and whether the core held."""
        q = np.asarray(q, float)
        if self.q_cmd is None:
            if not np.all(np.isfinite(q)):
                raise ValueError("first joint state is not finite")
            self.q_cmd = np.clip(q, self.robot.q_min, self.robot.q_max)
            self.q_hold = self.q_cmd.copy()
        if self.q_hold is None:
            self.q_hold = self.q_cmd.copy()
        finite = all_finite(q)
        f_bound = self.f_max * (1.0 - self.force_margin)
        held = bool(hold_reason) or contacts is None or not finite
        impact = None
        if not held:
            self.model.update(q)  # once a tick: the impact bound's rows and the contact terms
        if self.impact_bound is not None and not held:
            G, h = self.impact_bound.rows(f_bound)
            impact = (G, h, self.impact_bound.Z)
        rate = 1.0 if held else self._force_rate(contacts, f_bound, t)
        if impact is not None and rate > 0.0:
            rate = min(rate, self._impact_rate(impact[0], impact[1]))
        s_before = self._s
        self._advance_clock(t, held, rate)
        q_contacts = self.state_at(contacts_time) if contacts and contacts_time is not None else None
        if finite:
            self._remember(t, q)
        q_ref = self.reference(t)
        forces = [c.force for c in contacts] if contacts else []
        if hold_reason or contacts is None or not finite:
            reason = hold_reason or ("no contact information" if contacts is None else "joint state not finite")
            res = QPResult(self.q_cmd.copy(), self.q_cmd.copy(), np.zeros(0), 1, reason, 0.0)
            return TickOutput(self.q_cmd.copy(), q_ref, res, True, reason, forces, self.clock_rate)
        try:
            terms = self.contact_terms(q, contacts, q_contacts)
        except ValueError as e:  # a contact the law cannot take (an unknown link): held as on a failed law
            self._s = s_before
            res = QPResult(self.q_cmd.copy(), self.q_cmd.copy(), np.zeros(0), 1, str(e), 0.0)
            return TickOutput(self.q_cmd.copy(), q_ref, res, True, str(e), forces, self.clock_rate)
        keys = [(c.link, c.object) for c in contacts]
        bias = {}
        for key, term in zip(keys, terms):
            b = self._bias.get(key, 0.0)
            if key in self._pred:
                b += self.bias_rate * ((term.force - self._pred[key]) - b)
            # at most the bound itself: a bound below zero is no force limit but an infeasible
            # QP (a phantom contact whose force never answers the arm wound the bias up to
            # 216 N, and every tick then ran the solver to its iteration limit: a median of
            # 22 ms a tick)
            own = self._bound_of(key[0], key[1], f_bound)
            b = min(b, own)
            bias[key] = b
            # the bias lowers the contact's own bound (a restricted link's too: taken off
            # f_bound before the min with restricted_link_force, it changed nothing there, and a
            # finger the QP predicted at 2.0 N stayed at 2.6-2.8 N on a band in a trial)
            term.f_max = own - max(0.0, b)
            if self._in_load(key[0], key[1]):
                term.group = key[1]
        self._bias = bias  # contacts that ended are forgotten
        aim = self.aim(t, q_ref)
        res = (self.law.command(q, self.q_cmd, aim, terms, f_bound, impact) if impact is not None
               else self.law.command(q, self.q_cmd, aim, terms, f_bound))
        self._pred = ({k: float(f) for k, f in zip(keys, res.f_pred)} if len(res.f_pred) == len(keys) else {})
        q_next = res.q_cmd
        if res.status != 0:
            # the law failed (QP not solved): hold at the measured state, not at the last
            # command, which in a contact can lie ahead of the arm and keep pushing through the
            # impedance Kq (q_cmd - q) (a torque-sensing run pushed a wall at 208 N so)
            q_next = _clip(q, self.robot.q_min, self.robot.q_max)
            self._s = s_before  # the trajectory's clock stands (module docstring)
        # last line of defence: limits and step bound, whatever the law returned
        if not all_finite(q_next):
            q_next = self.q_cmd.copy()
        q_next = _clip(q_next, self.q_cmd - self.dq_max_tick, self.q_cmd + self.dq_max_tick)
        q_next = _clip(q_next, self.robot.q_min, self.robot.q_max)
        self.q_cmd = q_next
        return TickOutput(q_next.copy(), q_ref, res, res.status != 0, res.message if res.status else "", forces,
                          self.clock_rate)
