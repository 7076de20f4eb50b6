"""One rclpy node spun in a background thread, with calls that run in that thread.

rclpy's action client stores the future of a request only after it has sent the request
(``send_goal_async``, ``get_result_async``, ``cancel_goal_async``). Called from another thread
than the executor's, the response can be taken before the future exists, and is dropped
("Ignoring unexpected goal response"): the caller waits forever. Likewise, destroying an entity
while the executor waits on it fails in that thread. :meth:`Spinner.call` runs such calls in the
spin thread, between two spins, so they cannot race with it.
"""
from __future__ import annotations

import concurrent.futures
import queue
import threading
import time
import uuid


class Spinner:
    def __init__(self, node, period=0.02):
        from rclpy.executors import SingleThreadedExecutor

        self.node = node
        self.period = period
        self.executor = SingleThreadedExecutor(context=node.context)
        self.executor.add_node(node)
        self._calls: queue.Queue = queue.Queue()
        self._wake = node.create_guard_condition(lambda: None)
        self._stop = threading.Event()
        self.thread = threading.Thread(target=self._spin, name=f"spin_{node.get_name()}", daemon=True)
        self.thread.start()

    def _spin(self):
        while not self._stop.is_set():
            while True:
                try:
                    fn, args, fut = self._calls.get_nowait()
                except queue.Empty:
                    break
                if fut.set_running_or_notify_cancel():
                    try:
                        fut.set_result(fn(*args))
                    except BaseException as e:  # noqa: BLE001 - handed to the caller
                        fut.set_exception(e)
            self.executor.spin_once(timeout_sec=self.period)

    def call(self, fn, *args, timeout=30.0):
        """Runs ``fn(*args)`` in the spin thread and returns its result (or raises its error)."""
        if threading.current_thread() is self.thread:
            return fn(*args)
        fut: concurrent.futures.Future = concurrent.futures.Future()
        self._calls.put((fn, args, fut))
        self._wake.trigger()
        return fut.result(timeout)

    def close(self):
        self._stop.set()
        self._wake.trigger()
        self.thread.join(timeout=5)
        self.executor.remove_node(self.node)


def poll(predicate, timeout, period=0.02) -> bool:
    """Waits until ``predicate()`` holds or ``timeout`` seconds pass; returns whether it holds."""
    end = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() >= end:
            return False
        time.sleep(period)
    return True


class ActionCaller:
    """One action client, used through a :class:`Spinner`, that does not lose responses.

    Fast DDS answers a service request only once the server's response writer has matched the
    client's response reader; it waits 100 ms for that and then drops the response
    (``rmw_send_response`` returns a timeout, rclpy logs "Failed to send result response"). A
    new client can see ``server_is_ready()`` before the server side has matched it, and on a
    loaded machine a goal that ends at once (an invalid goal) then never gets its result. So:

    * :meth:`wait_for_server` also waits until a result request for an unknown goal is answered
      (the server answers those at once, with status UNKNOWN), so the result path is matched;
    * :meth:`result` asks again every ``retry`` seconds: the server keeps a goal's result, and
      asking again is harmless.

    ``wait(predicate, timeout) -> bool`` is how the caller waits (the demo's own, to stop on
    Ctrl-C); by default :func:`poll`.
    """

    def __init__(self, spinner: Spinner, action_type, name: str, wait=poll):
        from rclpy.action import ActionClient

        self.spinner, self.name, self.wait, self.action_type = spinner, name, wait, action_type
        self.client = spinner.call(ActionClient, spinner.node, action_type, name)
        self._result_path_matched = False

    def wait_for_server(self, timeout: float) -> bool:
        from rclpy.action.client import ClientGoalHandle
        from unique_identifier_msgs.msg import UUID

        end = time.monotonic() + timeout
        if not self.wait(self.client.server_is_ready, timeout):
            return False
        while not self._result_path_matched:
            unknown = ClientGoalHandle(self.client, UUID(uuid=list(uuid.uuid4().bytes)), None)
            answer = self.spinner.call(unknown.get_result_async)
            self._result_path_matched = self.wait(answer.done, min(1.0, max(0.0, end - time.monotonic())))
            if not self._result_path_matched and time.monotonic() >= end:
                return False
        return True

    def send(self, goal, feedback_callback=None, timeout: float = 30.0):
        """Sends a goal; returns its goal handle (check ``accepted``). TimeoutError if unanswered."""
        fut = self.spinner.call(self.client.send_goal_async, goal, feedback_callback)
        if not self.wait(fut.done, timeout):
            raise TimeoutError(f"{self.name} did not answer the goal within {timeout:.0f} s")
        return fut.result()

    def result(self, handle, timeout: float, retry: float = 5.0, max_unknown: int = 3):
        """The goal's result response (``.status``, ``.result``). TimeoutError if none in time.

        An answer with status UNKNOWN is not taken at once: an rclpy or rclcpp server answers so
        only for a goal it does not know, and this goal was accepted. A trial once took such an
        empty answer (error code 0, which reads as SUCCESS) at 65 % of its trajectory, while
        all 13 of its result requests were still pending at the goal's server. Where it came
        from is not known. A service request goes to every server of its name and the first
        answer wins, so a second server of the action answers UNKNOWN to every request before
        the goal's server can; rclpy's client then drops the right answer. So each UNKNOWN
        answer is counted and the result is asked again every ``retry`` s. After
        ``max_unknown`` of them it raises RuntimeError, since such a second server is the likely
        cause and no result could get past it."""
        from action_msgs.msg import GoalStatus

        end = time.monotonic() + timeout
        asked = [self.spinner.call(handle.get_result_async)]
        next_ask = time.monotonic() + retry
        unknown = 0
        while True:
            for f in [f for f in asked if f.done()]:
                response = f.result()
                if response.status != GoalStatus.STATUS_UNKNOWN:
                    return response
                asked.remove(f)
                unknown += 1
                if unknown > max_unknown:
                    raise RuntimeError(f"{self.name} answered {unknown} result requests for an accepted goal with "
                                       "status UNKNOWN: is a second server of this action running?")
            now = time.monotonic()
            if now >= end:
                raise TimeoutError(f"no result from {self.name} within {timeout:.0f} s")
            if now >= next_ask:
                asked.append(self.spinner.call(handle.get_result_async))
                next_ask = now + retry
            self.wait(lambda: any(f.done() for f in asked), max(0.0, min(next_ask, end) - now))

    def checked(self, handle, timeout: float, retry: float = 5.0):
        """The goal's result (:meth:`result`), if :func:`checked_result` accepts it."""
        return checked_result(self.name, self.result(handle, timeout, retry), self.action_type.Result.SUCCESS)

    def cancel(self, handle, timeout: float = 5.0) -> bool:
        """Asks to cancel the goal; returns whether the server answered. Waits with :func:`poll`,
        not ``wait``: a caller that is stopping (Ctrl-C) still has its cancel answered."""
        fut = self.spinner.call(handle.cancel_goal_async)
        return poll(fut.done, timeout)


def checked_result(name, response, success_code):
    """The result of a result response, if it is one that our action servers send: status
    SUCCEEDED with error code SUCCESS, or ABORTED / CANCELED with any other code. Anything else
    (an UNKNOWN status, answered for a goal the server does not know, or an empty result that
    rclpy's server sends with ABORTED when the execute callback raised) is a RuntimeError: its
    error code 0 would read as SUCCESS."""
    from action_msgs.msg import GoalStatus

    status, code = response.status, response.result.error_code
    names = {GoalStatus.STATUS_SUCCEEDED: "SUCCEEDED", GoalStatus.STATUS_ABORTED: "ABORTED",
             GoalStatus.STATUS_CANCELED: "CANCELED"}
    if status not in names or (status == GoalStatus.STATUS_SUCCEEDED) != (code == success_code):
        raise RuntimeError(f"{name} answered with goal status {names.get(status, status)} and error code {code} "
                           f"(message {response.result.message!r}): not a result its server sends")
    return response.result
