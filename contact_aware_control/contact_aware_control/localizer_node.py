"""contact_localizer: joint states + external joint torques + the scene -> /contacts/measured.

What a Franka without tactile skin has: ``/franka/joint_states`` and the driver's
``/franka_robot_state_broadcaster/external_joint_torques`` (tau_ext_hat_filtered, with its bias,
noise and lag). For every joint state the latest external torques go through
``contact_localization.ContactLocalizer``: candidate contacts from the scene file (the nominal
cabinet's boxes within their pose uncertainty, the bands' model at q), sized by NNLS on the
bias-free torque residual. The contacts are published as ``/contacts/measured`` (source
``SOURCE_JOINT_TORQUE``, stiffness unknown), which the stiffness estimator turns into
``/contacts/estimated`` as it does for a skin. Nothing is published before the tare (the first
``tare_states`` states), for a bad joint state, or when the torques are stale: the controller then
holds (no contact information). The node only converts messages; on exit it prints a summary
with the compute time per state.
"""
from __future__ import annotations

import multiprocessing
import sys
from collections import deque
import threading
import time
from pathlib import Path

from contact_aware_common.ros_interface import ensure_local_discovery

ensure_local_discovery()

import numpy as np  # noqa: E402
from geometry_msgs.msg import Point, Vector3  # noqa: E402
from rclpy.node import Node  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402

from contact_aware_msgs.msg import Contact, ContactArray  # noqa: E402
from contact_aware_common import parameters  # noqa: E402
from contact_aware_common import ros_interface as ri  # noqa: E402
from contact_aware_common.config import ConfigError, load_robot, load_scene, load_scene_for  # noqa: E402

from .contact_localization import ContactLocalizer  # noqa: E402

SCHEMA = Path(__file__).resolve().parent / "params" / "localizer.yaml"
COMPUTE_SAMPLES = 100_000  # compute times kept for the summary's percentiles (the last 100 s at 1 kHz)


class CandidateLink:
    """The candidates computed in a child process (``_serve_candidates``): ``request(q)`` hands
    the latest joint state to a sender thread (it never waits), which sends it when the child is
    free and swaps the answer into the localiser
    (``ContactLocalizer.use_candidates``). A thread blocked in the pipe's read holds no GIL, so
    the state callback never waits for the geometry."""

    def __init__(self, core: ContactLocalizer, robot: str, scene: str, options: dict):
        ctx = multiprocessing.get_context("spawn")  # a fresh interpreter: no rclpy state inherited
        self.core = core
        self.conn, child = ctx.Pipe()
        self.proc = ctx.Process(target=_serve_candidates, args=(child, robot, scene, options),
                                name="contact_localizer_candidates", daemon=True)
        self.proc.start()
        child.close()
        self._q = None
        self._wake = threading.Event()
        self._closed = threading.Event()
        self.thread = threading.Thread(target=self._run, name="candidates", daemon=True)
        self.thread.start()

    def request(self, q):
        self._q = q
        self._wake.set()

    def _run(self):
        while not self._closed.is_set():
            if not self._wake.wait(0.1):
                continue
            self._wake.clear()
            try:
                self.conn.send(self._q)
                candidates = self.conn.recv()
            except (EOFError, OSError):
                return  # the child is gone: the candidates stay as they are
            self.core.use_candidates(candidates)

    def close(self):
        self._closed.set()
        self.conn.close()
        self.proc.join(timeout=2.0)
        if self.proc.is_alive():
            self.proc.terminate()


def _serve_candidates(conn, robot: str, scene: str, options: dict):
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent stops it by closing the pipe
    loc = ContactLocalizer(load_robot(robot), load_scene(scene), **options)
    while True:
        try:
            q = conn.recv()
        except (EOFError, OSError):
            return
        conn.send(loc.candidates_at(q))


def joint_efforts(msg, joint_names) -> np.ndarray | None:
    """Efforts of ``joint_names`` from a JointState (any order); None if names or values are bad."""
    names = list(msg.name)
    if len(msg.effort) != len(names):
        return None
    try:
        tau = np.array([msg.effort[names.index(n)] for n in joint_names], float)
    except ValueError:
        return None
    return tau if np.all(np.isfinite(tau)) else None


class LocalizerNode(Node):
    def __init__(self):
        super().__init__("contact_localizer")
        v = parameters.declare_from(self, SCHEMA)  # params/localizer.yaml: types, ranges, read-only
        self.robot = load_robot(v.robot)
        scene = load_scene_for(self.robot, v.scene)
        try:
            self.core = ContactLocalizer(
                self.robot, scene, candidate_distance=v.candidate_distance, refresh_states=v.refresh_states,
                force_threshold=v.force_threshold, detection_torque=v.detection_torque,
                regularization=v.regularization, cone_angle=v.cone_angle, prune_torque=v.prune_torque,
                merge_rigid_links=v.merge_rigid_links, tare_states=v.tare_states,
                bias_time_constant=v.bias_time_constant, candidate_points=v.candidate_points,
                particle_filter=dict(particles=v.filter_particles, filter_states=v.filter_states)
                if v.particle_filter else None)
        except ValueError as e:
            raise ConfigError(str(e)) from None
        self.torque_timeout = float(v.torque_timeout)
        self.tau, self.tau_stamp = None, None
        self.bad_messages = self.stale = self.published = 0
        self.localised = 0
        self.compute: deque[float] = deque(maxlen=COMPUTE_SAMPLES)  # bounded: the node runs for hours
        self._tared_logged = False
        # refresh_states 0: the candidates (band model, box distances: milliseconds, much of it
        # in C calls that hold the GIL) are computed in a child process from the latest state
        # (``CandidateLink``); the state callback only solves the NNLS.
        self._link = None
        if v.refresh_states == 0:
            self._link = CandidateLink(self.core, v.robot, v.scene, dict(
                candidate_distance=v.candidate_distance, cone_angle=v.cone_angle,
                candidate_points=v.candidate_points))
        self.pub = ri.publisher(self, ContactArray, ri.CONTACTS_MEASURED, ri.STATE_PUB_QOS)
        ri.subscription(self, JointState, ri.EXTERNAL_TORQUES, self._on_tau, ri.STATE_SUB_QOS)
        ri.subscription(self, JointState, ri.JOINT_STATES, self._on_state, ri.STATE_SUB_QOS)
        self.get_logger().info(
            f"contact localiser for {self.robot.name} in scene '{scene.name}': {len(scene.boxes)} boxes, "
            f"{len(scene.bands)} bands, {len(self.core.surface)} surface points; taring over "
            f"{v.tare_states} states; candidates {'in a child process' if self._link else f'every {v.refresh_states} states'}")

    def _on_tau(self, msg):
        tau = joint_efforts(msg, self.robot.joint_names)
        if tau is None:
            self.bad_messages += 1
            self.get_logger().warning("ignoring external torques with bad names or values",
                                      throttle_duration_sec=1.0)
            return
        self.tau, self.tau_stamp = tau, ri.seconds_from_stamp(msg.header.stamp)

    def _on_state(self, msg):
        q = ri.joint_positions(msg, self.robot.joint_names)
        if q is None:
            self.bad_messages += 1
            return
        t = ri.seconds_from_stamp(msg.header.stamp)
        if self.tau is None or t - self.tau_stamp > self.torque_timeout:
            self.stale += 1
            self.get_logger().warning("no recent external joint torques: publishing no contacts",
                                      throttle_duration_sec=1.0)
            return
        if self._link is not None:
            self._link.request(q)
        t0 = time.perf_counter()
        try:
            contacts = self.core.update(q, self.tau)
        except ValueError as e:
            self.bad_messages += 1
            self.get_logger().warning(f"ignoring state: {e}", throttle_duration_sec=1.0)
            return
        self.compute.append(time.perf_counter() - t0)
        self.localised += 1
        if not self.core.tared:
            return
        if not self._tared_logged:
            self._tared_logged = True
            self.get_logger().info(f"tared: torque bias {np.round(self.core.bias, 3).tolist()} N m")
        out = ContactArray(header=msg.header)
        for c in contacts:
            out.contacts.append(Contact(
                header=msg.header, link=c.link, object=c.object, source=Contact.SOURCE_JOINT_TORQUE,
                position=Point(x=float(c.position[0]), y=float(c.position[1]), z=float(c.position[2])),
                normal=Vector3(x=float(c.normal[0]), y=float(c.normal[1]), z=float(c.normal[2])),
                force=float(c.force), stiffness=float("nan"), stiffness_variance=float("nan")))
        self.pub.publish(out)
        self.published += 1

    def stop(self):
        if self._link is not None:
            self._link.close()

    def summary(self) -> str:
        c = np.asarray(self.compute) * 1e6 if self.compute else np.zeros(1)
        return (f"{self.localised} states localised, {self.published} contact arrays published, "
                f"{self.stale} states without recent torques, {self.bad_messages} bad messages, "
                f"{self.core.refreshes} candidate refreshes; compute per "
                f"state p50 {np.percentile(c, 50):.0f} us p99 {np.percentile(c, 99):.0f} us max {c.max():.0f} us; "
                f"bias {np.round(self.core.bias, 3).tolist()} N m")


def _on_exit(node):
    node.stop()
    print(f"[contact_localizer] summary: {node.summary()}", flush=True)


def main(args=None):
    return ri.run_node(LocalizerNode, "contact_localizer", on_exit=_on_exit, args=args, wait_loop=True)


if __name__ == "__main__":
    sys.exit(main())
