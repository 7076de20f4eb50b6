"""stiffness_estimator: /contacts/measured + joint states -> /contacts/estimated.

For every joint state the latest measured contacts are paired with it, their reduced Jacobians
are computed at q, the forces are taken from the message (``force_source: measured``, e.g. the
simulator's ground truth) or measured from the external joint torques by NNLS
(``force_source: joint_torque``, how a Franka without skin measures them), and the per-contact
RLS updates the stiffness estimate. Published with ``stiffness`` (N/m, inf = rigid) and
``stiffness_variance``.
"""
from __future__ import annotations

import math
import sys

from contact_aware_common.ros_interface import ensure_local_discovery

ensure_local_discovery()

import numpy as np  # noqa: E402
from rclpy.node import Node  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402

from contact_aware_msgs.msg import Contact, ContactArray  # noqa: E402
from contact_aware_common import ros_interface as ri  # noqa: E402
from contact_aware_common.config import ConfigError, load_robot  # noqa: E402

from .contact_measurement import measure_forces  # noqa: E402
from contact_aware_common.robot_model import RobotModel  # noqa: E402

from .stiffness_estimation import StiffnessEstimator  # noqa: E402


class EstimatorNode(Node):
    def __init__(self):
        super().__init__("stiffness_estimator")
        p = self.declare_parameter
        p("robot", "panda")
        p("force_source", "measured")
        p("interval", 10)
        p("forgetting", 0.98)
        p("displacement_noise", 1e-4)
        p("force_noise", 0.05)
        p("match_radius", 0.05)
        gp = lambda n: self.get_parameter(n).value  # noqa: E731
        self.robot = load_robot(gp("robot"))
        self.model = RobotModel(self.robot)
        self.source = gp("force_source")
        if self.source not in ("measured", "joint_torque"):
            raise ConfigError(f"force_source must be 'measured' or 'joint_torque', got '{self.source}'")
        self.est = StiffnessEstimator(interval=gp("interval"), lam=gp("forgetting"),
                                      y_noise=gp("displacement_noise"), f_noise=gp("force_noise"),
                                      match_radius=gp("match_radius"))
        self.contacts = None
        self.tau_ext = None
        self.pub = self.create_publisher(ContactArray, ri.CONTACTS_ESTIMATED, ri.STATE_PUB_QOS)
        self.create_subscription(ContactArray, ri.CONTACTS_MEASURED, self._on_contacts, ri.STATE_SUB_QOS)
        self.create_subscription(JointState, ri.JOINT_STATES, self._on_state, ri.STATE_SUB_QOS)
        if self.source == "joint_torque":
            self.create_subscription(JointState, ri.EXTERNAL_TORQUES, self._on_tau, ri.STATE_SUB_QOS)
        self.bad_messages = 0
        self.get_logger().info(f"stiffness estimator for {self.robot.name}, forces from {self.source}")

    def _on_contacts(self, msg):
        self.contacts = msg

    def _on_tau(self, msg):
        tau = np.array(msg.effort, float)
        self.tau_ext = tau if tau.shape == (self.robot.n,) and np.all(np.isfinite(tau)) else None

    def _on_state(self, msg):
        if self.contacts is None:
            return
        q = ri.joint_positions(msg, self.robot.joint_names)
        if q is None:
            self.bad_messages += 1
            return
        cm = self.contacts
        self.model.update(q)
        good = [c for c in cm.contacts if all(math.isfinite(v) for v in (
            c.position.x, c.position.y, c.position.z, c.normal.x, c.normal.y, c.normal.z, c.force))]
        try:
            Ju = [self.model.reduced_jacobian(c.link, (c.position.x, c.position.y, c.position.z),
                                              (c.normal.x, c.normal.y, c.normal.z)) for c in good]
        except ValueError as e:
            self.get_logger().warning(f"ignoring contacts: {e}", throttle_duration_sec=1.0)
            return
        forces = [c.force for c in good]
        source = None
        if self.source == "joint_torque":
            if self.tau_ext is None:
                return
            forces, _ = measure_forces(np.array(Ju).reshape(len(Ju), self.robot.n), self.tau_ext)
            source = Contact.SOURCE_JOINT_TORQUE
        ks = self.est.update(q, [(c.link, c.object, (c.position.x, c.position.y, c.position.z), f)
                                 for c, f in zip(good, forces)], lambda i: Ju[i])
        out = ContactArray(header=cm.header)
        for c, f, (k, var) in zip(good, forces, ks):
            e = Contact(header=c.header, link=c.link, object=c.object,
                        source=c.source if source is None else source,
                        position=c.position, normal=c.normal, force=float(f),
                        stiffness=float(k), stiffness_variance=float(var))
            out.contacts.append(e)
        self.pub.publish(out)


def main(args=None):
    return ri.run_node(EstimatorNode, "stiffness_estimator", args=args)

if __name__ == "__main__":
    sys.exit(main())
