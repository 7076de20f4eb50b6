"""Contact estimation (ROS-free): measured contacts and a joint state -> contacts with a force,
a stiffness estimate and its variance. The pipeline of the stiffness estimator node, and of the
ROS-free closed loop, in one place.

Per joint state ``q``:

1. the measured contacts with a non-finite position, normal or force are dropped;
2. each contact's reduced Jacobian ``Ju_i = n_i^T J(q, p_i)`` (Li et al., "Embracing Safe
   Contacts with Contact-aware Planning and Control", the contact model ``f' = f - Kc Ju dq``)
   is computed at ``q`` (``RobotModel``);
3. the forces are the measured ones (``force_source="measured"``: a skin, or the simulator's
   ground truth) or the non-negative least-squares split of the external joint torques over the
   contacts, ``tau_ext = sum_i Ju_i^T f_i`` (``"joint_torque"``: ``contact_measurement``);
4. the RLS of ``stiffness_estimation`` updates each contact's stiffness and its variance.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from contact_aware_common.robot_model import RobotModel

from .contact_measurement import measure_forces
from .stiffness_estimation import StiffnessEstimator

FORCE_SOURCES = ("measured", "joint_torque")


@dataclass
class MeasuredContact:
    link: str
    object: str
    position: np.ndarray   # m, base frame
    normal: np.ndarray     # unit, base frame, pointing from the object onto the robot
    force: float           # N (ignored with force_source "joint_torque")


@dataclass
class EstimatedContact:
    index: int             # of the contact in the measured list
    force: float           # N
    stiffness: float       # N/m, inf rigid
    variance: float        # (N/m)^2; inf while rigid, nan before any data


def _finite(c: MeasuredContact) -> bool:
    return (all(math.isfinite(float(v)) for v in c.position) and all(math.isfinite(float(v)) for v in c.normal)
            and math.isfinite(c.force))


class ContactEstimator:
    def __init__(self, model: RobotModel, force_source: str = "measured", estimator: StiffnessEstimator | None = None):
        if force_source not in FORCE_SOURCES:
            raise ValueError(f"force_source must be one of {FORCE_SOURCES}, got '{force_source}'")
        self.model = model
        self.force_source = force_source
        self.stiffness = estimator or StiffnessEstimator()

    def update(self, q, contacts: list[MeasuredContact], tau_ext=None) -> list[EstimatedContact] | None:
        """The estimates of the finite ``contacts`` at ``q`` (rad); ``tau_ext`` (N m, 7) is
        needed with force source ``joint_torque``, and without it the result is None (nothing to
        publish). A contact on a link the robot does not have raises ValueError."""
        q = np.asarray(q, float)
        good = [i for i, c in enumerate(contacts) if _finite(c)]
        self.model.update(q)
        Ju = list(self.model.reduced_jacobians([contacts[i].link for i in good], [contacts[i].position for i in good],
                                               [contacts[i].normal for i in good]))
        if self.force_source == "joint_torque":
            if tau_ext is None:
                return None
            forces, _ = measure_forces(np.array(Ju).reshape(len(Ju), self.model.n), tau_ext)
        else:
            forces = [contacts[i].force for i in good]
        ks = self.stiffness.update(q, [(contacts[i].link, contacts[i].object, contacts[i].position, f)
                                       for i, f in zip(good, forces)], lambda j: Ju[j])
        return [EstimatedContact(i, float(f), float(k), float(var)) for i, f, (k, var) in zip(good, forces, ks)]
