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


def _point_candidate_localizer(links, objects, normals, q, **options):
    """A localiser of the stowing scene, tared with zero bias, whose candidates are one surface
    point per link (the points of ``links[0]`` and ``links[1]`` closest to each other, and of
    any further link the point closest to ``links[0]``'s) on ``objects`` with ``normals``; the
    candidates are not refreshed (``refresh_states`` 0)."""
    from contact_aware_common.config import load_scene
    from contact_aware_control.contact_localization import Candidate, _cone

    robot = load_robot("panda")
    loc = ContactLocalizer(robot, load_scene("stowing"), refresh_states=0, tare_states=1, **options)
    loc.update(q, np.zeros(7))  # the tare: zero bias
    S = loc.surface
    P = S.points(q)
    a = P[S.point_link == S.link_names.index(links[0])]
    b = P[S.point_link == S.link_names.index(links[1])]
    i, j = np.unravel_index(np.argmin(np.linalg.norm(a[:, None] - b[None], axis=2)), (len(a), len(b)))
    pts = [a[i], b[j]]
    for link in links[2:]:
        c = P[S.point_link == S.link_names.index(link)]
        pts.append(c[np.argmin(np.linalg.norm(c - a[i], axis=1))])
    cands = [Candidate(link, obj, S.to_local(link, p), np.asarray(n, float) / np.linalg.norm(n))
             for link, obj, p, n in zip(links, objects, pts, normals)]
    for c in cands:
        c.directions = _cone(c.normal, loc.cone_angle)
    loc.use_candidates(cands)
    return loc, pts


def _torque(loc, q, link, point, normal, force):
    """The joint torques of ``force`` (N) along ``normal`` on ``link`` at ``point`` (world)."""
    loc.model.update(q)
    return loc.model.point_jacobian(link, point).T @ (force * np.asarray(normal, float) / np.linalg.norm(normal))


def test_a_hand_contact_on_a_band_is_not_split_onto_a_finger_the_torques_cannot_tell_apart():
    """The hand and a finger are one rigid body behind joints 1-7: a band pushing the hand gives
    torques that a force on the finger a few centimetres away explains almost as well. NNLS alone
    spreads the force over both, and a finger on a band at its 2 N bound stops the arm. Pruned
    (step 3), the hand carries the force (within 10 %) and no finger contact is reported; with
    pruning off, the spread is there."""
    robot = load_robot("panda")
    q = robot.home.copy()
    n = [0.0, -1.0, 0.3]
    found = {}
    for prune in (0.5, 0.0):
        loc, pts = _point_candidate_localizer(["panda_hand", "panda_leftfinger"], ["band_low", "band_low"],
                                            [n, n], q, prune_torque=prune)
        tau = _torque(loc, q, "panda_hand", pts[0], n, 8.0) + 0.05 * np.sin(np.arange(7))  # 8 N, sensor noise
        found[prune] = {c.link: c.force for c in loc.update(q, tau)}
    assert "panda_leftfinger" not in found[0.5], found
    assert abs(found[0.5]["panda_hand"] - 8.0) < 0.8, found
    assert found[0.0].get("panda_leftfinger", 0.0) >= 1.0, found  # what the pruning removes


def test_a_force_the_pruning_moves_onto_the_other_finger_is_pruned_too():
    """Step 3 takes the reported unlikely candidates again after every drop. A hand, left finger
    and right finger candidate on one band, the torque of 3 N on the hand along z: NNLS puts it
    on the left finger; dropping that finger moves part of it onto the right finger, which was
    below ``force_threshold`` before and would stay, at the finger's 2 N bound, if the suspects
    were taken once. Pruned, the hand carries the force within 15 % and no finger is reported."""
    robot = load_robot("panda")
    q = robot.home.copy()
    n = [0.0, 0.0, 1.0]
    links = ["panda_hand", "panda_leftfinger", "panda_rightfinger"]
    found = {}
    for prune in (0.5, 0.0):
        loc, pts = _point_candidate_localizer(links, ["band_low"] * 3, [n] * 3, q, prune_torque=prune)
        tau = _torque(loc, q, "panda_hand", pts[0], n, 3.0) + 0.05 * np.sin(np.arange(7))
        found[prune] = {c.link: c.force for c in loc.update(q, tau)}
    assert found[0.0].get("panda_leftfinger", 0.0) >= 1.0, found  # NNLS alone: on a finger
    assert not {"panda_leftfinger", "panda_rightfinger"} & set(found[0.5]), found
    assert abs(found[0.5]["panda_hand"] - 3.0) < 0.45, found


def test_a_finger_band_contact_is_reported_on_the_hand_it_moves_rigidly_with():
    """Step 5: a band contact that only a finger's candidate explains (here the only candidate
    besides link 4) is published on the hand, the link of ``band_contact_links`` behind the same
    joint, at the finger's point and with its force; without the merge it stays the finger's. A
    finger's contact on a cabinet part keeps the finger's name."""
    robot = load_robot("panda")
    q = robot.home.copy()
    n = [0.0, -1.0, 0.3]
    for merge in (True, False):
        loc, pts = _point_candidate_localizer(["panda_link4", "panda_leftfinger"], ["band_high", "band_low"],
                                            [[1.0, 0.0, 0.0], n], q, merge_rigid_links=merge)
        found = loc.update(q, _torque(loc, q, "panda_leftfinger", pts[1], n, 4.0))
        assert len(found) == 1 and abs(found[0].force - 4.0) < 0.4, found
        assert found[0].link == ("panda_hand" if merge else "panda_leftfinger"), found
        assert np.linalg.norm(found[0].position - pts[1]) < 1e-9
    loc, pts = _point_candidate_localizer(["panda_link4", "panda_leftfinger"], ["band_high", "cabinet/bay_floor"],
                                        [[1.0, 0.0, 0.0], [0.0, 0.0, 1.0]], q, merge_rigid_links=True)
    found = loc.update(q, _torque(loc, q, "panda_leftfinger", pts[1], [0.0, 0.0, 1.0], 4.0))
    assert [c.link for c in found] == ["panda_leftfinger"], found


def test_a_band_is_not_locked_to_the_side_that_first_carried_its_force():
    """The arm through a band (scene two_contacts, joint 1 turned 0.3 rad): the band model's
    ABOVE wrap puts a candidate on link 5, its BELOW wrap one on the hand. After 20 states with
    the force on link 5's, both sides' candidates are still offered, and a force on the hand is
    then found on the hand within 15 %, with nothing left on link 5."""
    from contact_aware_common.band_model import ABOVE, BELOW

    sim = make_sim("two_contacts")
    q = sim.robot.home.copy()
    q[0] += 0.3
    loc = ContactLocalizer(sim.robot, sim.scene, refresh_states=1, tare_states=1)
    loc.update(q, np.zeros(7))  # the tare: zero bias
    band = {(c.link, c.side): c for c in loc.candidates if c.object == "band"}
    assert {("panda_link5", ABOVE), ("panda_hand", BELOW)} <= set(band), sorted(band)

    def push(link, side, force):
        c = band[(link, side)]
        loc.model.update(q)
        M = loc.model.frame_pose(loc.model.frame_id(link))
        return _torque(loc, q, link, M.rotation @ c.local + M.translation, c.normal, force)

    for _ in range(20):
        found = {c.link: c.force for c in loc.update(q, push("panda_link5", ABOVE, 6.0))}
    assert abs(found.get("panda_link5", 0.0) - 6.0) < 0.9, found
    assert {c.side for c in loc.candidates if c.object == "band"} == {ABOVE, BELOW}
    found = {c.link: c.force for c in loc.update(q, push("panda_hand", BELOW, 6.0))}
    assert abs(found.get("panda_hand", 0.0) - 6.0) < 0.9 and "panda_link5" not in found, found


def test_pruning_keeps_two_contacts_the_torques_tell_apart():
    """Two real contacts whose torques differ (link 4 and the hand, on the two bands) both stay,
    each with its force within 15 %."""
    robot = load_robot("panda")
    q = robot.home.copy()
    n4, nh = [1.0, 0.0, 0.0], [0.0, -1.0, 0.0]
    loc, pts = _point_candidate_localizer(["panda_link4", "panda_hand"], ["band_high", "band_low"], [n4, nh], q)
    tau = _torque(loc, q, "panda_link4", pts[0], n4, 6.0) + _torque(loc, q, "panda_hand", pts[1], nh, 5.0)
    found = {c.link: c.force for c in loc.update(q, tau)}
    assert abs(found.get("panda_link4", 0.0) - 6.0) < 0.9 and abs(found.get("panda_hand", 0.0) - 5.0) < 0.75, found


def test_the_warm_started_active_set_gives_scipys_nnls_solution():
    """``_nnls`` starts the active set from the last solution's support (``_active_set``): on
    drifting problems, as from state to state, columns enter and leave the support, and every
    solution is scipy's NNLS's within 1e-9 N. From a wrong guess it still finds the solution,
    or hands over to scipy (None) after its step budget."""
    from scipy.optimize import nnls
    sim = make_sim("two_contacts")
    loc = ContactLocalizer(sim.robot, sim.scene)
    rng = np.random.default_rng(3)
    A = rng.normal(size=(7, 20))
    r = A[:, :4] @ np.array([3.0, 1.0, 0.5, 2.0])
    ids = loc._ids([("link", "object", 0, 0, j) for j in range(20)])
    changed = warm = 0

    def scipy_nnls(A_k, r_k):
        m = A_k.shape[1]
        return nnls(np.vstack([A_k, np.sqrt(loc.rho) * np.eye(m)]), np.concatenate([r_k, np.zeros(m)]))[0]

    for k in range(300):
        A_k = A + 0.05 * np.sin(0.05 * k + np.arange(20))  # the candidates' columns drift
        r_k = r + 0.8 * np.sin(0.02 * k + np.arange(7))
        guess = loc._support_mask(None, ids)
        ref = scipy_nnls(A_k, r_k)
        if guess is not None:
            f = loc._active_set(A_k, r_k, guess)
            warm += f is not None
            changed += f is not None and not np.array_equal(guess, ref > 0)
            if f is not None:
                np.testing.assert_allclose(f, ref, atol=1e-9)
        np.testing.assert_allclose(loc._nnls(A_k, r_k, ids), ref, atol=1e-9)
    assert warm > 250 and changed > 5, (warm, changed)
    # from a far guess (every column, or none): the solution or a hand-over, never another answer
    for guess in (np.ones(20, bool), np.zeros(20, bool)):
        f = loc._active_set(A, r, guess)
        assert f is None or np.allclose(f, scipy_nnls(A, r), atol=1e-9)
    with pytest.raises(ValueError):
        ContactLocalizer(sim.robot, sim.scene, regularization=0.0)


def _localizer_near(specs, q, near, **options):
    """A localiser of the stowing scene, tared with zero bias, whose candidates are ``specs``
    (link, object, normal): each the surface point of its link nearest to the world point
    ``near``; not refreshed (``refresh_states`` 0)."""
    from contact_aware_common.config import load_scene
    from contact_aware_control.contact_localization import Candidate, _cone

    loc = ContactLocalizer(load_robot("panda"), load_scene("stowing"), refresh_states=0, tare_states=1, **options)
    loc.update(q, np.zeros(7))
    S = loc.surface
    P = S.points(q)
    cands, pts = [], []
    for slot_of, (link, obj, n) in enumerate(specs):
        on = P[S.point_link == S.link_names.index(link)]
        p = on[np.argmin(np.linalg.norm(on - near, axis=1))]
        slot = sum(1 for l, o, _ in specs[:slot_of] if (l, o) == (link, obj))
        c = Candidate(link, obj, S.to_local(link, p), np.asarray(n, float) / np.linalg.norm(n), slot=slot)
        c.directions = _cone(c.normal, loc.cone_angle)
        cands.append(c)
        pts.append(p)
    loc.use_candidates(cands)
    return loc, pts


BAND_NEAR_THE_HAND = [("panda_link5", "band_low", [0.0, -1.0, 0.3]), ("panda_link6", "band_low", [0.0, -1.0, 0.3]),
                      ("panda_link7", "band_low", [0.0, -1.0, 0.3]), ("panda_hand", "band_low", [0.0, -1.0, 0.3]),
                      ("panda_leftfinger", "band_low", [0.0, -1.0, 0.3]), ("panda_link4", "band_high", [1.0, 0.0, 0.0])]


def _hand_point(q):
    m = load_robot("panda")
    from contact_aware_common.robot_model import RobotModel
    rm = RobotModel(m)
    rm.update(q)
    return rm.frame_pose(rm.frame_id("panda_hand")).translation


def test_the_particle_filter_finds_the_one_contact_that_nnls_spreads_over_its_neighbours():
    """A band pushes the hand (6 N): with candidates on links 5, 6, 7, the hand and a finger
    near it, NNLS over all of them spreads the torque over several links (the controller would
    bound links that touch nothing and see less force on the hand). The particle filter's
    contact sets settle on the hand alone within 200 states: no other link above 1 N, the
    hand's force within 10 %."""
    q = load_robot("panda").home.copy()
    near = _hand_point(q) + np.array([0.0, 0.0, -0.03])
    n = np.array([0.0, -1.0, 0.3])
    spread, _ = _localizer_near(BAND_NEAR_THE_HAND, q, near, prune_torque=0.0)
    loc, pts = _localizer_near(BAND_NEAR_THE_HAND, q, near, particle_filter={})
    tau = _torque(loc, q, "panda_hand", pts[3], n, 6.0)
    noise = np.random.default_rng(3)
    assert len([c for c in spread.update(q, tau) if c.force >= 1.0]) >= 2  # what the filter removes
    for k in range(200):
        found = loc.update(q, tau + 0.02 * noise.standard_normal(7))
    assert [c.link for c in found] == ["panda_hand"], found
    assert abs(found[0].force - 6.0) < 0.6, found


def test_the_particle_filter_keeps_two_contacts_and_follows_a_contact_that_moves():
    """Two contacts the torques tell apart (link 4 on one band, the hand on the other) are both
    found, each within 15 %; when the hand's contact moves to link 6, the filter's set follows
    within 200 states."""
    q = load_robot("panda").home.copy()
    near = _hand_point(q) + np.array([0.0, 0.0, -0.03])
    loc, pts = _localizer_near(BAND_NEAR_THE_HAND, q, near, particle_filter={})
    n4, nb = [1.0, 0.0, 0.0], [0.0, -1.0, 0.3]
    tau = _torque(loc, q, "panda_link4", pts[5], n4, 6.0) + _torque(loc, q, "panda_hand", pts[3], nb, 5.0)
    for _ in range(200):
        found = {c.link: c.force for c in loc.update(q, tau)}
    assert set(found) == {"panda_link4", "panda_hand"}, found
    assert abs(found["panda_link4"] - 6.0) < 0.9 and abs(found["panda_hand"] - 5.0) < 0.75, found
    tau = _torque(loc, q, "panda_link4", pts[5], n4, 6.0) + _torque(loc, q, "panda_link6", pts[1], nb, 5.0)
    for _ in range(200):
        found = {c.link: c.force for c in loc.update(q, tau)}
    assert set(found) == {"panda_link4", "panda_link6"}, found
    assert abs(found["panda_link6"] - 5.0) < 0.75, found


def test_the_particle_filter_refuses_bad_options():
    from contact_aware_control.contact_particle_filter import ContactParticleFilter

    for bad in ({"particles": 0}, {"sigma": 0.0}, {"move_probability": 1.5}, {"filter_states": 0},
                {"contact_torque": -1.0}):
        with pytest.raises(ValueError):
            ContactParticleFilter(**bad)
    with pytest.raises(ValueError):
        ContactLocalizer(load_robot("panda"), __import__("contact_aware_common.config", fromlist=["x"]).load_scene("stowing"),
                         candidate_points=0)
