"""Message <-> core conversions of the controller and estimator nodes (the joint state's are in
``contact_aware_common.ros_interface``)."""
from __future__ import annotations

import numpy as np

from .controller import ContactInput


def contacts_from_msg(msg) -> list[ContactInput]:
    """The message's contacts as the core's inputs, unchecked (``contact_input.admit`` checks)."""
    return [ContactInput(c.link, np.array([c.position.x, c.position.y, c.position.z]),
                         np.array([c.normal.x, c.normal.y, c.normal.z]), float(c.force), float(c.stiffness),
                         c.object, float(c.stiffness_variance)) for c in msg.contacts]
