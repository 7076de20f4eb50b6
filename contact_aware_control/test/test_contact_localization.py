"""The contact localiser (torque-only sensing) against the simulator's ground truth: the robot
file's torque sensor model (bias, noise, filter lag) feeds it, as the driver would."""
import numpy as np
import pytest

from contact_aware_common.config import load_robot
from contact_aware_common.robot_surface import RobotSurface
from contact_aware_control.contact_localization import ContactLocalizer, box_signed_distance

from closed_loop import make_sim


def test_robot_surface_follows_the_links():
    robot = load_robot("panda")
    s = RobotSurface(robot)
    assert {"panda_link7", "panda_hand", "panda_leftfinger"} <= set(s.link_names)
    P0 = s.points(robot.home)
    q = robot.home.copy()
    q[0] += 0.5  # joint 1 turns everything above the base about z
    P1 = s.points(q)
    c, si = np.cos(0.5), np.sin(0.5)
    Rz = np.array([[c, -si, 0], [si, c, 0], [0, 0, 1]])
    moved = s.point_link != s.link_names.index("panda_link0")
    np.testing.assert_allclose(P1[moved], P0[moved] @ Rz.T, atol=1e-9)
    np.testing.assert_allclose(P1[~moved], P0[~moved], atol=1e-12)


def test_box_signed_distance_and_normal():
    half = np.array([0.1, 0.2, 0.3])
    pts = np.array([[0.15, 0.0, 0.0], [0.0, -0.5, 0.0], [0.05, 0.0, 0.0], [0.2, 0.3, 0.0]])
    sd, n = box_signed_distance(pts, half)
    np.testing.assert_allclose(sd, [0.05, 0.3, -0.05, np.hypot(0.1, 0.1)])
    np.testing.assert_allclose(n[:3], [[1, 0, 0], [0, -1, 0], [1, 0, 0]])
    np.testing.assert_allclose(n[3], [np.sqrt(0.5), np.sqrt(0.5), 0])


def test_tare_takes_the_bias_and_free_space_gives_no_contact():
    sim = make_sim("two_contacts")
    loc = ContactLocalizer(sim.robot, sim.scene, tare_states=300, bias_time_constant=0.2)
    seen = []
    for _ in range(600):
        sim.step()
        seen += loc.update(sim.q, sim.external_torques())
    assert loc.tared and not seen
    np.testing.assert_allclose(loc.bias, sim.torque_bias, atol=0.03)
    # the bias drifts (temperature): tracked while the arm is in free space
    sim.torque_bias = sim.torque_bias + np.array([0.0, 0.6, 0.0, -0.4, 0.0, 0.0, 0.0])
    for _ in range(1500):
        sim.step()
        seen += loc.update(sim.q, sim.external_torques())
    np.testing.assert_allclose(loc.bias, sim.torque_bias, atol=0.03)
    assert not seen
    with pytest.raises(ValueError):
        loc.update(sim.q, np.full(7, np.nan))
    with pytest.raises(ValueError):
        loc.update(sim.q[:6], sim.external_torques())


def test_a_wall_push_is_localised_on_the_right_link_with_its_force():
    """Joint 1 sweeps the arm through a band into a rigid wall (scene two_contacts): the hand's
    push on the wall is found on the hand and the wall, with its force within 10 %, and the
    total force on the arm within 15 %, from the biased, noisy, lagging torques alone."""
    sim = make_sim("two_contacts")
    loc = ContactLocalizer(sim.robot, sim.scene)
    a = sim.robot.home.copy()
    b = a.copy()
    b[0] = 0.8
    checked = 0
    for k in range(3600):
        sim.set_command(a + (b - a) * min(1.0, max(0, k - 300) / 2500))
        sim.step()
        out = loc.update(sim.q, sim.external_torques())
        if k < 3000:
            continue
        truth = {(c.link, c.object): c.force for c in sim.contacts()}
        wall = truth.get(("panda_hand", "cabinet/wall"), 0.0)
        assert wall > 50.0  # the hand presses the wall
        found = {(c.link, c.object): c.force for c in out}
        assert abs(found.get(("panda_hand", "cabinet/wall"), 0.0) - wall) < 0.1 * wall, (found, truth)
        total = sum(truth.values())
        assert abs(sum(found.values()) - total) < 0.15 * total, (found, truth)
        checked += 1
    assert checked == 600
