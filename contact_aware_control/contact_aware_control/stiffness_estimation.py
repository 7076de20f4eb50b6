"""Online contact-stiffness identification (Li, Zamora, Zheng, Coros, "Embracing Safe Contacts with Contact-aware Planning and Control"), ROS-free.

Per contact, recursive least squares with a forgetting factor ``lam`` on the paper's linear
contact model

    f(k+1) - f(k) = -Kc Ju dq     <=>     phi = Kc y,   y = Ju dq,  phi = -(f(k+1) - f(k)),

with an excitation gate (no update while ``|Ju dq|`` is below the displacement noise), a
variance output, a rigid start (the paper's initial estimate ``Kc = +inf``) and a reset whenever
a contact appears or disappears. Samples are taken over ``interval`` ticks so that the increments
rise above sensor noise.

Contacts are associated across ticks by link (and object, when both name one) and proximity.
Contacts with the same named object (one band touching several links) share one estimate: the
stiffness belongs to the object, and the contacts of one band are coupled through its tension,
so per-contact regressions on them are confounded (each link's force also changes with the
other links' motion). The shared estimate is reset when the object's last contact disappears;
contacts with an unknown object (empty name) have their own estimate, reset with the contact.

Two choices (``StiffnessEstimator(regression=..., variance=...)``, the estimator node's
parameters of the same names), measured by replay and in the trials in the README ("Stiffness
estimation"):

* ``regression``: ``"force"`` (the default, :class:`Stiffness`) fits the force form
  ``phi = K y``, gated on its regressor ``|y|`` alone; ``"compliance"`` (:class:`Compliance`)
  fits ``y = c phi`` for ``c = 1/Kc``, the form in which the paper writes its RLS. Force changes
  that the contact's own motion does not explain (the band's other contacts, its sliding,
  friction) are noise in ``phi``: the force form averages them out, while the compliance form,
  whose regressor then carries them, is biased stiff (its ``K = sum phi^2 / sum y phi`` is the
  force form's ``sum y phi / sum y^2`` divided by the squared correlation of y and phi), and its
  gates on ``|phi|`` and on the sign of ``y phi`` keep the samples whose noise adds to the force
  change, a selection that biases it stiffer still.
* ``variance``: ``"sample"`` (the default) reports the spread of one sample about the estimate,
  the variance of the mean times the number of samples it averages, ``N = min(updates,
  1 / (1 - lam))``; ``"mean"`` the variance of the window's mean. The true stiffness changes
  within the window (the wrap geometry), so the interval that should hold it is that of one
  sample. The unbiased force form trails a band that tightens, so the force bound relies on this
  interval: the QP takes the stiff end ``K + z sd(K)`` (:func:`stiff_end`).

A scalar Kalman filter on the force-form model (``phi = K y``: no windup through a relative
random walk, a physical range, a reset per link, a variance from the noise model) was built and
measured as a replacement (git history, commit 8b04713): its interval covered the truth 80 % of
the time against 19 % for the compliance form with the mean's variance, but its estimate
trailed below the truth while a band tightened, and the band push then peaked at 9.3 N against
1.1 x 8 N (``test_closed_loop_core``, the DDS test), where this RLS stays inside in either form
(the compliance form by its stiff bias, the force form by the stiff end of its interval).
README, "Stiffness estimation".
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

REGRESSIONS = ("compliance", "force")
VARIANCES = ("mean", "sample")


def _averaged(lam: float, updates: int, variance: str) -> float:
    """The factor from the variance of the mean to the reported one: 1 (``"mean"``), or the
    number of samples the forgetting averages, ``min(updates, 1 / (1 - lam))`` (``"sample"``)."""
    if variance == "mean":
        return 1.0
    return float(updates) if lam >= 1.0 else min(float(updates), 1.0 / (1.0 - lam))


@dataclass
class Compliance:
    """Scalar RLS on y = c phi with forgetting (``regression="compliance"``, the paper's form)."""

    lam: float = 0.98
    p0: float = 1e3              # prior inverse information of c (1/N^2): data dominate after a few samples
    variance: str = "mean"       # VARIANCES: of the window's mean, or of one sample
    c: float = 0.0
    P: float = field(init=False)
    noise_var: float = 1e-10     # running estimate of the residual variance (m^2)
    updates: int = 0

    def __post_init__(self):
        self.P = self.p0

    def update(self, y: float, phi: float):
        denom = self.lam + phi * self.P * phi
        k = self.P * phi / denom
        r = y - self.c * phi
        self.c = max(0.0, self.c + k * r)
        self.P = (self.P - k * phi * self.P) / self.lam
        self.P = min(self.P, 10 * self.p0)
        self.noise_var = 0.95 * self.noise_var + 0.05 * r * r
        self.updates += 1

    @property
    def stiffness(self) -> float:
        return math.inf if self.c <= 1e-9 else 1.0 / self.c

    @property
    def compliance_variance(self) -> float:
        """Cov(c) = sigma^2 P (P is the RLS inverse information, sigma^2 the residual variance),
        times the samples averaged for ``variance="sample"``."""
        return max(self.noise_var, 1e-14) * self.P * _averaged(self.lam, self.updates, self.variance)

    @staticmethod
    def informative(y: float, phi: float, y_noise: float, f_noise: float) -> bool:
        """The excitation gate (both increments above their noise) and sign consistency: y = c
        phi with c >= 0 needs y phi > 0 (a force change against the motion is taken as chatter
        or coupling, not stiffness)."""
        return abs(y) > y_noise and abs(phi) > f_noise and y * phi > 0

    @property
    def stiffness_variance(self) -> float:
        """Delta method: var(K) = var(c) / c^4; inf while the estimate is rigid, nan before data."""
        if self.updates == 0:
            return math.nan
        if self.c <= 1e-9:
            return math.inf
        return self.compliance_variance / self.c ** 4


@dataclass
class Stiffness:
    """Scalar RLS on the force form phi = K y with forgetting (``regression="force"``).

    Rigid (``inf``) before its first update and while the fit's slope is not positive (data
    that contradict a spring are taken as the safe side); variance sigma^2 P (P the RLS inverse
    information of K, sigma^2 the running variance of the force residual, from a prior of the
    force noise), times the samples averaged for ``variance="sample"``."""

    lam: float = 0.98
    p0: float = 1e10             # prior inverse information of K ((N/m)^2 / N^2): a weak prior at K = 0
    variance: str = "mean"
    noise_var: float = 0.0025    # N^2
    k: float = 0.0
    P: float = field(init=False)
    updates: int = 0

    def __post_init__(self):
        self.P = self.p0

    def update(self, y: float, phi: float):
        g = self.P * y / (self.lam + y * self.P * y)
        r = phi - self.k * y
        self.k += g * r
        self.P = min((self.P - g * y * self.P) / self.lam, self.p0)
        self.noise_var = 0.95 * self.noise_var + 0.05 * r * r
        self.updates += 1

    @property
    def stiffness(self) -> float:
        return self.k if self.updates and self.k > 0 else math.inf

    @property
    def stiffness_variance(self) -> float:
        if self.updates == 0:
            return math.nan
        if not math.isfinite(self.stiffness):
            return math.inf
        return self.noise_var * self.P * _averaged(self.lam, self.updates, self.variance)

    @staticmethod
    def informative(y: float, phi: float, y_noise: float, f_noise: float) -> bool:
        """The excitation gate on the regressor alone: the force's noise, whatever its sign, is
        what the fit averages out (gating on it would select samples by their noise)."""
        return abs(y) > y_noise


def stiff_end(stiffness: float, variance: float, z: float) -> float:
    """The stiff end ``K + z sd(K)`` of an estimate's interval, which the controller's QP uses;
    ``inf`` (rigid) when the estimate is rigid or unknown or its variance is infinite or not a
    number."""
    if not (math.isfinite(stiffness) and stiffness > 0 and math.isfinite(variance)):
        return math.inf
    return stiffness + z * math.sqrt(max(variance, 0.0))


@dataclass(eq=False)  # a track is one contact's history: the same track, not equal fields (``free.remove``)
class Track:
    link: str
    object: str
    position: np.ndarray
    est: Compliance | Stiffness
    hist_q: list = field(default_factory=list)
    hist_f: list = field(default_factory=list)
    age: int = 0


class StiffnessEstimator:
    """Keeps one RLS per contact track; call :meth:`update` once per tick."""

    def __init__(self, *, interval=10, lam=0.98, p0=1e3, y_noise=1e-4, f_noise=0.05,
                 match_radius=0.05, regression="force", variance="sample"):
        """``p0``: the compliance form's prior (the force form has its own, ``Stiffness.p0``);
        ``regression``: ``REGRESSIONS``; ``variance``: ``VARIANCES`` (module docstring)."""
        if regression not in REGRESSIONS:
            raise ValueError(f"regression must be one of {REGRESSIONS}, got '{regression}'")
        if variance not in VARIANCES:
            raise ValueError(f"variance must be one of {VARIANCES}, got '{variance}'")
        self.interval, self.lam, self.p0 = int(interval), lam, p0
        self.y_noise, self.f_noise, self.match_radius = y_noise, f_noise, match_radius
        self.regression, self.variance = regression, variance
        self.tracks: list[Track] = []

    def _new_estimate(self):
        if self.regression == "force":
            return Stiffness(self.lam, variance=self.variance, noise_var=self.f_noise ** 2)
        return Compliance(self.lam, self.p0, self.variance)

    def _match(self, link, obj, pos, free):
        best, best_d = None, self.match_radius
        for t in free:
            if t.link != link or (t.object and obj and t.object != obj):
                continue
            d = float(np.linalg.norm(t.position - pos))
            if d <= best_d:
                best, best_d = t, d
        return best

    def _estimator_for(self, obj, live):
        if obj:
            for t in live:
                if t.object == obj:
                    return t.est
        return self._new_estimate()

    def update(self, q, contacts, Ju_of):
        """``contacts``: list of (link, object, position, force); ``Ju_of(i)`` -> reduced Jacobian
        row of contact i at q. Returns [(stiffness, variance)] in the order of ``contacts``."""
        q = np.asarray(q, float)
        free = list(self.tracks)
        new_tracks = []
        for i, (link, obj, pos, force) in enumerate(contacts):
            pos = np.asarray(pos, float)
            t = self._match(link, obj, pos, free)
            if t is None:
                t = Track(link, obj, pos, self._estimator_for(obj, new_tracks + free))
            else:
                free.remove(t)
            t.position = pos
            t.hist_q.append(q)
            t.hist_f.append(float(force))
            if len(t.hist_q) > self.interval:
                q0, f0 = t.hist_q.pop(0), t.hist_f.pop(0)
                y = float(Ju_of(i) @ (q - q0))
                phi = -(float(force) - f0)
                if t.est.informative(y, phi, self.y_noise, self.f_noise):
                    t.est.update(y, phi)
            t.age += 1
            new_tracks.append(t)
        self.tracks = new_tracks  # unmatched tracks ended: their contact disappeared (reset)
        return [(t.est.stiffness, t.est.stiffness_variance) for t in new_tracks]
