"""control_container: the stiffness estimator and the contact-aware controller in one process.

    ros2 run contact_aware_control control_container --ros-args --params-file F \\
        [-r stiffness_estimator:/contacts/measured:=/sim/contacts]

Like a ROS 2 component container: the two nodes are the same classes as
``stiffness_estimator`` and ``controller`` (each still runs on its own), built in this process
and spun by one single-threaded executor. What it saves is a third Python process at 1 kHz on
the robot's computer: the estimator's callback and the controller's tick run one after the
other in one thread, with no second interpreter waking on every joint state. Their messages
still go over DDS (rclpy has no intra-process transport), so the topics, and a recorder's view
of them, are the same as with two processes.

Parameters: each node reads its own section of a parameters file (``stiffness_estimator``,
``contact_aware_controller``); a ``-p name:=value`` override reaches every node that declares
``name``. Remappings for one node take its name as prefix (``-r node:from:=to``).
"""
from __future__ import annotations

import sys

from contact_aware_common.ros_interface import ensure_local_discovery

ensure_local_discovery()

from contact_aware_common import ros_interface as ri  # noqa: E402

from .controller_node import ControllerNode, _report  # noqa: E402
from .estimator_node import EstimatorNode  # noqa: E402


def main(args=None):
    return ri.run_nodes([EstimatorNode, ControllerNode], "control_container",
                        on_exit=lambda nodes: _report(nodes[-1]), args=args, wait_loop=True)


if __name__ == "__main__":
    sys.exit(main())
