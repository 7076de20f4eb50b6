"""Control laws: one command per tick from (q, q_cmd, q_ref, contacts). ROS-free.

* :class:`ContactAwareLaw` - the contact-aware QP (``control_qp``), the method.
* :class:`PlainTracking` - baseline: impedance tracking of ``q_ref`` with the step bound, no
  contact model (what a joint impedance controller does).
* :class:`NullSpaceForceRegulation` - the paper's baseline: track ``q_ref`` in the null space of
  the contact normals and regulate each contact force to an explicitly chosen ``f_d``
  along its normal, ``b = N (q_ref - q_cmd) + Ju^+ k_f (f - f_d)``, ``N = I - Ju^+ Ju``.
"""
from __future__ import annotations

import time

import numpy as np

from .control_qp import ContactAwareQP, ContactTerm, QPResult, command_box


class ContactAwareLaw:
    name = "qp"

    def __init__(self, Kq, q_min, q_max, dq_max_tick, eps=1e-4):
        self.qp = ContactAwareQP(Kq, q_min, q_max, dq_max_tick, eps=eps)

    def command(self, q, q_cmd, q_ref, contacts: list[ContactTerm], f_max, impact=None) -> QPResult:
        return self.qp.solve(q, q_cmd, q_ref, contacts, f_max, impact)


class PlainTracking:
    name = "plain"

    def __init__(self, Kq, q_min, q_max, dq_max_tick, **_):
        self.q_min, self.q_max = np.asarray(q_min, float), np.asarray(q_max, float)
        self.dq = np.broadcast_to(np.asarray(dq_max_tick, float), self.q_min.shape).copy()

    def command(self, q, q_cmd, q_ref, contacts, f_max) -> QPResult:
        t0 = time.perf_counter()
        lo, hi = command_box(q_cmd, self.dq, self.q_min, self.q_max)
        b = np.clip(np.asarray(q_ref) - q_cmd, lo, hi)
        return QPResult(q_cmd + b, q_cmd + b, np.array([c.force for c in contacts]), 0, "plain",
                        time.perf_counter() - t0)


class NullSpaceForceRegulation:
    name = "nullspace"

    def __init__(self, Kq, q_min, q_max, dq_max_tick, f_desired=5.0, k_f=2e-4, **_):
        self.q_min, self.q_max = np.asarray(q_min, float), np.asarray(q_max, float)
        self.dq = np.broadcast_to(np.asarray(dq_max_tick, float), self.q_min.shape).copy()
        self.f_d, self.k_f = float(f_desired), float(k_f)

    def command(self, q, q_cmd, q_ref, contacts, f_max) -> QPResult:
        t0 = time.perf_counter()
        e = np.asarray(q_ref) - q_cmd
        if contacts:
            Ju = np.array([c.Ju for c in contacts])
            f = np.array([c.force for c in contacts])
            Jp = np.linalg.pinv(Ju, rcond=1e-4)
            N = np.eye(len(q)) - Jp @ Ju
            b = N @ e + Jp @ (self.k_f * (f - self.f_d))
        else:
            b = e
        lo, hi = command_box(q_cmd, self.dq, self.q_min, self.q_max)
        b = np.clip(b, lo, hi)
        return QPResult(q_cmd + b, q_cmd + b, np.array([c.force for c in contacts]), 0, "nullspace",
                        time.perf_counter() - t0)


LAWS = {c.name: c for c in (ContactAwareLaw, PlainTracking, NullSpaceForceRegulation)}
