"""Message <-> core conversions shared by the controller and estimator nodes."""
from __future__ import annotations

import numpy as np

from .controller import ContactInput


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


def contacts_from_msg(msg) -> list[ContactInput]:
    """The message's contacts as the core's inputs, unchecked (``contact_input.admit`` checks)."""
    return [ContactInput(c.link, np.array([c.position.x, c.position.y, c.position.z]),
                         np.array([c.normal.x, c.normal.y, c.normal.z]), float(c.force), float(c.stiffness),
                         c.object, float(c.stiffness_variance)) for c in msg.contacts]
