"""The contact admission of the control tick: rejections, clamps, merging (contact_input.admit)."""
import math

import numpy as np
import pytest

from contact_aware_control.contact_input import ContactLimits, admit, merge_contacts
from contact_aware_control.controller import ContactInput
from contact_aware_common.robot_model import RobotModel
from contact_aware_common.config import load_robot

R = load_robot("panda")
LINKS = RobotModel(R).body_frames  # what the controller node admits


def c(link="panda_link5", p=(0.3, 0.0, 0.5), n=(0.0, 0.0, 2.0), f=1.0, k=math.inf, var=0.0, obj="band_low"):
    return ContactInput(link, np.array(p, float), np.array(n, float), f, k, obj, var)


@pytest.mark.parametrize("contact, reason", [
    (c(link="elbow"), "unknown link"),
    (c(p=(math.nan, 0, 0)), "non-finite"),
    (c(n=(0, math.inf, 0)), "non-finite"),
    (c(n=(0, 0, 0.1)), "normal of length"),
    (c(p=(5.0, 0.0, 0.0)), "from the base"),
    (c(f=math.nan), "not a number"),
])
@pytest.mark.parametrize("many", [False, True], ids=["few", "many"])
def test_malformed_contacts_reject_the_set(contact, reason, many):
    # "many": more than max_contacts, checked on arrays before the merge
    good = [c(obj=f"o{i}") for i in range(20 if many else 1)]
    a = admit(good + [contact], LINKS, ContactLimits(max_contacts=16))
    assert a.contacts is None and reason in a.rejected


def test_contacts_on_every_body_are_admitted_fingers_included():
    a = admit([c(link=l) for l in ("panda_link7", "panda_hand", "panda_leftfinger", "panda_rightfinger")],
              LINKS, ContactLimits())
    assert a.contacts is not None and len(a.contacts) == 4, a.rejected


def test_too_many_contacts_reject_the_set():
    a = admit([c()] * 300, LINKS, ContactLimits(max_input=256))
    assert a.contacts is None and "300 contacts" in a.rejected


def test_out_of_range_values_are_clamped_and_reported():
    a = admit([c(f=1e9), c(f=-3.0, obj="x"), c(k=-5.0, obj="y"), c(k=math.nan, var=math.nan, obj="z")],
              LINKS, ContactLimits(max_force=500.0))
    f = [x.force for x in a.contacts]
    assert f[:2] == [500.0, 0.0]
    assert math.isinf(a.contacts[2].stiffness)
    assert math.isnan(a.contacts[3].stiffness)  # unknown by contract: no clamp, rigid in the QP
    assert len(a.clamped) == 3
    np.testing.assert_allclose(a.contacts[0].normal, [0, 0, 1])  # normalised


def test_many_contacts_are_clamped_like_a_few():
    bad = [c(f=1e9), c(f=-3.0, obj="x"), c(k=-5.0, obj="y")]
    a = admit(bad + [c(link="panda_link3", obj=f"o{i}") for i in range(20)], LINKS,
              ContactLimits(max_force=500.0, max_contacts=16))
    assert len(a.clamped) == 3 and a.merged == 21  # per link: 23 objects on 2 links are too many
    merged = {x.link: x for x in a.contacts}
    assert merged["panda_link5"].force == pytest.approx(501.0)  # 500 + 0 + 1 N along one normal
    assert math.isinf(merged["panda_link5"].stiffness)
    np.testing.assert_allclose(merged["panda_link3"].normal, [0, 0, 1])  # normalised


def test_merging_bounds_the_count_and_keeps_the_force():
    rng = np.random.default_rng(1)
    many = [c(link=R.link_names[i % 4], p=rng.uniform(-0.2, 0.2, 3) + 0.4, n=(0, 0, 1), f=1.0, obj=f"o{i}")
            for i in range(100)]
    a = admit(many, LINKS, ContactLimits(max_contacts=16))
    assert len(a.contacts) == 4 and a.merged == 96  # per link: 100 objects are too many
    assert sum(x.force for x in a.contacts) == pytest.approx(100.0)
    assert {x.object for x in a.contacts} == {""}
    pair, merged = merge_contacts([c(n=(0, 0, 1), f=2.0, k=300.0, var=1.0), c(p=(0.4, 0, 0.5), n=(0, 1, 0), f=2.0)], 1)
    m = pair[0]
    assert merged == 1 and m.force == pytest.approx(2 * math.sqrt(2))
    np.testing.assert_allclose(m.normal, [0, 1 / math.sqrt(2), 1 / math.sqrt(2)])
    np.testing.assert_allclose(m.position, [0.35, 0.0, 0.5])
    assert math.isinf(m.stiffness) and m.object == "band_low"  # the stiffest member's stiffness
