"""Robot and scene configuration: one source of truth for simulator, controller and planner.

ROS-free. The files live in the repository's ``config/`` directory, which a colcon install puts
in ``share/contact_aware_common/config``. :func:`config_dir` finds them, in order, from

1. the environment variable ``CONTACT_AWARE_CONFIG`` (a directory);
2. when this module is an installed copy (under ``site-packages``): the package's share
   directory from the ament index;
3. when it runs from the source tree (an editable or a symlink install): ``<repo>/config``.

Every reader validates strictly: an unknown key, a missing field or a non-physical value raises
:class:`ConfigError` with the dotted path of the offending field.
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import yaml


class ConfigError(ValueError):
    """A configuration file is malformed; the message names the file and the field."""


def config_dir() -> Path:
    """The directory holding ``robots/`` and ``scenes/`` (see the module docstring for the order)."""
    env = os.environ.get("CONTACT_AWARE_CONFIG")
    if env:
        p = Path(env)
        if not p.is_dir():
            raise ConfigError(f"CONTACT_AWARE_CONFIG={env} is not a directory")
        return p
    here = Path(__file__).resolve()
    if "site-packages" in here.parts or "dist-packages" in here.parts:
        try:
            from ament_index_python.packages import get_package_share_directory

            cand = Path(get_package_share_directory("contact_aware_common")) / "config"
        except Exception as e:  # noqa: BLE001 - PackageNotFoundError, or no ament index at all
            raise ConfigError("contact_aware_common is installed but its share directory is not in the "
                              f"ament index ({e}); source the install's setup script or set "
                              "CONTACT_AWARE_CONFIG") from e
    else:
        cand = here.parents[2] / "config"  # <repo>/contact_aware_common/contact_aware_common/config.py
    if (cand / "robots").is_dir() and (cand / "scenes").is_dir():
        return cand
    raise ConfigError(f"no config directory at {cand}; set CONTACT_AWARE_CONFIG")


def resolve_config_file(name_or_path: str, kind: str) -> Path:
    """``kind`` is ``robots``, ``scenes`` or ``params``; a bare name maps to
    ``config/<kind>/<name>.yaml``."""
    p = Path(name_or_path)
    if p.suffix in (".yaml", ".yml") and p.exists():
        return p
    cand = config_dir() / kind / f"{name_or_path}.yaml"
    if not cand.exists():
        what = {"robots": "robot", "scenes": "scene", "params": "parameters"}.get(kind, kind)
        raise ConfigError(f"no {what} file '{name_or_path}' (looked for {cand})")
    return cand


def load_params_file(name_or_path: str) -> tuple[Path, dict[str, dict]]:
    """(path, {node name: {parameter: value}}) of a ROS 2 parameters file (``config/params``
    name or path); its structure is checked here, its values by each node at start."""
    path = resolve_config_file(name_or_path, "params")
    try:
        doc = yaml.safe_load(path.read_text())
    except yaml.YAMLError as e:
        raise ConfigError(f"{path}: not valid YAML: {e}") from None
    if not isinstance(doc, dict):
        raise ConfigError(f"{path}: a parameters file maps node names to 'ros__parameters'")
    out = {}
    for node, section in doc.items():
        if not isinstance(section, dict) or set(section) != {"ros__parameters"} or not isinstance(
                section["ros__parameters"], dict):
            raise ConfigError(f"{path}: '{node}' must hold exactly one mapping, 'ros__parameters'")
        out[node] = section["ros__parameters"]
    return path, out


# --------------------------------------------------------------------------- validation helpers
class _Reader:
    """Reads a mapping with a dotted path for error messages and rejects unknown keys."""

    def __init__(self, data, path: str, source: str):
        if not isinstance(data, dict):
            raise ConfigError(f"{source}: '{path}' must be a mapping, got {type(data).__name__}")
        self.data, self.path, self.source = data, path, source
        self.used: set[str] = set()

    def _p(self, key):
        return f"{self.path}.{key}" if self.path else key

    def err(self, key, msg):
        return ConfigError(f"{self.source}: field '{self._p(key)}' {msg}")

    def has(self, key):
        return key in self.data

    def raw(self, key, default=...):
        self.used.add(key)
        if key not in self.data:
            if default is ...:
                raise self.err(key, "is missing")
            return default
        return self.data[key]

    def sub(self, key) -> "_Reader":
        return _Reader(self.raw(key), self._p(key), self.source)

    def string(self, key, default=...):
        v = self.raw(key, default)
        if not isinstance(v, str) or not v:
            raise self.err(key, f"must be a non-empty string, got {v!r}")
        return v

    def number(self, key, default=..., *, positive=False, nonneg=False):
        v = self.raw(key, default)
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise self.err(key, f"must be a finite number, got {v!r}")
        if positive and v <= 0:
            raise self.err(key, f"must be > 0, got {v}")
        if nonneg and v < 0:
            raise self.err(key, f"must be >= 0, got {v}")
        return float(v)

    def integer(self, key, default=..., *, minimum=None):
        v = self.raw(key, default)
        if isinstance(v, bool) or not isinstance(v, int):
            raise self.err(key, f"must be an integer, got {v!r}")
        if minimum is not None and v < minimum:
            raise self.err(key, f"must be >= {minimum}, got {v}")
        return v

    def vector(self, key, n=None, default=..., *, positive=False, nonneg=False):
        v = self.raw(key, default)
        if not isinstance(v, (list, tuple)) or any(
            isinstance(x, bool) or not isinstance(x, (int, float)) for x in v
        ):
            raise self.err(key, f"must be a list of numbers, got {v!r}")
        a = np.asarray(v, dtype=float)
        if n is not None and a.shape != (n,):
            raise self.err(key, f"must have {n} entries, got {len(v)}")
        if not np.all(np.isfinite(a)):
            raise self.err(key, "must be finite")
        if positive and np.any(a <= 0):
            raise self.err(key, f"entries must be > 0, got {v}")
        if nonneg and np.any(a < 0):
            raise self.err(key, f"entries must be >= 0, got {v}")
        return a

    def strings(self, key, n=None, default=...):
        v = self.raw(key, default)
        if not isinstance(v, (list, tuple)) or not all(isinstance(x, str) and x for x in v):
            raise self.err(key, f"must be a list of names, got {v!r}")
        if n is not None and len(v) != n:
            raise self.err(key, f"must have {n} entries, got {len(v)}")
        if len(set(v)) != len(v):
            raise self.err(key, "has duplicate names")
        return list(v)

    def done(self):
        unknown = sorted(set(self.data) - self.used)
        if unknown:
            raise ConfigError(
                f"{self.source}: unknown key(s) {', '.join(self._p(k) for k in unknown)}"
            )


def _load_yaml(path: Path, top: str) -> _Reader:
    try:
        with open(path, encoding="utf-8") as f:
            data = yaml.safe_load(f)
    except yaml.YAMLError as e:
        raise ConfigError(f"{path}: not valid YAML: {e}") from e
    root = _Reader(data, "", str(path))
    sub = root.sub(top)
    root.done()
    return sub


# --------------------------------------------------------------------------- robot
@dataclass(frozen=True)
class RobotConfig:
    name: str
    urdf_package: str
    urdf_path: str
    rename_from: str
    rename_to: str
    joint_names: list[str]
    link_names: list[str]
    base_frame: str
    ee_frame: str
    q_min: np.ndarray
    q_max: np.ndarray
    dq_max: np.ndarray
    tau_max: np.ndarray
    stiffness: np.ndarray
    damping: np.ndarray
    armature: np.ndarray
    home: np.ndarray
    band_contact_links: list[str]
    source: str = ""
    # the simulator's model of the driver's external joint torques (robot file,
    # external_torque_sensor): bias (N m), white noise std before the filter (N m), first-order
    # low-pass cutoff (Hz, 0: none)
    torque_bias: np.ndarray | None = None
    torque_noise_std: np.ndarray | None = None
    torque_filter_cutoff: float = 0.0

    @property
    def n(self) -> int:
        return len(self.joint_names)

    def urdf_file(self) -> Path:
        return description_share(self.urdf_package) / self.urdf_path

    def within_limits(self, q, tol=0.0) -> bool:
        """q (rad) inside [q_min - tol, q_max + tol] in every joint (False with a NaN)."""
        q = np.asarray(q, dtype=float)
        return bool(((q >= self.q_min - tol) & (q <= self.q_max + tol)).all())


def description_share(package: str) -> Path:
    """Share directory of a robot-description package installed from PyPI (cmeel prefix)."""
    import importlib.util

    spec = importlib.util.find_spec("cmeel")  # installed with example-robot-data
    locations = (spec.submodule_search_locations or []) if spec else []
    for base in (Path(p).parent for p in locations):
        cand = base / "cmeel.prefix" / "share" / package
        if cand.is_dir():
            return cand
    import site

    for sp in site.getsitepackages():
        cand = Path(sp) / "cmeel.prefix" / "share" / package
        if cand.is_dir():
            return cand
    raise ConfigError(f"robot description package '{package}' is not installed")


def load_robot(name_or_path: str = "panda") -> RobotConfig:
    path = resolve_config_file(name_or_path, "robots")
    r = _load_yaml(path, "robot")
    name = r.string("name")
    d = r.sub("description")
    pkg, urdf = d.string("package"), d.string("urdf")
    ren_from = ren_to = ""
    if d.has("rename_prefix"):
        rp = d.sub("rename_prefix")
        ren_from, ren_to = rp.string("from"), rp.string("to")
        rp.done()
    d.done()
    joints = r.strings("joint_names")
    n = len(joints)
    links = r.strings("link_names")
    base, ee = r.string("base_frame"), r.string("ee_frame")
    lim = r.sub("limits")
    q_min, q_max = lim.vector("position_lower", n), lim.vector("position_upper", n)
    bad = np.nonzero(q_min >= q_max)[0]
    if bad.size:
        raise lim.err("position_upper", f"must exceed position_lower (joint {joints[bad[0]]})")
    dq_max = lim.vector("velocity", n, positive=True)
    tau_max = lim.vector("effort", n, positive=True)
    lim.done()
    imp = r.sub("impedance")
    kq, dq = imp.vector("stiffness", n, positive=True), imp.vector("damping", n, nonneg=True)
    imp.done()
    arm = r.vector("armature", n, nonneg=True)
    home = r.vector("home", n)
    if not (np.all(home >= q_min) and np.all(home <= q_max)):
        raise r.err("home", "is outside the joint position limits")
    bias, noise, cutoff = np.zeros(n), np.zeros(n), 0.0
    if r.has("external_torque_sensor"):
        ts = r.sub("external_torque_sensor")
        bias = ts.vector("bias", n)
        noise = ts.vector("noise_std", n, nonneg=True)
        cutoff = ts.number("filter_cutoff", 0.0, nonneg=True)
        ts.done()
    band_links = r.strings("band_contact_links")
    unknown = [l for l in band_links if l not in links]
    if unknown:
        raise r.err("band_contact_links", f"names links not in link_names: {unknown}")
    r.done()
    return RobotConfig(name, pkg, urdf, ren_from, ren_to, joints, links, base, ee, q_min, q_max,
                       dq_max, tau_max, kq, dq, arm, home, band_links, str(path),
                       torque_bias=bias, torque_noise_std=noise, torque_filter_cutoff=cutoff)


# --------------------------------------------------------------------------- scene
def pose_matrix(pose6) -> np.ndarray:
    """[x, y, z, roll, pitch, yaw] (rotation R = Rz(yaw) Ry(pitch) Rx(roll)) -> 4x4."""
    x, y, z, r, p, yw = (float(v) for v in pose6)
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(yw), math.sin(yw)
    T = np.eye(4)
    T[:3, :3] = [
        [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
        [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
        [-sp, cp * sr, cp * cr],
    ]
    T[:3, 3] = [x, y, z]
    return T


def pose_from_matrix(T) -> np.ndarray:
    """The inverse of :func:`pose_matrix`: 4x4 -> [x, y, z, roll, pitch, yaw] (pitch in
    [-pi/2, pi/2])."""
    R = np.asarray(T, float)[:3, :3]
    pitch = -math.asin(max(-1.0, min(1.0, R[2, 0])))
    return np.array([*np.asarray(T, float)[:3, 3], math.atan2(R[2, 1], R[2, 2]), pitch, math.atan2(R[1, 0], R[0, 0])])


@dataclass(frozen=True)
class Box:
    name: str
    pos: np.ndarray   # centre, cabinet frame
    size: np.ndarray  # full extents


@dataclass(frozen=True)
class Band:
    name: str
    start: np.ndarray  # anchor b0, cabinet frame
    end: np.ndarray    # anchor b1, cabinet frame
    stiffness: float   # N/m, whole band
    rest_length: float
    max_length: float
    radius: float
    mass: float
    damping: float
    segments: int
    friction: float = 0.5  # Coulomb coefficient against the robot surface (rubber on paint)

    @property
    def anchor_distance(self) -> float:
        return float(np.linalg.norm(self.end - self.start))


@dataclass(frozen=True)
class Goal:
    frame: str
    position: np.ndarray
    orientation: np.ndarray  # quaternion x, y, z, w


@dataclass(frozen=True)
class SceneConfig:
    name: str
    robot: str
    cabinet_pose: np.ndarray
    pose_error: np.ndarray
    boxes: list[Box]
    bands: list[Band]
    goal: Goal | None
    source: str = ""
    cabinet_friction: float = 0.3  # Coulomb coefficient robot/cabinet (painted metal on wood)

    def cabinet_transform(self, with_error: bool) -> np.ndarray:
        """World <- cabinet frame. ``with_error``: the real (simulated) cabinet."""
        T = pose_matrix(self.cabinet_pose)
        if with_error:
            T = T @ pose_matrix(self.pose_error)
        return T

    def with_known_pose(self) -> "SceneConfig":
        """This scene with its real cabinet as the nominal one (no pose error left to know): what
        a node built on the nominal scene would know with a perfect measurement of the cabinet's
        pose. A diagnostic of what the pose error costs, never a node's input (the real pose is
        the simulator's ground truth)."""
        return replace(self, cabinet_pose=pose_from_matrix(self.cabinet_transform(with_error=True)),
                       pose_error=np.zeros(6))

    def band_anchors(self, band: Band, with_error: bool) -> tuple[np.ndarray, np.ndarray]:
        T = self.cabinet_transform(with_error)
        return T[:3, :3] @ band.start + T[:3, 3], T[:3, :3] @ band.end + T[:3, 3]

    def band(self, name: str) -> Band:
        for b in self.bands:
            if b.name == name:
                return b
        raise KeyError(name)


def load_scene_for(robot: "RobotConfig", name_or_path: str) -> SceneConfig:
    """``load_scene``, and a ConfigError when the scene is for another robot."""
    scene = load_scene(name_or_path)
    if scene.robot != robot.name:
        raise ConfigError(f"scene '{scene.name}' is for robot '{scene.robot}', not '{robot.name}'")
    return scene


def load_scene(name_or_path: str = "stowing") -> SceneConfig:
    path = resolve_config_file(name_or_path, "scenes")
    s = _load_yaml(path, "scene")
    name, robot = s.string("name"), s.string("robot")
    cab = s.sub("cabinet")
    pose = cab.vector("pose", 6)
    pose_error = cab.vector("pose_error", 6, default=[0.0] * 6)
    cab_friction = cab.number("friction", 0.3, nonneg=True)
    if cab_friction > 2.0:
        raise cab.err("friction", f"must be at most 2 (a Coulomb coefficient), got {cab_friction}")
    if np.linalg.norm(pose_error[:3]) > 0.2 or np.any(np.abs(pose_error[3:]) > 0.5):
        raise cab.err("pose_error", "is implausibly large (> 0.2 m or > 0.5 rad)")
    raw_boxes = cab.raw("boxes")
    if not isinstance(raw_boxes, list) or not raw_boxes:
        raise cab.err("boxes", "must be a non-empty list")
    boxes, names = [], set()
    for i, rb in enumerate(raw_boxes):
        b = _Reader(rb, f"{cab.path}.boxes[{i}]", str(path))
        bname = b.string("name")
        if bname in names:
            raise b.err("name", f"duplicates box name '{bname}'")
        names.add(bname)
        boxes.append(Box(bname, b.vector("pos", 3), b.vector("size", 3, positive=True)))
        b.done()
    cab.done()
    raw_bands = s.raw("bands", [])
    if not isinstance(raw_bands, list):
        raise s.err("bands", "must be a list")
    bands = []
    for i, rb in enumerate(raw_bands):
        b = _Reader(rb, f"scene.bands[{i}]", str(path))
        bname = b.string("name")
        if bname in names:
            raise b.err("name", f"duplicates the name '{bname}'")
        names.add(bname)
        start, end = b.vector("start", 3), b.vector("end", 3)
        dist = float(np.linalg.norm(end - start))
        if dist < 1e-3:
            raise b.err("end", "coincides with start")
        band = Band(
            name=bname, start=start, end=end,
            stiffness=b.number("stiffness", positive=True),
            rest_length=b.number("rest_length", positive=True),
            max_length=b.number("max_length", positive=True),
            radius=b.number("radius", 0.004, positive=True),
            mass=b.number("mass", 0.1, positive=True),
            damping=b.number("damping", 0.5, nonneg=True),
            segments=b.integer("segments", 16, minimum=2),
            friction=b.number("friction", 0.5, nonneg=True),
        )
        if band.friction > 2.0:
            raise b.err("friction", f"must be at most 2 (a Coulomb coefficient), got {band.friction}")
        if band.max_length < dist:
            raise b.err("max_length", f"({band.max_length} m) is shorter than the anchors' distance ({dist:.4f} m)")
        if band.rest_length > band.max_length:
            raise b.err("rest_length", f"({band.rest_length} m) exceeds max_length ({band.max_length} m)")
        if band.rest_length < 0.5 * dist:
            raise b.err("rest_length", f"({band.rest_length} m) is less than half the anchors' distance: "
                        "the band would be over-stretched at rest")
        b.done()
        bands.append(band)
    goal = None
    if s.has("goal"):
        g = s.sub("goal")
        quat = g.vector("orientation", 4)
        if abs(np.linalg.norm(quat) - 1.0) > 1e-3:
            raise g.err("orientation", f"must be a unit quaternion [x, y, z, w], norm {np.linalg.norm(quat):.4f}")
        goal = Goal(g.string("frame"), g.vector("position", 3), quat / np.linalg.norm(quat))
        g.done()
    s.done()
    return SceneConfig(name, robot, pose, pose_error, boxes, bands, goal, str(path), cab_friction)
