"""The spin loop of the 1 kHz nodes: their subscriptions served from one wait set, the rest of
each node (parameter services, QoS events, anything else) by rclpy's executor between them.

Why not ``SingleThreadedExecutor.spin()`` alone: at every wake-up rclpy's executor gathers
every entity of every node (subscriptions, the parameter services, the event handlers of
``/rosout`` and ``/parameter_events``), enters each handle, builds a new wait set, and wraps
the ready callback in a Task coroutine; ``spin_once`` with a timeout also creates and destroys
a timer. A 1 kHz node wakes two or three times per state (the joint state, the contacts, the
external torques), so on a two-core computer that bookkeeping, not the control law, decides
how many states are answered within 1 ms (README, "Benchmarks").

This loop waits on the nodes' subscriptions only, in one wait set whose handles it enters
once, and calls each ready subscription's callback with the message it takes: in the order of
the nodes and, within a node, of the subscriptions' creation, one message per ready
subscription per wake-up, as rclpy's executor does. Every ``service_period`` seconds (and when
a wait times out) it gives the executor one ``spin_once(timeout_sec=0)``, so the parameter
services and the rest are still served, with up to that period of delay. Timers too run only
at those turns, up to that period late: fine for the recorder's discovery timer (0.2 s), not
for a timer that must keep a rate.

It uses rclpy's own wait set (``_rclpy.WaitSet``) and take (``Subscription.handle.take_message``),
the calls its executor makes; nothing of the middleware is bypassed.
"""
from __future__ import annotations

import time
from contextlib import ExitStack


def spin_subscriptions(nodes, executor, *, until=lambda: False, wait_timeout=0.05, service_period=0.02):
    """Serves ``nodes`` (already added to ``executor``) until the context shuts down or
    ``until()`` is true (checked at least every ``wait_timeout`` s). A subscription created or
    destroyed meanwhile (the recorder subscribes to what it discovers) is seen at the next
    wake-up: the wait set is then rebuilt."""
    context = executor.context
    while context.ok() and not until():
        subs = [s for n in nodes for s in n.subscriptions]
        try:
            _serve(subs, nodes, executor, until, int(wait_timeout * 1e9), service_period)
        except Exception:
            # rclpy's signal handler shuts the context down from a thread of its own, at any
            # moment: a wait set made or waited on after that raises RCLError. A clean stop.
            if context.ok():
                raise
            return


def _serve(subs, nodes, executor, until, timeout_ns, service_period):
    """The loop of :func:`spin_subscriptions` over a fixed set of subscriptions; returns when
    the nodes' subscriptions change, the context shuts down, or ``until()``."""
    from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
    from rclpy.subscription import Subscription

    context = executor.context
    if not subs:  # rcl refuses to wait on an empty wait set
        executor.spin_once(timeout_sec=timeout_ns * 1e-9)
        return
    with ExitStack() as held:
        for s in subs:
            held.enter_context(s.handle)
        held.enter_context(context.handle)
        wait_set = _rclpy.WaitSet(len(subs), 0, 0, 0, 0, 0, context.handle)
        entries = [(s.handle, s.handle.pointer, s.msg_type, s.raw, s.callback,
                    s._callback_type is Subscription.CallbackType.MessageOnly) for s in subs]
        count = len(subs)
        next_service = time.monotonic() + service_period
        while context.ok() and not until():
            wait_set.clear_entities()
            for e in entries:
                wait_set.add_subscription(e[0])
            wait_set.wait(timeout_ns)
            ready = wait_set.get_ready_entities("subscription")
            for handle, pointer, msg_type, raw, callback, message_only in entries:
                if pointer in ready:
                    taken = handle.take_message(msg_type, raw)
                    if taken is not None:
                        callback(taken[0]) if message_only else callback(*taken)
            now = time.monotonic()
            if not ready or now >= next_service:
                next_service = now + service_period
                executor.spin_once(timeout_sec=0)
                if sum(1 for n in nodes for _ in n.subscriptions) != count:
                    return
