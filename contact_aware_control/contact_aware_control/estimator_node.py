"""stiffness_estimator: /contacts/measured + joint states -> /contacts/estimated.

For every joint state the latest measured contacts are paired with it and go through
``contact_estimation.ContactEstimator``: their reduced Jacobians at q, the forces from the
message (``force_source: measured``, e.g. the simulator's ground truth) or from the external
joint torques by NNLS (``force_source: joint_torque``, how a Franka without skin measures them),
and the RLS stiffness estimate. Published with ``stiffness`` (N/m, inf = rigid) and
``stiffness_variance``. The node only converts messages.
"""
from __future__ import annotations

import sys
from pathlib import Path

from contact_aware_common.ros_interface import ensure_local_discovery

ensure_local_discovery()

import numpy as np  # noqa: E402
from rclpy.node import Node  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402

from contact_aware_msgs.msg import Contact, ContactArray  # noqa: E402
from contact_aware_common import ros_interface as ri  # noqa: E402
from contact_aware_common import parameters  # noqa: E402
from contact_aware_common.config import ConfigError, load_robot  # noqa: E402

from contact_aware_common.robot_model import RobotModel  # noqa: E402

from .contact_estimation import ContactEstimator, MeasuredContact  # noqa: E402
from .stiffness_estimation import StiffnessEstimator  # noqa: E402

SCHEMA = Path(__file__).resolve().parent / "params" / "estimator.yaml"


class EstimatorNode(Node):
    def __init__(self):
        super().__init__("stiffness_estimator")
        v = parameters.declare_from(self, SCHEMA)  # params/estimator.yaml: types, ranges, read-only
        gp = lambda n: getattr(v, n)  # noqa: E731
        self.robot = load_robot(gp("robot"))
        self.source = gp("force_source")
        try:
            self.core = ContactEstimator(RobotModel(self.robot), self.source, StiffnessEstimator(
                interval=gp("interval"), lam=gp("forgetting"), y_noise=gp("displacement_noise"),
                f_noise=gp("force_noise"), match_radius=gp("match_radius"), regression=gp("regression"),
                variance=gp("variance")))
        except ValueError as e:
            raise ConfigError(str(e)) from None
        self.contacts = None
        self.tau_ext = None
        self.pub = ri.publisher(self, ContactArray, ri.CONTACTS_ESTIMATED, ri.STATE_PUB_QOS)
        ri.subscription(self, ContactArray, ri.CONTACTS_MEASURED, self._on_contacts, ri.STATE_SUB_QOS)
        ri.subscription(self, JointState, ri.JOINT_STATES, self._on_state, ri.STATE_SUB_QOS)
        if self.source == "joint_torque":
            ri.subscription(self, JointState, ri.EXTERNAL_TORQUES, self._on_tau, ri.STATE_SUB_QOS)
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
        measured = [MeasuredContact(c.link, c.object, np.array([c.position.x, c.position.y, c.position.z]),
                                    np.array([c.normal.x, c.normal.y, c.normal.z]), float(c.force))
                    for c in cm.contacts]
        try:
            estimates = self.core.update(q, measured, self.tau_ext)
        except ValueError as e:
            self.get_logger().warning(f"ignoring contacts: {e}", throttle_duration_sec=1.0)
            return
        if estimates is None:
            return  # joint_torque: no external torques yet
        out = ContactArray(header=cm.header)
        for e in estimates:
            c = cm.contacts[e.index]
            out.contacts.append(Contact(
                header=c.header, link=c.link, object=c.object,
                source=Contact.SOURCE_JOINT_TORQUE if self.source == "joint_torque" else c.source,
                position=c.position, normal=c.normal, force=e.force,
                stiffness=e.stiffness, stiffness_variance=e.variance))
        self.pub.publish(out)


def main(args=None):
    return ri.run_node(EstimatorNode, "stiffness_estimator", args=args, wait_loop=True)

if __name__ == "__main__":
    sys.exit(main())
