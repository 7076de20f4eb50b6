"""Band model: geometry, monotonicity, gradient, and agreement with the MuJoCo band."""
import numpy as np
import pytest

from contact_aware_common.robot_model import RobotModel
from contact_aware_control.trajectory import JointTrajectory
from contact_aware_common.band_model import ABOVE, BELOW, BandModel
from contact_aware_planning.bitrrt import band_distance, state_distance
from contact_aware_planning.goal_optimization import band_length_gradient
from contact_aware_planning.planner import PlanRequest, ReachPlanner
from contact_aware_planning.validity import StateEvaluator
from contact_aware_common.config import load_robot, load_scene
from franka_sim_bridge.simulator import FrankaSim

ROBOT = load_robot("panda")
SCENE = load_scene("stowing")


def box_points(center, half=(0.05, 0.04, 0.03), n=5):
    g = [np.linspace(-h, h, n) for h in half]
    return np.array([[x, y, z] for x in g[0] for y in g[1] for z in g[2]]) + np.asarray(center)


def synthetic_band():
    return BandModel([0.5, 0.3, 0.6], [0.5, -0.3, 0.6], max_length=0.9, radius=0.0)


def base_side(bm):
    """Sign of the robot base's side of the band plane (the robot stands at the origin)."""
    return float(np.sign(bm.crossing_side(np.zeros((1, 3)))[0]))


def test_clear_band_has_anchor_distance():
    ev = StateEvaluator(ROBOT, SCENE)
    for sides in ((ABOVE, ABOVE), (BELOW, BELOW), (ABOVE, BELOW)):
        for st, b in zip(ev.band_states(ROBOT.home, sides), SCENE.bands):
            b0, b1 = SCENE.band_anchors(b, with_error=False)
            assert st.length == pytest.approx(np.linalg.norm(b1 - b0), abs=1e-12)
            assert st.contact_links == []


def test_length_grows_monotonically_as_a_link_pushes_further():
    bm = synthetic_band()
    link = np.zeros(125, int)
    lengths = []
    for depth in np.linspace(0.0, 0.2, 21):  # a box crossing the plane, lowered through the band
        pts = box_points([0.6, 0.0, 0.6 + 0.03 - depth])
        st = bm.evaluate(pts, link, ["panda_link5"], ABOVE, robot_side=base_side(bm))
        lengths.append(st.length)
    assert lengths[0] == pytest.approx(0.6)
    assert np.all(np.diff(lengths) >= -1e-12) and lengths[-1] > lengths[5] > 0.6
    # geometry: the box bottom is 0.2 below the band line, its corners 0.04 either side of the
    # middle and 0.05 behind the plane: the band wraps the bottom edge nearest to the plane
    leg = np.sqrt((0.3 - 0.04) ** 2 + 0.2 ** 2 + 0.05 ** 2)
    assert lengths[-1] == pytest.approx(2 * leg + 0.08, rel=1e-9)
    # a box on the robot's side of the plane does not touch the band
    st = bm.evaluate(box_points([0.4, 0.0, 0.5]), link, ["panda_link5"], ABOVE, robot_side=base_side(bm))
    assert st.length == pytest.approx(0.6)


def test_contact_normals_and_deformation_direction():
    bm = synthetic_band()
    st = bm.evaluate(box_points([0.6, 0.0, 0.5]), np.zeros(125, int), ["panda_link5"], ABOVE, robot_side=base_side(bm))
    assert st.contact_links == ["panda_link5", "panda_link5"]
    assert np.all(st.contact_normals[:, 2] > 0.3)        # the band pushes the robot up
    assert st.deformation[2] < -0.9                        # the band is pushed down
    st2 = bm.evaluate(box_points([0.6, 0.0, 0.7]), np.zeros(125, int), ["panda_link5"], BELOW, robot_side=base_side(bm))
    assert np.all(st2.contact_normals[:, 2] < -0.3) and st2.deformation[2] > 0.9


@pytest.fixture(scope="module")
def planner():
    return ReachPlanner(ROBOT, SCENE)


@pytest.fixture(scope="module")
def plans(planner):
    return {m: planner.plan(ROBOT.home, PlanRequest(SCENE.goal.position, SCENE.goal.orientation, mode=m, seed=0))
            for m in (ABOVE, BELOW)}


def test_gradient_matches_finite_differences(planner, plans):
    ev, rm = planner.ev, RobotModel(ROBOT)
    for r in plans.values():
        q = r.positions[-1]
        rm.update(q)
        for i, st in enumerate(ev.band_states(q, r.sides)):
            if st.deformation_length < 1e-4:
                continue
            g = band_length_gradient(rm, st)
            fd = np.zeros(7)
            for j in range(7):
                e = np.zeros(7)
                e[j] = 1e-6
                fd[j] = (ev.band_states(q + e, r.sides)[i].length - ev.band_states(q - e, r.sides)[i].length) / 2e-6
            assert np.linalg.norm(g - fd) < 0.02 * np.linalg.norm(fd) + 1e-6


def test_band_model_agrees_with_mujoco_band(plans, planner):
    """Follow each planned path in the simulator (nominal cabinet): the simulated band settles on
    the mode's side; its length and the touching links agree with the model."""
    checked = 0
    for mode, r in plans.items():
        assert r.code == 0, r.message
        sim = FrankaSim(ROBOT, SCENE, apply_pose_error=False)
        tr = JointTrajectory(r.times, r.positions)
        for k in range(int((r.times[-1] + 1.5) * 1000)):
            sim.set_command(tr(k * 1e-3))
            sim.step()
        assert not sim.unstable
        for b, st in zip(SCENE.bands, planner.ev.band_states(sim.q, r.sides)):
            L_sim = sim.band_length(b.name)
            assert abs(st.length - L_sim) < 0.1 * L_sim
            sim_contacts = [c for c in sim.contacts() if c.object == b.name]
            if st.deformation_length > 1e-3:
                checked += 1
                assert sim_contacts, f"{b.name}: the model predicts contact, the simulation has none"
                strongest = max(sim_contacts, key=lambda c: c.force).link
                assert set(st.contact_links) <= {c.link for c in sim_contacts}
                assert strongest in st.contact_links
            else:
                assert all(c.force < 0.5 for c in sim_contacts)
    assert checked >= 2


def test_distance_across_modes_is_infinite():
    q = np.zeros(7)
    assert np.isinf(band_distance([0.6], [0.7], 1, 2))
    assert band_distance([0.6], [0.7], 1, 0) == pytest.approx(0.1)
    assert band_distance([0.6], [0.7], 2, 2) == pytest.approx(0.1)
    assert np.isinf(state_distance(q, [0.6], 1, q, [0.6], 2, 4.0))
    assert state_distance(q, [0.6], 1, q + 0.1, [0.7], 1, 4.0) == pytest.approx(np.sqrt(0.07 + 4 * 0.01))


def test_the_band_load_is_the_tension_times_the_turning_in_the_band_plane():
    """A box pushed 0.2 m through a band of stiffness k: the band wraps the box's bottom edge
    (two corners, 0.04 either side of the middle, 0.05 behind the plane). Tension
    T = k (L - L_free); each corner is pressed with T |u + v| in the band's plane; the load is
    their sum. The depth of the corners (across the plane) adds nothing."""
    k, free = 800.0, 0.55
    bm = BandModel([0.5, 0.3, 0.6], [0.5, -0.3, 0.6], max_length=0.9, radius=0.0, stiffness=k, free_length=free)
    pts = box_points([0.6, 0.0, 0.6 + 0.03 - 0.2])
    st = bm.evaluate(pts, np.zeros(len(pts), int), ["panda_link5"], ABOVE, robot_side=base_side(bm))
    assert st.tension == pytest.approx(k * (st.length - free), rel=1e-12)
    a = np.array([0.26, -0.2]) / np.hypot(0.26, 0.2)   # anchor -> first corner, in the plane
    e = np.array([1.0, 0.0])                           # along the box's bottom
    assert st.load == pytest.approx(st.tension * 2 * np.linalg.norm(e - a), rel=1e-9)
    # statics of the string: the net force on the box is 2 T sin(angle of the legs), straight up
    assert st.load >= st.tension * 2 * 0.2 / np.hypot(0.26, 0.2) - 1e-9
    # without a stiffness there is no load; a band the robot does not touch has none either
    plain = BandModel([0.5, 0.3, 0.6], [0.5, -0.3, 0.6], max_length=0.9, radius=0.0)
    assert plain.evaluate(pts, np.zeros(len(pts), int), ["panda_link5"], ABOVE, robot_side=base_side(bm)).load == 0.0
    clear = bm.evaluate(box_points([0.4, 0.0, 0.5]), np.zeros(125, int), ["panda_link5"], ABOVE,
                        robot_side=base_side(bm))
    assert clear.load == 0.0 and clear.tension == pytest.approx(k * (0.6 - free))


def test_a_state_whose_band_would_press_above_the_force_limit_is_invalid():
    """The same state, valid on length, invalid on force once the band is stiff enough: the
    planner does not plan into forces the controller's bound will refuse."""
    ev = StateEvaluator(ROBOT, SCENE)
    g = SCENE.goal
    rm = RobotModel(ROBOT)
    from contact_aware_planning.ik import IKSolver, pose_se3
    rng = np.random.default_rng(0)
    sols = IKSolver(rm, max_iter=300).solutions(pose_se3(np.array(g.position), np.array(g.orientation)),
                                               [ROBOT.home], rng, attempts=40, max_solutions=8,
                                               accept=lambda q: not ev.ps.in_collision(q))
    pressed = []
    for q in sols:
        for sides in ((ABOVE, ABOVE), (BELOW, BELOW), (ABOVE, BELOW), (BELOW, ABOVE)):
            e = ev.evaluate(q, sides)
            if e.valid and max(b.load for b in e.bands) > 1.0:
                pressed.append((q, sides, max(b.load for b in e.bands)))
    assert pressed, "no goal configuration deforms a band"
    q, sides, load = pressed[0]
    assert StateEvaluator(ROBOT, SCENE, band_force_limit=load * 1.01).evaluate(q, sides).valid
    strict = StateEvaluator(ROBOT, SCENE, band_force_limit=load * 0.99).evaluate(q, sides)
    assert not strict.valid and "band force limit" in strict.reason
    with pytest.raises(ValueError):
        StateEvaluator(ROBOT, SCENE, band_force_limit=0.0)


def test_the_band_is_the_lower_convex_chain_under_the_points():
    """``lower_chain`` on random points: every point lies on or above each of the chain's
    segments (the band cuts nothing), each vertex turns the band upwards (a convex chain, no
    vertex on a chord), and its vertices are those of the points' convex hull below the anchor
    line (scipy's Qhull, as an independent reference)."""
    from scipy.spatial import ConvexHull
    from contact_aware_common.band_model import lower_chain

    rng = np.random.default_rng(3)
    for trial in range(200):
        n = int(rng.integers(1, 60))
        s = rng.uniform(0.0, 0.6, n)
        h = -rng.uniform(1e-4, 0.2, n) * (rng.uniform(size=n) < 0.7)  - 1e-5
        chain = lower_chain(s, h, 0.6)
        S = np.r_[0.0, s[chain], 0.6]
        H = np.r_[0.0, h[chain], 0.0]
        assert np.all(np.diff(S) > 0)
        for a in range(len(S) - 1):
            inside = (s > S[a]) & (s < S[a + 1])
            line = H[a] + (s[inside] - S[a]) * (H[a + 1] - H[a]) / (S[a + 1] - S[a])
            assert np.all(h[inside] >= line - 1e-9), trial
        slopes = np.diff(H) / np.diff(S)
        assert np.all(np.diff(slopes) > 0), trial
        hull = ConvexHull(np.column_stack([np.r_[0.0, 0.6, s], np.r_[0.0, 0.0, h]]))
        expected = sorted(int(v) - 2 for v in hull.vertices if v >= 2)
        assert sorted(chain.tolist()) == expected, trial


def test_the_kept_distances_give_the_clearance_of_the_points_themselves():
    """``clearance_within`` (the restricted links' clearance from the distances ``evaluate``
    kept) equals ``clearance`` on those links' points, in states near the bands of a plan in
    each mode; and the planning scene's surface points are the collision vertices where
    MuJoCo places their geoms."""
    ev = StateEvaluator(ROBOT, SCENE)
    ps = ev.ps
    planner = ReachPlanner(ROBOT, SCENE)
    near = 0
    for mode in (ABOVE, BELOW):
        r = planner.plan(ROBOT.home, PlanRequest(SCENE.goal.position, SCENE.goal.orientation, mode=mode, seed=0))
        assert r.code == 0
        sides = ev.sides_for(r.positions[-1], mode)
        for q in r.positions[::3]:
            P = ps.surface_points(q)
            g = ps._pt_geom[0]
            xmat = ps.data.geom_xmat[g].reshape(3, 3)
            first = np.flatnonzero(ps._pt_geom == g)
            np.testing.assert_allclose(P[first], ps.data.geom_xpos[g] + ps._pt_local[first] @ xmat.T, atol=1e-12)
            states = ev.band_states(q, sides)
            for bm, st, side, rs in zip(ev.bands, states, sides, ev.robot_side):
                a = bm.clearance_within(ev.restricted_points, st, side, upto=ev.clearance_horizon)
                b = bm.clearance(P[ev.restricted_points], st, side, robot_side=rs, upto=ev.clearance_horizon)
                assert a == pytest.approx(b, abs=1e-12)
                near += a < ev.clearance_horizon
    assert near > 0  # some states bring a finger within the horizon: the comparison is not vacuous
