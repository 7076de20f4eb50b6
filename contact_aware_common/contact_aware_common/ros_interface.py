"""Topic names, QoS profiles and message helpers shared by every node (README, "Architecture")."""
from __future__ import annotations

import os

import numpy as np
from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks
from rclpy.qos import (DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy)

JOINT_STATES = "/franka/joint_states"
JOINT_STATES_MERGED = "/joint_states"
EXTERNAL_TORQUES = "/franka_robot_state_broadcaster/external_joint_torques"
EXTERNAL_WRENCH = "/franka_robot_state_broadcaster/external_wrench_in_base_frame"
CURRENT_POSE = "/franka_robot_state_broadcaster/current_pose"
COMMANDS = "/joint_impedance_controller/commands"
CLOCK = "/clock"
SIM_CONTACTS = "/sim/contacts"
SIM_BANDS = "/sim/bands"
SIM_FAULT = "/sim/fault"  # std_msgs/String, latched: the simulator stopped the arm (physics fault)
CONTACTS_MEASURED = "/contacts/measured"
CONTACTS_ESTIMATED = "/contacts/estimated"
CONTROLLER_STATUS = "/contact_aware_controller/status"
# its QP tick counts (ControllerStatus fields; control_qp.QPResult): solved with a soft row in use,
# retried after a first solve that failed, with a solve that ended PRIMAL_INFEASIBLE, whose law
# failed (the controller held at the measured state)
QP_TICKS = ("relaxed_ticks", "retried_ticks", "infeasible_ticks", "failed_ticks")
EXECUTE_TRAJECTORY = "/contact_aware_controller/execute_trajectory"
PLAN_REACH = "/contact_aware_planner/plan_reach"
PLANNER_MARKERS = "/contact_aware_planner/markers"
PLANNED_TRAJECTORY = "/contact_aware_planner/planned_trajectory"  # last successful plan, latched

# Publishers of the robot (as the real driver): reliable, a short queue.
STATE_PUB_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                           history=HistoryPolicy.KEEP_LAST, durability=DurabilityPolicy.VOLATILE)
# Franka's broadcaster publishes these best effort.
BEST_EFFORT_PUB_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT,
                                 history=HistoryPolicy.KEEP_LAST)
# State subscribers: best effort, depth 1 (matches reliable and best-effort publishers).
STATE_SUB_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT,
                           history=HistoryPolicy.KEEP_LAST)
# Commands: reliable so that no command of a lockstep loop is lost.
COMMAND_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                         history=HistoryPolicy.KEEP_LAST)
# Faults: reliable and latched, so that a late subscriber (the demo, a recorder) still sees them.
FAULT_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                       history=HistoryPolicy.KEEP_LAST, durability=DurabilityPolicy.TRANSIENT_LOCAL)
CLOCK_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT,
                       history=HistoryPolicy.KEEP_LAST)

# The 1 kHz nodes (simulator, estimator, controller, localiser) make their publishers and
# subscriptions without rclpy's default QoS event handlers, which only log an incompatible QoS
# or type: each handler is a waitable that rclpy's executor gathers, enters and adds to a new
# wait set at every wake-up, whatever its entity's rate. Measured (one executor, a node with two
# subscriptions and two publishers, `spin_once` with nothing to do): 131 us of CPU a wake-up with
# the handlers, 93 us without. A QoS mismatch on these topics shows as no data instead of a
# warning (README, "Benchmarks"). They make them with :func:`publisher` and :func:`subscription`.
def publisher(node, msg_type, topic, qos):
    """``node.create_publisher`` without the default QoS event handlers (above)."""
    return node.create_publisher(msg_type, topic, qos,
                                 event_callbacks=PublisherEventCallbacks(use_default_callbacks=False))


def subscription(node, msg_type, topic, callback, qos, **kw):
    """``node.create_subscription`` (``raw=True`` and the like pass through) without the default
    QoS event handlers (above)."""
    return node.create_subscription(msg_type, topic, callback, qos,
                                    event_callbacks=SubscriptionEventCallbacks(use_default_callbacks=False), **kw)


ANSWERS = "answers "  # a command's layout label: "answers <stamp ns of the joint state it answers>"


def command_message(n: int):
    """A joint position command (``std_msgs/Float64MultiArray``, the forward-command
    convention) for ``n`` joints, to be filled by :func:`fill_command` and published again at
    every tick (one message for the node's life, not one per tick). Its one layout dimension
    (size and stride ``n``) carries in its label the joint state the command answers."""
    from std_msgs.msg import Float64MultiArray, MultiArrayDimension, MultiArrayLayout

    return Float64MultiArray(layout=MultiArrayLayout(dim=[MultiArrayDimension(size=n, stride=n)]),
                             data=[0.0] * n)


def fill_command(msg, q_cmd, stamp):
    """Fill a :func:`command_message` with the targets ``q_cmd`` answering the joint state
    stamped ``stamp``: the label becomes ``answers <stamp in ns>``, so the simulator can pair
    every command with the state it answers (``franka_sim_bridge``: the share of states answered
    within 1 ms). A driver's controller reads ``data`` only; the label changes nothing there."""
    msg.data = q_cmd
    msg.layout.dim[0].label = f"{ANSWERS}{nanoseconds_from_stamp(stamp)}"
    return msg


def answered_stamp_ns(msg) -> int | None:
    """The stamp (ns) of the joint state a command answers (``fill_command``), or None for
    a command that does not say."""
    dims = msg.layout.dim
    if len(dims) != 1 or not dims[0].label.startswith(ANSWERS):
        return None
    try:
        return int(dims[0].label[len(ANSWERS):])
    except ValueError:
        return None


def ensure_local_discovery():
    """DDS discovery stays on this machine unless the user chose otherwise (README, "Quick start")."""
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")


def stamp_from_seconds(t: float):
    # whole nanoseconds first: splitting the float into seconds and a rounded fraction stamped
    # 9.9999999997 s (the 10 000th 1 ms step) as (9, 0), a state 1 s in the past
    return stamp_from_nanoseconds(int(round(t * 1e9)))


def stamp_from_nanoseconds(ns: int):
    from builtin_interfaces.msg import Time

    sec, nanosec = divmod(int(ns), 1_000_000_000)
    return Time(sec=sec, nanosec=nanosec)


def seconds_from_stamp(stamp) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


def nanoseconds_from_stamp(stamp) -> int:
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def joint_positions(msg, joint_names) -> np.ndarray | None:
    """Positions of ``joint_names`` from a JointState (any order); None if names or values are bad."""
    names = list(msg.name)
    if len(msg.position) != len(names):
        return None
    try:
        idx = [names.index(n) for n in joint_names]
    except ValueError:
        return None
    q = np.array([msg.position[i] for i in idx], dtype=float)
    return q if np.all(np.isfinite(q)) else None


def run_node(make_node, name, *, spin=None, on_exit=None, args=None, own_thread=False, wait_loop=False) -> int:
    """The ``main`` of every node: init, build the node (a configuration error is printed and
    exits with 2, nothing started; Ctrl-C while building exits with 0), spin until Ctrl-C or
    shutdown, clean up. ``spin(node)``
    defaults to ``rclpy.spin``; ``on_exit(node)`` runs before the node is destroyed, and what it
    returns (an int) is the exit status.

    After the node is built, ``gc.freeze()`` moves every object of the start-up (modules, robot
    and scene models, solvers) into the collector's permanent generation, so that the
    collections the 1 kHz callbacks trigger do not traverse them.

    ``own_thread``: the node publishes from a thread of its own (the simulator's loop), which
    ``on_exit`` stops. rclpy's signal handler shuts the context down on SIGINT or SIGTERM from a
    thread of its own, before the main thread sees the interrupt, so such a thread could be
    inside a publish while the middleware goes down (the simulator exited with a segmentation
    fault at shutdown once). With ``own_thread`` rclpy installs no signal handler: SIGINT and
    SIGTERM raise ``KeyboardInterrupt`` in the main thread, and the context goes down only after
    ``on_exit`` and the node's destruction. ``spin`` must then wake up by itself (a timeout),
    since no signal wakes rclpy's wait.

    ``wait_loop``: without ``spin``, the executor is driven by
    :func:`wait_loop.spin_subscriptions` (the 1 kHz nodes: their subscriptions from one wait set,
    the rest between them) instead of ``executor.spin()``."""
    return run_nodes([make_node], name, spin=None if spin is None else (lambda nodes: spin(nodes[0])),
                     on_exit=None if on_exit is None else (lambda nodes: on_exit(nodes[0])), args=args,
                     own_thread=own_thread, wait_loop=wait_loop)


def _raise_keyboard_interrupt(signum, frame):
    raise KeyboardInterrupt


def run_nodes(makers, name, *, spin=None, on_exit=None, args=None, own_thread=False, wait_loop=False) -> int:
    """:func:`run_node` for several nodes in one process (a component container): they are
    built in order (a configuration error in any of them destroys those already built and exits
    with 2), then spun by one single-threaded executor, or by ``spin(nodes)``. ``on_exit(nodes)``,
    ``own_thread`` and ``wait_loop`` as in :func:`run_node`."""
    import gc
    import signal
    import sys

    import rclpy
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    from .config import ConfigError

    if own_thread:
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
        signal.signal(signal.SIGINT, _raise_keyboard_interrupt)
        signal.signal(signal.SIGTERM, _raise_keyboard_interrupt)
    else:
        rclpy.init(args=args)
    nodes = []
    try:
        for make in makers:
            nodes.append(make())
    except (ConfigError, ValueError, OSError) as e:
        print(f"{name}: {e}", file=sys.stderr)
        for n in nodes:
            n.destroy_node()
        rclpy.try_shutdown()
        return 2
    except (KeyboardInterrupt, ExternalShutdownException):
        # Ctrl-C (or a launcher's SIGINT) while the node was still being built: a clean stop,
        # not a traceback (a loaded machine delivered one inside the recorder's first log call)
        print(f"{name}: interrupted while starting", file=sys.stderr)
        rclpy.try_shutdown()
        return 0
    gc.freeze()
    rc = 0
    try:
        if spin is not None:
            spin(nodes)
        else:
            executor = SingleThreadedExecutor()
            for n in nodes:
                executor.add_node(n)
            if wait_loop:
                from .wait_loop import spin_subscriptions
                spin_subscriptions(nodes, executor)
            else:
                executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if on_exit is not None:
            rc = on_exit(nodes) or 0
        for n in nodes:
            n.destroy_node()
        rclpy.try_shutdown()
    return rc
