"""Contact localisation from joint torques and the scene model, ROS-free: how a Franka without
tactile skin knows where it touches (Li, Zamora, Zheng, Coros, "Embracing Safe Contacts with
Contact-aware Planning and Control": the controller's force bound needs, for every contact i, the
link l_i, the point p_i and the normal n_i of its reduced Jacobian ``Ju_i = n_i^T J(q, p_i)``,
and the normal force f_i).

1. **Candidates from the scene.** Every contact the world model allows at q:
   * the nominal cabinet's boxes, grown by their pose uncertainty: for each (link, box) pair
     whose closest surface point lies within ``candidate_distance`` of the box (signed distance
     of the robot's surface points, ``RobotSurface``, to the box), that point and the box's
     outward normal there;
   * each band's model (``contact_aware_common.band_model``: the shortest path from anchor to
     anchor over the robot's surface, paper Sec. IV) at q: one candidate per link with a point
     through the band's rest plane near the modelled path, with the model's contact normal.
     Which side of the arm the band slides to (the model's ABOVE or BELOW wrap), the geometry
     does not say, so both sides' candidates are offered while the robot is through the band,
     and the torques choose between them at every state. They are not locked to the side that
     first carried the force: replayed on the recorded torques of the torque-sensing trials,
     locking them named the right link less often (README, "Torque-only sensing").
   Candidates are refreshed every ``refresh_states`` states (0: by the caller, with
   ``candidates_at`` and ``use_candidates``, e.g. in a thread of its own); in between, their
   points move with their links (kept in link coordinates) and their Jacobians are taken at the
   current q.
2. **Forces from the torque residual.** With the bias removed, the normal forces of the
   candidates solve the regularised non-negative least squares

       min_f || Ju^T f - (tau_ext - b) ||^2 + rho ||f||^2   s.t.  f >= 0,

   by Lawson and Hanson's active set, started from the last state's support (``_nnls``; scipy's
   NNLS for a problem's first solve). A residual whose norm is below ``detection_torque`` is
   noise: no contact.
3. **A finger the torques cannot tell from the hand.** NNLS spreads a torque over every
   candidate that explains part of it. The hand and a finger are one rigid body behind the same
   joints, a few centimetres apart, so a band on the hand is also explained, almost as well, by
   a force on a finger, and a finger on a band at the restricted links' 2 N bound stops the arm
   (in the torque-sensing trials, 2-24 % of a run's states had such a spurious finger contact).
   So a reported band contact on a link outside the robot's ``band_contact_links`` is dropped
   when the other candidates explain the torque without it: NNLS again over the candidates that
   carry force and those on the same band (the hand may take the force over), kept if the
   torque left unexplained, ``sqrt(||r_pruned||^2 - ||r_full||^2)`` over all such drops, stays
   below ``prune_torque``. A drop moves force onto the other candidates, so the reported ones
   are taken again after every drop (each tried once); taken once, the force of a dropped
   finger went onto the other finger and stayed there. The planner keeps those links off the
   bands, so where the torques cannot tell, the hand is the likelier. A finger contact that only
   a finger explains stays.
   The candidates with a force above ``force_threshold`` are the localised contacts.
   **Or a contact particle filter** (``particle_filter``, off by default:
   ``contact_particle_filter``): the filter's particles are contact sets of at most a few
   candidates, weighted over successive states by how well their NNLS explains the torque with
   a cost per contact (higher for such a finger); the most likely set's forces are published.
   With ``candidate_points`` > 1 each (link, object) offers that many surface points (the
   nearest, then spread over the part of the link near the object), over which the particles
   move. It replaces step 2's full NNLS and step 3.
4. **Bias.** ``b`` is the mean of the first ``tare_states`` torques (the robot at rest, nothing
   within reach: a tare as on the robot), then tracked while no candidate exists (the arm in
   free space) by a first-order filter of time constant ``bias_time_constant``.
5. **The name of a finger's band contact** (``merge_rigid_links``, off by default). With it, a
   band contact that stays on a finger after step 3 is published on the link of
   ``band_contact_links`` it moves rigidly with (``_rigid_band_links``: the same parent joint,
   the hand), at the finger's point, with its force. The point and the force are what the
   torques tell; the name only sets the controller's bound (f_max, not
   ``restricted_link_force``), and from torques it is a guess (the planner keeps the fingers off
   the bands, so the hand is the likelier). It is off because, in the torque-sensing trials,
   the finger's 2 N bound was what stopped the arm where the localiser had spread a real force
   over the wrong links: without it such runs went on and broke f_max (README, "Torque-only
   sensing").

What this does not do: a contact on a surface the scene does not model (an unexpected object)
has no candidate; its torque is left in the residual (``residual_norm``) and mis-assigned to
candidates that can explain part of it. A cabinet off by more than ``candidate_distance`` is not
found. Where geometry alone is ambiguous (two candidates with near-parallel ``Ju`` rows), NNLS
spreads the force over both; the particle filter keeps both hypotheses and picks the likelier
over time, but where the torques of the hypotheses agree within the model's error, it too picks
wrong (README, "Torque-only sensing").
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg.lapack import dposv
from scipy.optimize import nnls

from contact_aware_common.band_model import ABOVE, BELOW, BandModel
from contact_aware_common.config import RobotConfig, SceneConfig
from contact_aware_common.robot_model import RobotModel
from contact_aware_common.robot_surface import RobotSurface

from .contact_particle_filter import ContactParticleFilter


SUPPORT_TOLERANCE = 1e-9  # N: a column whose force would come out below this is not missing
SUPPORTS_KEPT = 4096  # warm starts remembered (problems: the full set, the pruned ones, the filter's sets)
WARM_STEPS = 6  # Cholesky solves of the warm-started active set before scipy's NNLS takes over


@dataclass
class Candidate:
    link: str
    object: str
    local: np.ndarray    # point in the link's frame
    normal: np.ndarray   # unit, world: the direction of the force on the robot
    side: int = 0        # band candidates: the band model's side (ABOVE or BELOW)
    slot: int = 0        # which of the (link, object)'s ``candidate_points`` points: 0 the nearest
    directions: np.ndarray | None = None  # the cone around the normal (``_cone``), set at refresh


@dataclass(frozen=True)
class _Stacked:
    """A candidate set as arrays (``ContactLocalizer._stacked``): its links, their frames, each
    candidate's link index, link-frame point, object and whether it is ``unlikely`` (a link
    outside ``band_contact_links`` on a band, step 3); the cone directions of all candidates
    stacked, the candidate of each direction, and each candidate's first direction (``bounds``)."""
    candidates: list
    links: list
    frames: list
    link_of: np.ndarray
    local: np.ndarray
    directions: np.ndarray
    row_of: np.ndarray
    bounds: np.ndarray
    objects: list
    unlikely: np.ndarray  # bool, per candidate
    candidate_keys: list  # (link, object, side, slot) of each candidate: the same across refreshes
    column_ids: np.ndarray  # of each column's (link, object, side, slot, direction): the same across refreshes
    likely_columns: dict    # object -> mask of the columns of its likely candidates


@dataclass
class LocalizedContact:
    link: str
    object: str
    position: np.ndarray  # world (base frame)
    normal: np.ndarray
    force: float          # N, >= force_threshold


def box_signed_distance(points_box: np.ndarray, half: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Signed distance (m, < 0 inside) of points (box frame) to a box of half extents ``half``,
    and the outward unit normal of the box at each point's closest feature (box frame)."""
    d = np.abs(points_box) - half                    # per axis, > 0 outside the slab
    out = np.maximum(d, 0.0)
    dist_out = np.linalg.norm(out, axis=1)
    outside = dist_out > 0
    sd = np.where(outside, dist_out, d.max(axis=1))  # inside: minus the depth to the nearest face
    n = np.zeros_like(d)
    n[outside] = out[outside] / dist_out[outside, None]
    face = np.argmax(d, axis=1)
    inside = np.nonzero(~outside)[0]
    n[inside, face[inside]] = 1.0
    return sd, n * np.where(points_box >= 0, 1.0, -1.0)


class ContactLocalizer:
    def __init__(self, robot: RobotConfig, scene: SceneConfig, model: RobotModel | None = None, *,
                 candidate_distance=0.04, refresh_states=10, force_threshold=1.0, detection_torque=0.5,
                 regularization=1e-3, tare_states=300, bias_time_constant=5.0, period=1e-3,
                 cone_angle=0.5, prune_torque=0.5, merge_rigid_links=False, particle_filter=None,
                 candidate_points=1):
        self.robot, self.scene = robot, scene
        self.model = model or RobotModel(robot)
        self.surface = RobotSurface(robot, self.model)
        self.candidate_distance = float(candidate_distance)
        self.candidate_points = int(candidate_points)
        if self.candidate_points < 1:
            raise ValueError(f"candidate_points must be >= 1, got {candidate_points}")
        self.refresh_states = int(refresh_states)
        self.force_threshold = float(force_threshold)
        self.detection_torque = float(detection_torque)
        self.rho = float(regularization)
        if not self.rho > 0:
            raise ValueError(f"regularization must be > 0, got {regularization}")
        self._rho_eye = self.rho * np.eye(robot.n)
        self.cone_angle = float(cone_angle)
        self.prune_torque = float(prune_torque)
        self.band_links = set(robot.band_contact_links)
        self.reported_link = self._rigid_band_links() if merge_rigid_links else {}
        # step 3 by a particle filter (a dict of ContactParticleFilter's options), or None: pruning
        self.filter = None if particle_filter is None else ContactParticleFilter(**dict(particle_filter))
        self.tare_states = int(tare_states)
        self.bias_gain = min(1.0, float(period) / float(bias_time_constant))
        T = scene.cabinet_transform(with_error=False)  # the nominal cabinet: the real pose is unknown
        self.boxes = [(f"cabinet/{b.name}", T[:3, :3], T[:3, :3] @ b.pos + T[:3, 3], 0.5 * np.asarray(b.size, float))
                      for b in scene.boxes]
        self.bands = []
        for b in scene.bands:
            b0, b1 = scene.band_anchors(b, with_error=False)
            bm = BandModel(b0, b1, b.max_length, b.radius)
            robot_side = float(np.sign(bm.crossing_side(np.zeros((1, 3)))[0]) or -1.0)
            self.bands.append((b.name, bm, robot_side))
        self.band_names = {name for name, _, _ in self.bands}
        self.bias = np.zeros(robot.n)
        self._tare_sum, self._tare_count = np.zeros(robot.n), 0
        self.candidates: list[Candidate] = []
        self._stack: _Stacked | None = None
        self._support: dict = {}  # NNLS problem -> the column ids of its last solution's support
        self._column_id: dict = {}  # (link, object, side, slot, direction) -> its column id
        self._in_support = np.zeros(0, bool)  # scratch: a support's ids as a mask (``_support_mask``)
        self._states = 0
        self.refreshes = 0
        self.residual_norm = 0.0

    def _rigid_band_links(self) -> dict[str, str]:
        """Step 5: each link outside ``band_contact_links`` that moves rigidly with links inside
        it (the same parent joint in the robot description: the fingers, with link 7 and the
        hand behind joint 7) -> the nearest of those (its frame's origin nearest in the joint's
        frame: the hand)."""
        frames = [f for f in self.model.model.frames if f.name in self.model.body_frames]
        out = {}
        for f in frames:
            if f.name in self.band_links:
                continue
            mates = [g for g in frames if g.name in self.band_links and g.parentJoint == f.parentJoint]
            if mates:
                out[f.name] = min(mates, key=lambda g: np.linalg.norm(g.placement.translation - f.placement.translation)).name
        return out

    # ---------------------------------------------------------------- bias
    @property
    def tared(self) -> bool:
        return self._tare_count >= self.tare_states

    def _track_bias(self, tau, near_something: bool):
        if not self.tared:
            self._tare_sum += tau
            self._tare_count += 1
            self.bias = self._tare_sum / self._tare_count
        elif not near_something:
            self.bias += self.bias_gain * (tau - self.bias)

    # ---------------------------------------------------------------- candidates
    def _cabinet_candidates(self, P, S: RobotSurface) -> list[Candidate]:
        out = []
        L = S.point_link
        for name, R, c, half in self.boxes:
            sd, n_box = box_signed_distance((P - c) @ R, half)
            near = np.nonzero(sd < self.candidate_distance)[0]
            if near.size == 0:
                continue
            for li in np.unique(L[near]):
                on = near[L[near] == li]
                link = S.link_names[li]
                for j, k in enumerate(self._spread(P, on, sd[on])):
                    out.append(Candidate(link, name, S.to_local(link, P[k]), R @ n_box[k], slot=j))
        return out

    def _spread(self, P, on, dist) -> list[int]:
        """Up to ``candidate_points`` of the surface points ``on`` (indices into P): the nearest
        to the object (smallest ``dist``), then each next the farthest from those taken (farthest
        point sampling), so that the points cover the part of the link the object may touch."""
        take = [int(on[np.argmin(dist)])]
        if self.candidate_points > 1 and on.size > 1:
            gap = np.linalg.norm(P[on] - P[take[0]], axis=1)
            while len(take) < min(self.candidate_points, on.size):
                i = int(np.argmax(gap))
                if gap[i] <= 0.0:
                    break
                take.append(int(on[i]))
                gap = np.minimum(gap, np.linalg.norm(P[on] - P[on[i]], axis=1))
        return take

    def _band_candidates(self, P, S: RobotSurface) -> list[Candidate]:
        out = []
        for name, bm, robot_side in self.bands:
            cross = bm.crossing_side(P) * robot_side
            rel = P - bm.b0
            s = rel @ bm.e_s
            through = (cross < 0) & (s > 0) & (s < bm.L0)
            if not np.any(through):
                continue
            for side in (ABOVE, BELOW):  # which way the band slides is not in the geometry
                st = bm.evaluate(P, S.point_link, S.link_names, side, robot_side=robot_side)
                for c in self._near_path(name, st.path, P, through, S):
                    c.side = side
                    out.append(c)
        return out

    def _near_path(self, name, path, P, through, S: RobotSurface) -> list[Candidate]:
        """One candidate per link that has a point through the band's rest plane within
        ``candidate_distance`` of the modelled band (the path from anchor to anchor): the real
        band lies within the cabinet's pose error of the model, so the links near the model's
        path are those it may touch. The normal is the model's contact normal at the path's
        nearest wrap point k, ``(u_prev + u_next) / |u_prev + u_next|`` with u the unit vectors
        from k to its neighbours (the direction the band pulls the robot, paper Sec. IV). A
        straight band (no wrap point) gives none."""
        if len(path) < 3:
            return []
        V = path[1:-1]
        u0, u1 = path[:-2] - V, path[2:] - V
        nv = u0 / np.linalg.norm(u0, axis=1, keepdims=True) + u1 / np.linalg.norm(u1, axis=1, keepdims=True)
        nv /= np.maximum(np.linalg.norm(nv, axis=1, keepdims=True), 1e-12)
        a, ab = path[:-1], np.diff(path, axis=0)                    # segments (S x 3)
        idx = np.nonzero(through)[0]
        X = P[idx]
        t = np.clip(np.einsum("nsk,sk->ns", X[:, None, :] - a[None], ab) / np.einsum("sk,sk->s", ab, ab), 0, 1)
        dmin = np.linalg.norm(X[:, None, :] - (a[None] + t[..., None] * ab[None]), axis=2).min(axis=1)
        L = S.point_link[idx]
        out = []
        for li in np.unique(L[dmin < self.candidate_distance]):
            on = np.nonzero((L == li) & (dmin < self.candidate_distance))[0]
            link = S.link_names[li]
            for j, k in enumerate(self._spread(X, on, dmin[on])):
                n = nv[np.argmin(np.linalg.norm(V - X[k], axis=1))]
                out.append(Candidate(link, name, S.to_local(link, X[k]), n.copy(), slot=j))
        return out

    def candidates_at(self, q, surface: RobotSurface | None = None) -> list[Candidate]:
        """The candidates at q, computed with ``surface`` (its own kinematics: another thread
        may compute them while ``update`` runs; default: the localiser's own)."""
        S = surface or self.surface
        P = S.points(q)
        out = self._cabinet_candidates(P, S) + self._band_candidates(P, S)
        for c in out:
            c.directions = _cone(c.normal, self.cone_angle)
        return out

    def use_candidates(self, candidates: list[Candidate]):
        """Swap in a candidate set (``candidates_at``)."""
        self.refreshes += 1
        self.candidates = candidates

    def refresh_candidates(self, q):
        self.use_candidates(self.candidates_at(q))

    # ---------------------------------------------------------------- one state
    def update(self, q, tau_ext) -> list[LocalizedContact]:
        """The contacts at joint state q (rad) with external torques ``tau_ext`` (N m, as the
        driver reports them, bias included). Before the tare is complete: none."""
        q, tau = np.asarray(q, float), np.asarray(tau_ext, float)
        if q.shape != (self.robot.n,) or tau.shape != (self.robot.n,):
            raise ValueError(f"q and tau_ext must have {self.robot.n} entries")
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(tau))):
            raise ValueError("non-finite joint state or torque")
        if self.refresh_states > 0 and self._states % self.refresh_states == 0:
            self.refresh_candidates(q)
        else:  # between refreshes, or refreshed by the caller (refresh_states 0)
            self.model.update(q)
        self._states += 1
        cands = self.candidates  # one set for this state (another thread may swap in the next)
        self._track_bias(tau, bool(cands))
        r = tau - self.bias
        self.residual_norm = float(np.linalg.norm(r))
        if not self.tared or not cands or self.residual_norm < self.detection_torque:
            return []
        S = self._stacked(cands)
        P, A = self._columns(S)                                               # m x 3, n x (5 m)
        if self.filter is not None:
            f = self.filter.step(A, r, S.candidate_keys, S.bounds, S.objects, S.unlikely,
                                 lambda cols, name: self._nnls(A[:, cols], r, S.column_ids[cols], name))
        else:
            f = self._prune(A, r, self._nnls(A, r, S.column_ids), S)
        self.residual_norm = float(np.linalg.norm(A @ f - r))
        F = np.add.reduceat(f[:, None] * S.directions, S.bounds[:-1], axis=0)  # the resultant on each link
        norms = np.linalg.norm(F, axis=1)
        out = [LocalizedContact(self.reported_link.get(c.link, c.link) if S.unlikely[i] else c.link,
                                c.object, P[i], F[i] / norms[i], float(norms[i]))
               for i, c in enumerate(cands) if norms[i] >= self.force_threshold]
        return out

    def _stacked(self, cands: list[Candidate]) -> "_Stacked":
        """The candidate set's arrays, built once per set (the set changes only at a refresh,
        ``use_candidates``)."""
        if self._stack is None or self._stack.candidates is not cands:
            links = list(dict.fromkeys(c.link for c in cands))
            sizes = [len(c.directions) for c in cands]
            keys = [(c.link, c.object, c.side, c.slot) for c in cands]
            row_of = np.repeat(np.arange(len(cands)), sizes)
            objects = [c.object for c in cands]
            unlikely = np.array([c.object in self.band_names and c.link not in self.band_links for c in cands], bool)
            likely = ~unlikely[row_of]
            on = np.array(objects, object)[row_of]
            self._stack = _Stacked(
                cands, links, [self.model.frame_id(l) for l in links],
                np.array([links.index(c.link) for c in cands]), np.array([c.local for c in cands], float),
                np.vstack([c.directions for c in cands]), row_of, np.cumsum([0] + sizes), objects, unlikely,
                keys, self._ids([k + (j,) for k, n in zip(keys, sizes) for j in range(n)]),
                {o: likely & (on == o) for o in set(objects)})
        return self._stack

    def _ids(self, column_keys) -> np.ndarray:
        """The columns' ids (a new key gets the next id): the warm starts of ``_nnls`` are kept
        as ids, the same for a column across refreshes."""
        ids = np.array([self._column_id.setdefault(k, len(self._column_id)) for k in column_keys], int)
        if len(self._column_id) > self._in_support.size:
            self._in_support = np.zeros(2 * len(self._column_id), bool)
        return ids

    def _support_mask(self, problem, ids) -> np.ndarray | None:
        """Which of the columns ``ids`` carried force in the last solution of ``problem`` (None:
        not solved yet)."""
        last = self._support.get(problem)
        if last is None:
            return None
        self._in_support[last] = True
        mask = self._in_support[ids]
        self._in_support[last] = False
        return mask

    def _columns(self, S: "_Stacked") -> tuple[np.ndarray, np.ndarray]:
        """The candidates' world points ``p = R_l p_local + o_l`` (m x 3) and the columns of
        ``Ju^T`` (n x 5m): for each direction d of a candidate on link l, ``d^T J(q, p) = d^T J_v
        + ((p - o_l) x d)^T J_w`` against the link frame's world-aligned Jacobian (``RobotModel``),
        every column from one product (the model at q: ``update``)."""
        poses = [self.model.frame_pose(fid) for fid in S.frames]
        R = np.array([M.rotation for M in poses])
        o = np.array([M.translation for M in poses])
        J = np.array([self.model.frame_jacobian(l)[0] for l in S.links])     # L x 6 x n
        P = np.einsum("mij,mj->mi", R[S.link_of], S.local) + o[S.link_of]
        rows = S.link_of[S.row_of]
        a, d = (P[S.row_of] - o[rows]).T, S.directions.T
        wrench = np.vstack([d, a[1] * d[2] - a[2] * d[1], a[2] * d[0] - a[0] * d[2], a[0] * d[1] - a[1] * d[0]])
        return P, np.einsum("ar,rab->br", wrench, J[rows])  # (np.cross costs more than the arithmetic)

    def _nnls(self, A, r, ids=None, problem=None) -> np.ndarray:
        """min ||A f - r||^2 + rho ||f||^2 over f >= 0 (step 2), for the columns ``ids`` (``_ids``).

        The problem is strictly convex (rho > 0), so its solution is unique, and from one state
        to the next its support (the columns with f > 0) mostly stays or changes by a column. So
        the active set starts from the support of the last solution of the same ``problem``
        (``_active_set``: a 7 x 7 Cholesky per step). scipy's NNLS (Lawson-Hanson on the system
        stacked with ``sqrt(rho) I``) solves a problem the first time, and whenever the warm
        start needs more than ``WARM_STEPS`` steps: it starts from an empty support each call,
        which costs 100-350 us on these problems (20-40 columns) against the state's 1 ms."""
        f = None
        guess = self._support_mask(problem, ids) if ids is not None else None
        if guess is not None:
            f = self._active_set(A, r, guess)
        if f is None:
            m = A.shape[1]
            f = nnls(np.vstack([A, np.sqrt(self.rho) * np.eye(m)]), np.concatenate([r, np.zeros(m)]))[0]
        if ids is not None:
            if len(self._support) > SUPPORTS_KEPT:  # the particle filter's sets come and go
                self._support.clear()
            self._support[problem] = ids[f > 0]
        return f

    def _optimum_on(self, A, r, P) -> np.ndarray | None:
        """``g = A^T y`` with ``y = (A_P A_P^T + rho I)^-1 r`` (n x n, whatever the number of
        columns): the optimum with the columns outside the mask P held at zero is
        ``f_P = (A_P^T A_P + rho I)^-1 A_P^T r = A_P^T y = g_P``, its residual ``r - A f = rho y``,
        so for a column j outside P, ``g_j = A_j^T (r - A f) / rho`` is the cost's descent rate
        along it. None if the Cholesky fails (LAPACK's dposv)."""
        AP = A[:, P]
        y, info = dposv(AP @ AP.T + self._rho_eye, r)[1:]
        return None if info != 0 else A.T @ y

    def _active_set(self, A, r, P) -> np.ndarray | None:
        """Lawson and Hanson's active-set NNLS started from the support guess P (a mask), or
        None after ``WARM_STEPS`` steps. The guess's columns whose optimum on the guess is not
        positive are dropped until it is (a feasible start, f_P > 0, f = 0 elsewhere). Then,
        while a column outside P has ``g_j > SUPPORT_TOLERANCE`` (the KKT conditions fail), the
        largest enters, and each step towards the optimum on the new P stops where a force
        reaches zero, whose column leaves (the inner loop). Where the guess is the solution's
        support, that is one Cholesky and the KKT check."""
        P = P.copy()
        steps = 0
        while True:
            g = self._optimum_on(A, r, P)
            steps += 1
            if g is None or steps > WARM_STEPS:
                return None
            low = P & (g <= 0.0)
            if not low.any():
                break
            P &= ~low
        f = np.where(P, g, 0.0)
        while True:
            outside = np.where(P, -np.inf, g)
            j = int(np.argmax(outside))
            if outside[j] <= SUPPORT_TOLERANCE:
                return f
            P[j] = True
            while True:  # towards the optimum on P, as far as every force stays >= 0
                g = self._optimum_on(A, r, P)
                steps += 1
                if g is None or steps > WARM_STEPS:
                    return None
                z = np.where(P, g, 0.0)
                low = P & (z <= 0.0)
                if not low.any():
                    f = z
                    break
                idx = np.nonzero(low)[0]
                ratio = f[idx] / (f[idx] - z[idx])
                k = int(np.argmin(ratio))
                f = f + ratio[k] * (z - f)
                f[idx[k]] = 0.0
                P &= f > 0.0

    def _prune(self, A, r, f, S: "_Stacked") -> np.ndarray:
        """Step 3: each reported ``unlikely`` candidate (columns ``bounds[g]:bounds[g+1]`` of A),
        the weakest first, is dropped if NNLS over the other columns that carry force and the
        likely candidates on its object explains the torque within ``prune_torque`` of the
        full fit. A drop moves force onto the remaining columns, which may raise another unlikely
        candidate (the other finger) above ``force_threshold``: the reported ones are taken
        again after every drop, each candidate tried once."""
        if self.prune_torque <= 0:
            return f
        bounds = S.bounds
        budget = float(np.sum((A @ f - r) ** 2)) + self.prune_torque ** 2
        untried = S.unlikely.copy()
        while True:
            force = np.add.reduceat(f, bounds[:-1])  # unit directions: >= the resultant
            suspect = untried & (force >= self.force_threshold)
            if not suspect.any():
                return f
            g = int(np.argmin(np.where(suspect, force, np.inf)))  # the weakest (the first of equals)
            untried[g] = False
            use = (f > 0) | S.likely_columns[S.objects[g]]
            use[bounds[g]:bounds[g + 1]] = False
            cols = np.nonzero(use)[0]
            fg = (self._nnls(A[:, cols], r, S.column_ids[cols], S.candidate_keys[g])
                  if cols.size else np.zeros(0))
            if float(np.sum((A[:, cols] @ fg - r) ** 2)) < budget:
                f = np.zeros_like(f)
                f[cols] = fg


def _cone(n, angle) -> np.ndarray:
    """The model normal and four directions tilted from it by ``angle`` (rad): NNLS over them
    finds the force in the cone around the model normal, so a normal that the model gets wrong
    by less than ``angle`` (a band displaced by the cabinet's pose error) is still explained."""
    if angle <= 0:
        return n[None, :]
    a = np.cross(n, [1.0, 0.0, 0.0] if abs(n[0]) < 0.9 else [0.0, 1.0, 0.0])
    a /= np.linalg.norm(a)
    b = np.cross(n, a)
    c, s = np.cos(angle), np.sin(angle)
    return np.array([n, c * n + s * a, c * n - s * a, c * n + s * b, c * n - s * b])
