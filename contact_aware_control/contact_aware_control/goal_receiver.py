"""The ExecuteTrajectory action received in a process of its own, off the 1 kHz tick.

rclpy converts an incoming goal message to Python objects in one C call that holds the GIL: a
goal of 100 000 points took 1.0-2.7 s, and any thread of the controller's process stalled with
it (a second thread saw 114-452 ms pauses). So the controller node's action server lives in a
child process, started by :class:`GoalLink`:

* the child (``serve``) runs the action server on ``/contact_aware_controller/execute_trajectory``
  (the contract's name, goal, result and feedback); it converts each goal into flat arrays,
  joint names, times (N,) in s and positions (N, n) in rad, and sends them over a pipe;
* in the controller's process a reader thread receives them (blocked in the pipe's read
  without the GIL, so a message of megabytes arriving in pieces never holds the tick) and
  hands each goal to the controller's ``prepare`` (validation, ``trajectory.validate_trajectory``,
  vectorised), still on the reader thread;
* the tick takes the prepared goals from a queue (microseconds) and swaps the trajectory in
  between two ticks; it sends back the result and the feedback, which the child publishes.

Cancel requests go from the child to the tick, which ends the goal. When the controller's
process ends, the pipe closes and the child exits; the child also stops on SIGINT/SIGTERM.
"""
from __future__ import annotations

import multiprocessing
import queue
import threading
from typing import Callable

import numpy as np

CHILD_NODE = "contact_aware_controller_goals"


class GoalLink:
    """The controller's end of the pipe. Events from :meth:`poll`: what ``prepare`` made of
    ``("goal", goal_id, joint_names, times, positions, force_limit, goal_tolerance)`` (None:
    dropped, the goal has its result), and ``("cancel", goal_id)``."""

    def __init__(self, action_name: str, prepare: Callable[[tuple], tuple | None] = lambda e: e):
        ctx = multiprocessing.get_context("spawn")  # a fresh interpreter: no rclpy state inherited
        self.conn, child = ctx.Pipe()
        self.prepare = prepare
        self.events: queue.SimpleQueue = queue.SimpleQueue()
        self.proc = ctx.Process(target=serve, args=(child, action_name), name=CHILD_NODE, daemon=True)
        self.proc.start()
        child.close()
        self.reader = threading.Thread(target=self._read, name="goal_reader", daemon=True)
        self.reader.start()

    def _read(self):
        while True:
            try:
                event = self.conn.recv()
            except (EOFError, OSError):
                return  # the child is gone, or the link closed: no more goals
            if event[0] == "goal":
                event = self.prepare(event)
            if event is not None:
                self.events.put(event)

    def poll(self) -> list[tuple]:
        """The events received since the last call (never blocks)."""
        events = []
        while True:
            try:
                events.append(self.events.get_nowait())
            except queue.Empty:
                return events

    def _send(self, *msg):
        try:
            self.conn.send(msg)
        except (BrokenPipeError, OSError):
            pass

    def result(self, goal_id: str, **fields):
        """Ends the goal with the result's fields (error_code, message, final_error, ...)."""
        self._send("result", goal_id, fields)

    def feedback(self, goal_id: str, **fields):
        self._send("feedback", goal_id, fields)

    def close(self, timeout: float = 5.0):
        self.conn.close()
        self.proc.join(timeout)
        if self.proc.is_alive():
            self.proc.terminate()
            self.proc.join(timeout)


def _flatten(jt):
    """(names, times, positions) of a JointTrajectory message; positions (N, n) or, for ragged
    points, a list the validation reports on."""
    times = np.fromiter((p.time_from_start.sec + p.time_from_start.nanosec * 1e-9 for p in jt.points),
                        float, len(jt.points))
    rows = [p.positions for p in jt.points]
    try:
        positions = np.array(rows, float)
    except ValueError:
        positions = [list(r) for r in rows]
    return list(jt.joint_names), times, positions


class _Slot:
    def __init__(self, handle):
        self.handle = handle
        self.done = threading.Event()
        self.fields: dict = {}
        self.cancel_sent = False


def serve(conn, action_name: str):  # pragma: no cover - runs in the child process
    """The child process: the action server, the pipe to the tick."""
    from contact_aware_common.ros_interface import ensure_local_discovery

    ensure_local_discovery()
    import rclpy
    from rclpy.action import ActionServer, CancelResponse, GoalResponse
    from rclpy.callback_groups import ReentrantCallbackGroup
    from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor

    from contact_aware_msgs.action import ExecuteTrajectory

    R = ExecuteTrajectory.Result
    rclpy.init()
    node = rclpy.create_node(CHILD_NODE)
    slots: dict[str, _Slot] = {}
    lock = threading.Lock()

    def execute(handle):
        gid = bytes(handle.goal_id.uuid).hex()
        slot = _Slot(handle)
        with lock:
            slots[gid] = slot
        req = handle.request
        names, times, positions = _flatten(req.trajectory)
        conn.send(("goal", gid, names, times, positions, float(req.force_limit), float(req.goal_tolerance)))
        while not slot.done.wait(0.02):
            if handle.is_cancel_requested and not slot.cancel_sent:
                conn.send(("cancel", gid))
                slot.cancel_sent = True
            if not rclpy.ok():
                slot.fields = {"error_code": R.FAULT, "message": "the controller is shutting down"}
                break
        with lock:
            slots.pop(gid, None)
        code = slot.fields.get("error_code", R.FAULT)
        if code == R.SUCCESS:
            handle.succeed()
        elif code == R.CANCELED and handle.is_cancel_requested:
            handle.canceled()
        else:
            handle.abort()
        return R(**slot.fields)

    def read():
        while True:
            try:
                kind, gid, fields = conn.recv()
            except (EOFError, OSError):
                break  # the controller is gone
            with lock:
                slot = slots.get(gid)
            if slot is None:
                continue
            if kind == "feedback":
                slot.handle.publish_feedback(ExecuteTrajectory.Feedback(**fields))
            elif kind == "result":
                slot.fields = fields
                slot.done.set()
        rclpy.try_shutdown()

    group = ReentrantCallbackGroup()
    ActionServer(node, ExecuteTrajectory, action_name, execute_callback=execute,
                 goal_callback=lambda g: GoalResponse.ACCEPT, cancel_callback=lambda g: CancelResponse.ACCEPT,
                 callback_group=group)
    threading.Thread(target=read, daemon=True).start()
    executor = MultiThreadedExecutor(num_threads=4)
    executor.add_node(node)
    try:
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
