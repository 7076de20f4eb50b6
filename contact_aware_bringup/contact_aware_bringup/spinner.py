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
