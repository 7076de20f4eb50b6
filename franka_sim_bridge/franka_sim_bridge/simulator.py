"""ROS-free Franka simulator core: MuJoCo physics at 1 kHz with the joint impedance law.

``FrankaSim`` owns a compiled :class:`SceneModel` and a ``MjData``. It

* applies the last valid joint position command ``q_cmd`` through the impedance law
  ``tau = clip(Kq (q_cmd - q) - Dq dq + g(q), -tau_max, tau_max)`` (see ``scene_builder``);
* validates commands (length, finite, inside the joint limits) and keeps the last valid one;
* reports the measured state the way franka_ros2 does: ``q``, ``dq``, measured joint torques
  ``tau_J``, the external torque estimate ``tau_ext`` (constraint forces on the arm joints,
  i.e. contacts and joint limits, plus a configurable bias and Gaussian noise), the external
  wrench in the base frame ``pinv(J_ee^T) tau_ext`` and the end-effector pose;
* reports ground-truth contacts, one per (robot link, object) pair: the MuJoCo contact forces
  (normal and friction) between a link and a band or cabinet part summed into one force, its
  magnitude and direction (force on the robot) and the force-weighted contact point on the
  robot surface.

Physics runs in ``substeps`` steps per control period (``stable_substeps``: enough for the
stiffest band's highest mode), and what the robot reports of one control period is its mean
over the substeps, as a skin or a filtered torque sensor would report it: the contact forces
and the external torques. A single MuJoCo step of a stiff band can carry an impulse of hundreds
of newtons that the next step takes back; the mean over the period is the band's tension.

An instability (MuJoCo's "Nan, Inf or huge value in QACC" or a velocity above ``max_speed``)
is a **fault**: like a robot's reflex, the simulator restores the last good state of the
period, stops the arm (zero velocity), stops the physics, ignores further commands and keeps
``fault`` (which body went unstable). Nothing non-finite is reported. ``reflex_stop`` stops
the arm the same way for a reason the caller gives (the node's communication reflex).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from contact_aware_common.config import RobotConfig, SceneConfig
from contact_aware_common.scene_builder import SceneModel, build_scene


_BADQACC = int(mujoco.mjtWarning.mjWARN_BADQACC)  # the index of MuJoCo's bad-acceleration warning
MAX_SPEED = 50.0  # rad/s or m/s on any dof: far beyond a Franka and a band; a blown-up simulation


def stable_substeps(scene: SceneConfig | None, control_period: float, minimum: int = 4) -> int:
    """Physics steps per control period that keep every band's edge chain stable.

    A band of ``s`` segments, axial stiffness ``k`` and mass ``m`` is a chain of vertex masses
    ``m_v = m / (s + 1)`` joined by springs ``k_e = s k``; its highest mode has
    ``omega = 2 sqrt(k_e / m_v)``. MuJoCo integrates the flex's elasticity explicitly, which is
    stable for ``omega h < 2``; ``omega h <= 1`` leaves a margin (measured: a 5000 N/m band of the
    stowing scene is unstable at h = 0.5 ms, omega h = 3.7, and stable at h = 0.2 ms). At least
    ``minimum`` substeps, so that impacts and contact onsets are resolved within a period."""
    omega = 0.0
    for b in (scene.bands if scene else []):
        omega = max(omega, 2.0 * math.sqrt(b.segments * b.stiffness * (b.segments + 1) / b.mass))
    return max(minimum, int(math.ceil(control_period * omega)))


def _polyline_length(v) -> float:
    return float(np.sum(np.linalg.norm(np.diff(v, axis=0), axis=1)))


class CommandError(ValueError):
    """A joint position command was rejected; the previous valid command is kept."""


@dataclass
class SimContact:
    link: str
    object: str
    position: np.ndarray  # on the robot surface, world (= base) frame
    normal: np.ndarray    # unit, direction of the force on the robot
    force: float          # N, >= 0
    stiffness: float = float("inf")  # N/m along the normal: inf for the cabinet, see band_stiffness


class FrankaSim:
    def __init__(self, robot: RobotConfig, scene: SceneConfig | None, *, apply_pose_error=True,
                 timestep=0.001, substeps=0, torque_bias=None, torque_noise_std=None,
                 torque_filter_cutoff=None, seed=0, q_init=None, max_speed=MAX_SPEED):
        """``timestep``: the control period (one ``step``); ``substeps``: physics steps per
        period, 0 = ``stable_substeps`` of the scene. The external torques' bias (N m, per
        joint), noise (N m, a scalar or per joint) and filter cutoff (Hz, 0: none) default to the
        robot file's ``external_torque_sensor`` (None); zeros give the ideal sensor."""
        self.robot = robot
        self.scene = scene
        self.control_period = float(timestep)
        self.substeps = int(substeps) if substeps else stable_substeps(scene, self.control_period)
        if self.substeps < 1:
            raise ValueError(f"substeps must be >= 1, got {substeps}")
        self.max_speed = float(max_speed)
        self.sm: SceneModel = build_scene(robot, scene, apply_pose_error=apply_pose_error,
                                          timestep=self.control_period / self.substeps)
        self.model = self.sm.model
        self.data = mujoco.MjData(self.model)
        self.n = robot.n
        zeros = np.zeros(self.n)
        self.torque_bias = np.asarray(robot.torque_bias if torque_bias is None and robot.torque_bias is not None
                                      else zeros if torque_bias is None else torque_bias, float)
        if self.torque_bias.shape != (self.n,):
            raise ValueError(f"torque_bias must have {self.n} entries")
        noise = robot.torque_noise_std if torque_noise_std is None else torque_noise_std
        self.torque_noise_std = np.broadcast_to(np.asarray(zeros if noise is None else noise, float), (self.n,)).copy()
        if np.any(self.torque_noise_std < 0):
            raise ValueError("torque_noise_std must be >= 0")
        self._noisy = bool(np.any(self.torque_noise_std > 0))
        cutoff = robot.torque_filter_cutoff if torque_filter_cutoff is None else float(torque_filter_cutoff)
        if cutoff < 0:
            raise ValueError("torque_filter_cutoff must be >= 0")
        self.torque_filter_cutoff = cutoff
        # first-order low-pass per control period: y += a (x - y), a = 1 - exp(-2 pi fc dt)
        self._tau_alpha = 1.0 - np.exp(-2 * np.pi * cutoff * self.control_period) if cutoff > 0 else 1.0
        self.rng = np.random.default_rng(seed)
        self.rejected_commands = 0
        self.accepted_commands = 0
        self.unstable_steps = 0
        self._jac = np.zeros((6, self.model.nv))
        self._bands = {b.name: b for b in (scene.bands if scene else [])}
        self._cforce = np.zeros(6)
        self.fault: str | None = None
        self.reset(robot.home if q_init is None else q_init)

    # ------------------------------------------------------------------ state
    def reset(self, q):
        q = self._check(q)
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[self.sm.qpos_adr] = q
        self.data.ctrl[:] = q
        self.q_cmd = q.copy()
        mujoco.mj_forward(self.model, self.data)
        self.fault = None
        self._contacts = self._contact_sums()  # the state's own contacts
        self._tau_ext = self.data.qfrc_constraint[self.sm.dof_adr].copy()
        self._tau_filtered = self._tau_ext.copy()

    @property
    def time(self) -> float:
        return float(self.data.time)

    @property
    def q(self) -> np.ndarray:
        return self.data.qpos[self.sm.qpos_adr].copy()

    @property
    def dq(self) -> np.ndarray:
        return self.data.qvel[self.sm.dof_adr].copy()

    @property
    def tau_measured(self) -> np.ndarray:
        """Measured joint torque tau_J: the drives' total torque (impedance + gravity)."""
        return self.data.qfrc_actuator[self.sm.dof_adr].copy()

    @property
    def tau_ext_true(self) -> np.ndarray:
        """External torque on the arm joints, contact and joint-limit constraint forces: the
        mean over the last control period's substeps."""
        return self._tau_ext.copy()

    def external_torques(self) -> np.ndarray:
        """tau_ext_hat_filtered as a Franka reports it: bias + lowpass(truth + noise), the noise
        drawn and the filter stepped once per control period."""
        return self._tau_filtered + self.torque_bias

    def ee_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """End-effector position and quaternion (x, y, z, w) in the base frame."""
        s = self.sm.ee_site
        R = self.data.site_xmat[s]
        qwxyz = np.zeros(4)
        mujoco.mju_mat2Quat(qwxyz, R)
        return self.data.site_xpos[s].copy(), np.array([qwxyz[1], qwxyz[2], qwxyz[3], qwxyz[0]])

    def ee_jacobian(self) -> np.ndarray:
        """6 x n Jacobian (linear; angular) of the end-effector site, base frame."""
        mujoco.mj_jacSite(self.model, self.data, self._jac[:3], self._jac[3:], self.sm.ee_site)
        return self._jac[:, self.sm.dof_adr].copy()

    def external_wrench(self, tau_ext=None) -> np.ndarray:
        """[force; torque] at the end effector in the base frame: pinv(J^T) tau_ext."""
        tau = self.external_torques() if tau_ext is None else tau_ext
        J = self.ee_jacobian()
        return np.linalg.lstsq(J.T, tau, rcond=1e-6)[0]

    # ------------------------------------------------------------------ command
    def _check(self, q) -> np.ndarray:
        try:
            q = np.asarray(q, dtype=float).reshape(-1)
        except (TypeError, ValueError) as e:
            raise CommandError(f"command is not a numeric vector: {e}") from e
        if q.shape != (self.n,):
            raise CommandError(f"command has {q.size} values, expected {self.n}")
        if not np.all(np.isfinite(q)):
            raise CommandError("command contains NaN or inf")
        out = np.nonzero((q < self.robot.q_min) | (q > self.robot.q_max))[0]
        if out.size:
            i = out[0]
            raise CommandError(
                f"command for {self.robot.joint_names[i]} = {q[i]:.4f} rad is outside "
                f"[{self.robot.q_min[i]:.4f}, {self.robot.q_max[i]:.4f}]")
        return q

    def validate_command(self, q_cmd) -> np.ndarray:
        """The command as a checked array; raises CommandError and counts the rejection."""
        try:
            return self._check(q_cmd)
        except CommandError:
            self.rejected_commands += 1
            raise

    def apply_command(self, q: np.ndarray):
        """Set a target that ``validate_command`` returned (ignored, and counted as rejected,
        once a fault stopped the arm)."""
        if self.fault:
            self.rejected_commands += 1
            return
        self.q_cmd = q
        self.data.ctrl[:] = q
        self.accepted_commands += 1

    def set_command(self, q_cmd):
        """Set the joint position target. Raises CommandError (and keeps the last valid one)."""
        self.apply_command(self.validate_command(q_cmd))

    # ------------------------------------------------------------------ physics
    def step(self, n: int = 1):
        """``n`` control periods, each of ``substeps`` physics steps; the reported contacts and
        external torques are the means over the last period."""
        m, d = self.model, self.data
        for _ in range(n):
            if self.fault:
                d.time += self.control_period  # the arm is stopped; time goes on
                continue
            good = (d.qpos.copy(), d.qvel.copy(), d.time)
            sums: dict[tuple[str, str], list] = {}
            tau = np.zeros(self.n)
            for _ in range(self.substeps):
                mujoco.mj_step(m, d)
                bad = self._instability()
                if bad:
                    self._stop_on_fault(bad, good)
                    break
                for key, e in self._contact_sums().items():
                    acc = sums.setdefault(key, [np.zeros(3), np.zeros(3), 0.0])
                    acc[0] += e[0]
                    acc[1] += e[1]
                    acc[2] += e[2]
                tau += d.qfrc_constraint[self.sm.dof_adr]
            else:
                k = float(self.substeps)
                self._contacts = {key: [e[0] / k, e[1] / k, e[2] / k] for key, e in sums.items()}
                self._tau_ext = tau / k
            x = self._tau_ext + (self.rng.normal(0.0, 1.0, self.n) * self.torque_noise_std
                                 if self._noisy else 0.0)
            self._tau_filtered += self._tau_alpha * (x - self._tau_filtered)

    def _instability(self) -> str:
        """'' or what went unstable in the last physics step (MuJoCo's bad-acceleration warning,
        or a dof faster than ``max_speed``)."""
        d = self.data
        w = d.warning[_BADQACC]
        if w.number:
            self.unstable_steps += w.number
            dof = int(w.lastinfo)
            w.number = 0
            return f"MuJoCo bad acceleration (Nan, Inf or huge) at dof {dof} of body {self._dof_body(dof)}"
        v = np.abs(d.qvel)
        if not v.max() <= self.max_speed:  # above it, or a NaN or an infinity (one reduction)
            dof = int(np.argmax(np.where(np.isfinite(v), v, np.inf)))
            self.unstable_steps += 1
            return (f"speed {v[dof]:.3g} above {self.max_speed:g} at dof {dof} of body "
                    f"{self._dof_body(dof)}")
        return ""

    def _dof_body(self, dof: int) -> str:
        if not 0 <= dof < self.model.nv:
            return "?"
        return mujoco.mj_id2name(self.model, mujoco.mjtObj.mjOBJ_BODY, int(self.model.dof_bodyid[dof])) or "?"

    def _stop_on_fault(self, what: str, good):
        """The reflex on a physics instability: back to the period's last good state."""
        self._stop_arm(good[0], good[2] + self.control_period,
                       f"physics instability at t = {good[2]:.3f} s: {what}; the arm is stopped")

    def reflex_stop(self, reason: str):
        """Stop the arm where it is, as the robot's reflex does (for example on
        ``communication_constraints_violation``): zero velocity, physics stopped, further
        commands ignored, ``fault`` = ``reason``. A second stop changes nothing."""
        if not self.fault:
            self._stop_arm(self.data.qpos.copy(), self.data.time, reason, keep_contacts=True)

    def _stop_arm(self, qpos, t, fault: str, keep_contacts: bool = False):
        """Zero velocity at ``qpos``; the reported contacts are the stopped state's own (after a
        reflex), or none (after an instability, whose state is not to be trusted)."""
        d = self.data
        d.qpos[:], d.qvel[:] = qpos, 0.0
        d.time = t
        d.ctrl[:] = d.qpos[self.sm.qpos_adr]
        mujoco.mj_forward(self.model, d)
        self.fault = fault
        self._contacts = self._contact_sums() if keep_contacts else {}
        self._tau_ext = (d.qfrc_constraint[self.sm.dof_adr].copy() if keep_contacts else np.zeros(self.n))

    @property
    def unstable(self) -> bool:
        return self.unstable_steps > 0

    def _contact_sums(self) -> dict:
        """Contact forces of the current physics step per (link, object): [force vector on the
        robot, force-weighted point, weight]."""
        m, d, sm = self.model, self.data, self.sm
        acc: dict[tuple[str, str], list] = {}
        for i in range(d.ncon):
            c = d.contact[i]
            if c.efc_address < 0:
                continue
            g1, g2 = c.geom[0], c.geom[1]
            f1, f2 = c.flex[0], c.flex[1]
            # identify robot side and object side
            if g1 in sm.geom_link:
                link, sign, other_g, other_f = sm.geom_link[g1], -1.0, g2, f2
            elif g2 in sm.geom_link:
                link, sign, other_g, other_f = sm.geom_link[g2], 1.0, g1, f1
            else:
                continue
            if other_f >= 0:
                obj = sm.flex_object.get(other_f, "")
            else:
                obj = sm.geom_object.get(other_g, "")
            mujoco.mj_contactForce(m, d, i, self._cforce)
            frame = c.frame.reshape(3, 3)
            # force on geom2 is +f (contact frame), on geom1 -f; normal and friction
            f_world = sign * (frame.T @ self._cforce[:3])
            n12 = frame[0]
            # point on the robot surface
            p = c.pos + (-0.5 * c.dist * n12 if sign < 0 else 0.5 * c.dist * n12)
            e = acc.setdefault((link, obj), [np.zeros(3), np.zeros(3), 0.0])
            mag = float(np.linalg.norm(f_world))
            e[0] += f_world
            e[1] += mag * p
            e[2] += mag
        return acc

    def contacts(self) -> list[SimContact]:
        """Ground-truth contacts of the last control period, merged per (link, object): the
        mean force over its substeps (a contact present in part of the period counts with its
        share), the force-weighted point, the true normal stiffness at the period's end."""
        out = []
        for (link, obj), (fv, pw, w) in self._contacts.items():
            fn = float(np.linalg.norm(fv))
            if fn <= 1e-9 or w <= 0:
                continue
            out.append(SimContact(link, obj, pw / w, fv / fn, fn))
        out.sort(key=lambda c: (c.link, c.object))
        for name in {c.object for c in out if c.object in self._bands}:
            on_band = [c for c in out if c.object == name]
            v = self.band_vertices(name)
            for c in on_band:
                c.stiffness = self.band_stiffness(c, on_band, v)
        return out

    def band_stiffness(self, contact: SimContact, on_band: list[SimContact], vertices=None) -> float:
        """True normal stiffness of a band at one of its contacts (string model of the flex).

        The band runs from anchor to anchor through its contact points, ordered along the anchor
        line. With the tension ``T = k (L - L0)`` of the simulated flex (``L`` its current
        length) and unit vectors ``u1, u2`` from the contact to its two neighbours at distances
        ``l1, l2``, moving the contact point by ``dx`` changes the force on the robot by
        ``-K dx`` with ``K = k g g^T + T ((I - u1 u1^T) / l1 + (I - u2 u2^T) / l2)``,
        ``g = u1 + u2``; the result is ``n^T K n`` along the contact normal ``n``.
        """
        band = self._bands[contact.object]
        v = self.band_vertices(band.name) if vertices is None else vertices
        a, b = v[0], v[-1]
        axis = (b - a) / np.linalg.norm(b - a)
        pts = sorted((float((o.position - a) @ axis), id(o), o.position) for o in on_band)
        chain = [a] + [p for _, _, p in pts] + [b]
        i = 1 + [k for k, (_, oid, _) in enumerate(pts) if oid == id(contact)][0]
        p = chain[i]
        tension = self.band_tension(band.name, v)
        K = np.zeros((3, 3))
        g = np.zeros(3)
        for nb in (chain[i - 1], chain[i + 1]):
            d = nb - p
            dist = float(np.linalg.norm(d))
            if dist < 1e-6:
                continue
            u = d / dist
            g += u
            K += tension * (np.eye(3) - np.outer(u, u)) / dist
        K += band.stiffness * np.outer(g, g)
        n = contact.normal
        return float(n @ K @ n)

    def band_tension(self, name: str, vertices=None) -> float:
        """Axial force of a band, ``k (L - L0)`` (>= 0: a slack band pulls nothing)."""
        band = self._bands[name]
        v = self.band_vertices(name) if vertices is None else vertices
        return max(0.0, band.stiffness * (_polyline_length(v) - band.rest_length))

    def band_length(self, name: str) -> float:
        return _polyline_length(self.sm.band_vertices(self.data, name))

    def band_vertices(self, name: str) -> np.ndarray:
        return self.sm.band_vertices(self.data, name)

    def link_jacobian(self, link: str, point) -> np.ndarray:
        """3 x n translational Jacobian of a point fixed to ``link`` (world coordinates)."""
        b = self.sm.link_body[link]
        jacp = np.zeros((3, self.model.nv))
        mujoco.mj_jac(self.model, self.data, jacp, None, np.asarray(point, float), b)
        return jacp[:, self.sm.dof_adr]


def make_sim(robot_name="panda", scene_name: str | None = "stowing", **kw) -> FrankaSim:
    from contact_aware_common.config import load_robot, load_scene

    scene = load_scene(scene_name) if scene_name else None
    robot = load_robot(robot_name if scene is None else (robot_name or scene.robot))
    return FrankaSim(robot, scene, **kw)
