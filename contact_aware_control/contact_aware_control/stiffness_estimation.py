"""Online contact-stiffness identification (Li, Zamora, Zheng, Coros, "Embracing Safe Contacts
with Contact-aware Planning and Control"), ROS-free.

The paper's linear contact model ``f(k+1) - f(k) = -Kc Ju dq`` is estimated per contact from
increments over ``N = interval`` ticks (so that they rise above the force noise):

    phi = K y + e,    y = Ju (q(k) - q(k-N)),    phi = -(f(k) - f(k-N)).

The regressor ``y`` comes from the joint encoders and is precise; the noise is in the force.
Regressing the force on the displacement is therefore unbiased, while the compliance form
``y = c phi`` (noise in its regressor) is biased stiff by the errors in variables: on the demo's
bags the compliance form drifted to 20-60 kN/m against a truth of 500 N/m while the arm stood
still (force noise with no motion reads as "rigid").

The estimate of ``K`` is a scalar Kalman filter (not an RLS with a fixed forgetting factor):

* **Drift, not forgetting.** Between samples ``K`` is a random walk whose rate is relative to
  its value, ``P += (drift K)^2 dt``: the variance grows while the data carry no excitation
  instead of the gain winding up, and the estimate stays where the data left it. The stiff end
  of the interval (:func:`stiff_end`) is what the QP bounds, so an estimate that has not been
  confirmed for a while becomes cautious by itself.
* **Measurement noise** ``R = 2 f_noise^2 + (K y_noise)^2`` (the two force samples of an
  increment, and the displacement noise carried through ``K``), plus the model error learnt
  from the innovations (coupling through the band's tension, sliding).
* **Physical range.** ``K`` stays in ``[k_min, k_max]``; at ``k_max`` the contact is rigid
  (reported as ``inf``). The variance is bounded by the square of that range.
* **Start and reset.** A new contact starts rigid (``K = k_max``, the paper's initial
  ``Kc = +inf``) with the largest variance. Contacts are tracked per link and object (and by
  proximity when no object is named); a contact that moves to another link is a new track and
  starts again from rigid, as in Pang and Tedrake's contact estimator: a band's normal
  stiffness depends on how it wraps the link it touches.
* **Consistent samples only.** With ``K >= 0`` a sample needs ``y phi >= 0``; a force change
  against the motion is chatter or coupling (another link moved the band), not stiffness, and
  is skipped, as are samples without motion (``|y| <= y_noise``: no information on ``K``).

What the data allow: ``python -m contact_aware_bringup.estimation --oracle`` compares the
estimate with the simulator's true normal stiffness on recorded bags, next to a windowed least
squares with the best window in hindsight (README, "Stiffness estimation").
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np


@dataclass
class NormalStiffness:
    """Scalar Kalman filter on the normal stiffness ``K`` of one contact (module docstring)."""

    k_min: float = 10.0          # N/m, softest contact believed possible
    k_max: float = 1e5           # N/m, stiffer than this is rigid
    drift: float = 1.0           # 1/sqrt(s): relative random-walk rate of K
    y_noise: float = 1e-4        # m, noise of a displacement increment
    f_noise: float = 0.2         # N, noise of one force sample
    k: float = field(init=False)
    P: float = field(init=False)
    model_var: float = 0.0       # N^2, innovation variance the noise model does not explain
    updates: int = 0

    def __post_init__(self):
        self.P_max = (self.k_max - self.k_min) ** 2
        self.k, self.P = self.k_max, self.P_max

    def predict(self, dt: float):
        self.P = min(self.P + (self.drift * self.k) ** 2 * dt, self.P_max)

    def update(self, y: float, phi: float):
        R = 2.0 * self.f_noise ** 2 + (self.k * self.y_noise) ** 2 + self.model_var
        S = y * self.P * y + R
        r = phi - self.k * y
        K = self.P * y / S
        self.k = min(max(self.k + K * r, self.k_min), self.k_max)
        self.P = min(max((1.0 - K * y) * self.P, 1e-6), self.P_max)
        self.model_var = 0.98 * self.model_var + 0.02 * max(0.0, r * r - S + self.model_var)
        self.updates += 1

    @property
    def rigid(self) -> bool:
        return self.k >= self.k_max * (1.0 - 1e-9)

    @property
    def stiffness(self) -> float:
        return math.inf if self.rigid else self.k

    @property
    def stiffness_variance(self) -> float:
        return math.inf if self.rigid else self.P


def stiff_end(stiffness: float, variance: float, z: float) -> float:
    """The stiff end ``K + z sd(K)`` of an estimate's interval; ``inf`` (rigid) when the
    estimate is rigid or unknown or its variance is infinite or not a number."""
    if not (math.isfinite(stiffness) and stiffness > 0 and math.isfinite(variance)):
        return math.inf
    return stiffness + z * math.sqrt(max(variance, 0.0))


@dataclass
class Track:
    link: str
    object: str
    position: np.ndarray
    est: NormalStiffness
    hist_q: list = field(default_factory=list)
    hist_f: list = field(default_factory=list)
    age: int = 0


class StiffnessEstimator:
    """One :class:`NormalStiffness` per contact track; call :meth:`update` once per tick."""

    def __init__(self, *, interval=10, dt=1e-3, k_min=10.0, k_max=1e5, drift=1.0, y_noise=1e-4,
                 f_noise=0.2, match_radius=0.05):
        if int(interval) < 1 or not dt > 0 or not 0 < k_min < k_max or drift < 0 \
                or y_noise <= 0 or f_noise <= 0 or match_radius <= 0:
            raise ValueError("estimator: interval >= 1, dt > 0, 0 < k_min < k_max, drift >= 0, "
                             "noises > 0 and match_radius > 0 are required")
        self.interval, self.dt = int(interval), float(dt)
        self.kw = dict(k_min=k_min, k_max=k_max, drift=drift, y_noise=y_noise, f_noise=f_noise)
        self.y_noise, self.f_noise, self.match_radius = y_noise, f_noise, match_radius
        self.tracks: list[Track] = []

    def _match(self, link, obj, pos, free):
        best, best_d = None, math.inf if obj else self.match_radius
        for t in free:
            if t.link != link or t.object != obj:
                continue
            d = float(np.linalg.norm(t.position - pos))
            if d <= best_d:
                best, best_d = t, d
        return best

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
                t = Track(link, obj, pos, NormalStiffness(**self.kw))
            else:
                free.remove(t)
            t.position = pos
            t.est.predict(self.dt)
            t.hist_q.append(q)
            t.hist_f.append(float(force))
            if len(t.hist_q) > self.interval:
                q0, f0 = t.hist_q.pop(0), t.hist_f.pop(0)
                y = float(Ju_of(i) @ (q - q0))
                phi = -(float(force) - f0)
                if y * phi >= 0 and abs(y) > self.y_noise:
                    t.est.update(y, phi)
            t.age += 1
            new_tracks.append(t)
        self.tracks = new_tracks  # unmatched tracks ended: their contact disappeared (reset)
        return [(t.est.stiffness, t.est.stiffness_variance) for t in new_tracks]
