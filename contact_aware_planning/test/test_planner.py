"""Contact-aware reach planning in the stowing scene (ROS-free): success in both modes, valid
paths, goal optimisation, error codes, cancel, determinism."""
import math

import numpy as np
import pytest

from contact_aware_common.band_model import ABOVE, BELOW, NO_CONTACT
from contact_aware_planning.goal_optimization import optimize_goal
from contact_aware_planning.ik import pose_se3
from contact_aware_planning.planner import (ANY, CANCELED, INVALID_GOAL, NO_IK, NO_PATH, SUCCESS, TIMEOUT,
                                            PlanRequest, ReachPlanner)
from contact_aware_planning.postprocess import densify
from contact_aware_common.config import load_robot, load_scene

ROBOT = load_robot("panda")
SCENE = load_scene("stowing")


@pytest.fixture(scope="module")
def planner():
    return ReachPlanner(ROBOT, SCENE)


def request(mode, seed, **kw):
    return PlanRequest(SCENE.goal.position, SCENE.goal.orientation, mode=mode, seed=seed,
                       time_limit=kw.pop("time_limit", 10.0), **kw)


def check_path(planner, r):
    ev = planner.ev
    states = densify(list(r.positions), 0.01)  # finer than the planner's checking resolution
    prev = None
    for q in states:
        e = ev.evaluate(q, r.sides)
        assert e.valid, e.reason
        assert not ev.ps.in_collision(q)
        for st in e.bands:
            assert st.length <= st.max_length
            if st.deformation_length > ev.graze:
                assert set(st.contact_links) <= set(ROBOT.band_contact_links)
        if prev is not None:  # the band state changes continuously: no switch of side (mode)
            assert np.all(np.abs(e.lengths - prev) < 0.05)
        prev = e.lengths
    # the planner's final-path check holds on what it returns (a far link joining a band)
    from contact_aware_planning.ompl_objects import band_aware_space_information
    _, _, motion = band_aware_space_information(planner.space, ev, r.sides, no_contact=r.mode == NO_CONTACT,
                                                resolution=planner.params.resolution)
    assert motion.first_invalid_motion(r.path) == -1
    # end effector at the goal
    p = ev.ps.ee_position(r.positions[-1])
    assert np.linalg.norm(p - SCENE.goal.position) < 1e-3
    # timing within the joint velocity limits
    dt = np.diff(r.times)
    v = np.abs(np.diff(r.positions, axis=0)) / dt[:, None]
    assert np.all(v <= ROBOT.dq_max + 1e-9) and np.all(dt > 0)
    np.testing.assert_allclose(r.positions[0], ROBOT.home)


@pytest.mark.parametrize("mode", [ABOVE, BELOW])
def test_reaches_goal_behind_bands_in_both_modes_for_ten_seeds(planner, mode):
    # A generous time limit keeps the test independent of the machine's speed; the 10 s figure
    # is measured by the benchmark (python -m contact_aware_planning.benchmark).
    for seed in range(10):
        r = planner.plan(ROBOT.home, request(mode, seed, time_limit=60.0))
        assert r.code == SUCCESS, (seed, r.message)
        assert r.mode == mode
        # the bands the goal crosses are on the mode's side, and the goal deforms a band
        assert mode in r.sides and r.goal_cost > 0
        check_path(planner, r)


def test_goal_optimisation_lowers_band_stretch(planner):
    target = pose_se3(SCENE.goal.position, SCENE.goal.orientation)
    rng = np.random.default_rng(3)
    seeds = [np.array([0, a, 0, b, 0, c, 0.785]) for a, b, c in ((0.1, -2.0, 3.5), (0.3, -1.6, 3.2))]
    sols = planner.ik.solutions(target, seeds, rng, attempts=40, max_solutions=8,
                                accept=lambda q: not planner.ev.ps.in_collision(q))
    lowered = 0
    for q in sols:
        for mode in (ABOVE, BELOW):
            sides = planner.ev.sides_for(q, mode)
            e = planner.ev.evaluate(q, sides)
            if not e.valid or e.cost < 1e-4:
                continue
            q_opt, hist = optimize_goal(q, planner.ev, planner.rm, planner.ik, target, sides)
            e_opt = planner.ev.evaluate(q_opt, sides)
            assert e_opt.valid and e_opt.cost <= e.cost + 1e-12
            assert np.linalg.norm(planner.ev.ps.ee_position(q_opt) - SCENE.goal.position) < 1e-3
            if e_opt.max_stretch < e.max_stretch - 1e-3:
                lowered += 1
    assert lowered >= 1


def test_any_mode_returns_a_mode_that_contacts_no_more_than_needed(planner):
    r = planner.plan(ROBOT.home, request(ANY, 0))
    assert r.code == SUCCESS and r.mode in (ABOVE, BELOW)
    check_path(planner, r)


def test_no_contact_mode_is_impossible_for_this_goal(planner):
    r = planner.plan(ROBOT.home, request(NO_CONTACT, 0))
    assert r.code == NO_PATH and "mode" in r.message


@pytest.mark.parametrize("kw, code, text", [
    ({"position": np.array([np.nan, 0.0, 0.5])}, INVALID_GOAL, "NaN"),
    ({"orientation": np.array([0.0, 0.0, 0.0, 3.0])}, INVALID_GOAL, "unit quaternion"),
    ({"joint_goal": np.zeros(6)}, INVALID_GOAL, "6 values"),
    ({"joint_goal": np.full(7, 3.5)}, INVALID_GOAL, "outside the joint limits"),
    ({"position": np.array([2.0, 0.0, 0.5])}, NO_IK, "inverse-kinematics"),
])
def test_bad_goals(planner, kw, code, text):
    req = request(ANY, 0, time_limit=2.0)
    for k, v in kw.items():
        setattr(req, k, v)
    r = planner.plan(ROBOT.home, req)
    assert r.code == code and text in r.message, r.message


def test_a_timeout_says_why(planner):
    """A plan out of time is TIMEOUT, and its message says where the time ran out: before a
    mode's search began, or within the mode's share (no path found, or one found and not
    checked in time)."""
    r = planner.plan(ROBOT.home, request(BELOW, 0, time_limit=1e-3))
    assert r.code == TIMEOUT and "ended before every mode was searched" in r.message, r.message
    r = planner.plan(ROBOT.home, request(BELOW, 0, time_limit=r.planning_time + 0.05))
    assert r.code == TIMEOUT, r.message
    assert ("mode 2: no path found within the mode's share" in r.message
            or "mode 2: a path was found, but its final check did not finish" in r.message
            or "ended before every mode was searched" in r.message), r.message


def test_cancel_stops_planning(planner):
    calls = {"n": 0}

    def cancelled():
        calls["n"] += 1
        return calls["n"] > 3

    r = planner.plan(ROBOT.home, request(BELOW, 1, time_limit=30.0), cancelled=cancelled)
    assert r.code == CANCELED and r.planning_time < 5.0


def test_deterministic_for_a_seed(planner):
    # a generous time limit: the result of a seed must not depend on the machine's load
    a = planner.plan(ROBOT.home, request(ABOVE, 4, time_limit=40.0))
    b = ReachPlanner(ROBOT, SCENE).plan(ROBOT.home, request(ABOVE, 4, time_limit=40.0))  # a fresh planner
    assert a.code == b.code == SUCCESS and a.iterations == b.iterations
    # the same path, to rounding. numpy's reductions may differ in the last bits with the
    # arrays' memory alignment; where such a difference moves a state across the edge of a
    # band's contact, the transition timing inserts a sample more or less, so the timed
    # trajectories are compared by their duration
    assert len(a.path) == len(b.path)
    np.testing.assert_allclose(np.array(a.path), np.array(b.path), atol=1e-9)
    assert a.times[-1] == pytest.approx(b.times[-1], rel=1e-2)


def test_impact_safe_timing_slows_only_points_that_may_touch_the_real_cabinet():
    """The wrist's motion into the front edge of a bay ceiling: where a surface point lies
    within the cabinet's pose uncertainty, no point moves faster than f_max / Z; elsewhere the
    joint-speed timing is kept."""
    from pathlib import Path

    from contact_aware_planning.postprocess import impact_safe_timing, impact_speed, time_parameterize

    scene = load_scene(str(Path(__file__).resolve().parents[2] / "test" / "scenes" / "cabinet_low.yaml"))
    pl = ReachPlanner(ROBOT, scene, impact_force=15.0)
    assert pl.v_impact == pytest.approx(impact_speed(15.0, 1100.0)) and 0.005 < pl.v_impact < 0.05
    a = ROBOT.home.copy()
    b = a.copy()
    b[1], b[3] = 0.3, -2.0
    t0, p0, _ = time_parameterize([a, b], ROBOT.dq_max, 0.2)
    t, p, v = impact_safe_timing(t0, p0, pl.near_displacement, pl.v_impact)
    assert t[-1] > 3 * t0[-1]  # slowed where it matters ...
    np.testing.assert_allclose(p[-1], b)
    near_pieces = far_pieces = 0
    for k in range(len(p) - 1):
        disp = pl.near_displacement(p[k], p[k + 1])
        dt = t[k + 1] - t[k]
        assert disp <= pl.v_impact * dt * (1 + 1e-9)
        if disp > 0:
            near_pieces += 1
        else:
            far_pieces += 1
            # ... and nowhere else: a piece with no point near the cabinet keeps the joint-speed timing
            assert dt == pytest.approx(t0[-1] / (len(p) - 1), rel=1e-6)
    assert near_pieces > 0 and far_pieces > 0
    assert np.all(np.abs(v) <= ROBOT.dq_max * 0.2 + 1e-9)


def test_timing_past_its_deadline_is_from_the_kinematics_and_never_faster():
    """The pieces the timing reaches after its deadline (a plan's time limit) are timed so that
    no robot point moves faster than the slowest limit: never faster than the full timing."""
    from pathlib import Path

    from contact_aware_planning.postprocess import speed_limited_timing, time_parameterize

    scene = load_scene(str(Path(__file__).resolve().parents[2] / "test" / "scenes" / "cabinet_low.yaml"))
    pl = ReachPlanner(ROBOT, scene, impact_force=15.0)
    a = ROBOT.home.copy()
    b = a.copy()
    b[1], b[3] = 0.3, -2.0
    t0, p0, _ = time_parameterize([a, b], ROBOT.dq_max, 0.2)
    limits = [(pl.near_displacement, pl.v_impact)]
    t, p, _ = speed_limited_timing(t0, p0, limits)
    tl, pl_, _ = speed_limited_timing(t0, p0, limits, deadline=0.0, bound=pl.surface_displacement)
    assert len(pl_) == len(p)
    np.testing.assert_allclose(pl_, p)
    slower = 0
    for k in range(len(p) - 1):
        dt, dt_late = t[k + 1] - t[k], tl[k + 1] - tl[k]
        assert dt_late >= dt * (1 - 1e-9)
        assert pl.surface_displacement(pl_[k], pl_[k + 1]) <= pl.v_impact * dt_late * (1 + 1e-9)
        slower += dt_late > dt * 1.01
    assert slower > 0  # the pieces far from the cabinet are slowed too


def test_band_link_transitions_are_slowed(planner):
    """Wherever the band model's set of touching links changes along the timed path, the links
    that gain or lose the band move no faster than ``v_transition`` (postprocess.transition_speed)."""
    from contact_aware_planning.postprocess import transition_speed

    k_band = max(b.stiffness for b in SCENE.bands)
    assert planner.v_transition == pytest.approx(transition_speed(10.0, k_band, 0.003))
    r = planner.plan(ROBOT.home, request(BELOW, 0, time_limit=60.0))
    assert r.code == SUCCESS, r.message
    bands = lambda q: planner.ev.band_states(q, r.sides)  # noqa: E731
    changes = 0
    for k in range(len(r.positions) - 1):
        a, b = r.positions[k], r.positions[k + 1]
        for p, q in zip(densify([a, b], 0.01)[:-1], densify([a, b], 0.01)[1:]):
            d = planner.transition_displacement(bands, p, q)
            if d > 0:
                changes += 1
                # the piece's share of its segment's time
                share = (r.times[k + 1] - r.times[k]) / (len(densify([a, b], 0.01)) - 1)
                assert d <= planner.v_transition * share * (1 + 1e-6) + 1e-9
    assert changes > 0  # the band does move from link to link on this path


@pytest.mark.parametrize("mode", [ABOVE, BELOW])
def test_ompl_rrtconnect_on_the_band_aware_objects_gives_a_valid_band_path(planner, mode):
    """OMPL's own RRTConnect, given the space information with the band-aware validity checker
    and motion validator (ompl_objects), plans a path the band model accepts for the mode's
    sides; with a validity checker that accepts every state (the objects left out), RRTConnect
    finds paths the band passes through (benchmark: 'bands ignored')."""
    from contact_aware_planning.benchmark import band_check_of_path, rrtconnect_band_aware
    from contact_aware_planning.ompl_objects import BandDeformationObjective, band_aware_space_information

    cands, _ = planner.goal_candidates(ROBOT.home, request(mode, 0), np.random.default_rng(0))
    q_goal = cands[mode][0][0]
    sides = planner.ev.sides_for(q_goal, mode)
    si, checker, motion = band_aware_space_information(planner.space, planner.ev, sides, no_contact=False,
                                                       resolution=planner.params.resolution)
    verdicts = []
    for _ in range(3):
        path, _ = rrtconnect_band_aware(planner, ROBOT.home, q_goal, mode, 20.0)
        if path is None:
            continue
        # the search's motions may hide a far link joining the band (about 1 path in 130 in mode
        # ABOVE, README "Known weaknesses"); the planner's final-path check refuses those, and
        # every path it accepts is a valid band path
        if motion.first_invalid_motion(path) >= 0:
            continue
        verdicts.append(band_check_of_path(planner.ev, path))
        assert verdicts[-1] == "ok", verdicts
        for q in densify(path, 0.01):
            assert planner.ev.evaluate(q, sides).valid
    assert len(verdicts) >= 2
    # the objects agree with the evaluator they wrap
    for q in (ROBOT.home, q_goal):
        s = _state(si, q)
        e = planner.ev.evaluate(q, sides)
        assert checker.isValid(s) == e.valid
        assert BandDeformationObjective(si, checker).stateCost(s).value() == pytest.approx(e.cost)
    rng = np.random.default_rng(0)
    q_bad = next(q for q in (rng.uniform(ROBOT.q_min, ROBOT.q_max) for _ in range(1000))
                 if planner.ev.ps.in_collision(q))  # a state in collision with the cabinet
    assert not checker.isValid(_state(si, q_bad))
    assert not motion.check(ROBOT.home, q_bad)[0]



def test_the_motion_validator_sees_a_band_caught_on_a_corner_between_its_checked_states(planner):
    """Two motions from an OMPL RRTConnect path (band sides ABOVE, BELOW). On the first the band
    of the lower side starts touching the hand: its length steps by about 1 mm within 1 mrad, a
    contact's onset, and the motion is valid. On the second the band goes from no contact to
    link 6 by way of a corner of the hand, caught for about 4 mrad at 3.5 cm more length; the
    validator's states 0.02 rad apart see only no contact and link 6 (on the old validator the
    motion passed, and the test above failed on that path one run in 40)."""
    from contact_aware_planning.ompl_objects import band_aware_space_information

    sides = (ABOVE, BELOW)
    _, _, motion = band_aware_space_information(planner.space, planner.ev, sides, no_contact=False,
                                                resolution=planner.params.resolution)
    onset = (np.array([0.658264, -0.682267, -0.446387, -2.187807, 0.183099, 2.151366, 0.373705]),
             np.array([0.735927, -0.673377, -0.511628, -2.15979, 0.219546, 2.236073, 0.320374]))
    caught = (np.array([1.581722, -0.510781, -1.318693, -1.790817, 0.418184, 3.265199, -0.564027]),
              np.array([1.665149, -0.555682, -1.404114, -1.823825, 0.481017, 3.262016, -0.529683]))
    ev = planner.ev
    lengths = [ev.evaluate(q, sides).lengths[0] for q in densify(list(caught), 0.001)]
    assert np.max(np.abs(np.diff(lengths))) > 0.02  # the jump is there, between fine states
    assert motion.check(*onset)[0]
    assert not motion.check(*caught)[0]
    assert not motion.check(caught[1], caught[0])[0]

def test_the_final_path_check_sees_a_far_link_join_the_band_between_checked_states(planner):
    """A motion of an OMPL RRTConnect path on the band-aware objects (mode ABOVE, 1 of 400
    unseeded runs): the band is on link 6 at the validator's checked states 0.02 rad apart, and
    in between link 7 joins it for 7.5 mrad, its point 8 cm out of the band's plane, a 2.2 cm
    jump of the length within 0.5 mrad. The search's check passes it (the gap of README "Known
    weaknesses"); the final-path check (``first_invalid_motion``, used by the planner on every
    path it returns) refuses it in both directions."""
    from contact_aware_planning.ompl_objects import band_aware_space_information

    sides = (ABOVE, BELOW)
    _, _, motion = band_aware_space_information(planner.space, planner.ev, sides, no_contact=False,
                                                resolution=planner.params.resolution)
    a = np.array([2.006232, -0.565364, -1.316924, -1.696285, 0.866396, 3.616505, -0.485517])
    b = np.array([2.03388, -0.566887, -1.449071, -1.715391, 0.821549, 3.652965, -0.46175])
    evs = [planner.ev.evaluate(q, sides) for q in densify([a, b], 5e-4)]
    assert all(e.valid for e in evs)
    lengths = np.array([e.lengths[0] for e in evs])
    assert np.max(np.abs(np.diff(lengths))) > 0.02                    # the jump, between fine states
    assert any("panda_link7" in e.bands[0].contact_links for e in evs)
    k = int(np.ceil(np.linalg.norm(b - a) / planner.params.resolution))
    for i in range(k + 1):                                            # not at the checked states
        assert "panda_link7" not in planner.ev.evaluate(a + (b - a) * i / k, sides).bands[0].contact_links
    assert motion.check(a, b)[0]                                      # the search's check: the gap
    assert motion.first_invalid_motion([a, b]) == 0
    assert motion.first_invalid_motion([b, a]) == 0
    assert motion.first_invalid_motion([a, a + 0.01 * (b - a)]) == -1  # before link 7 comes near
    # with the planner's time limit: a path not checked by its deadline is no verdict (None),
    # neither valid nor refused; a deadline not yet reached changes nothing
    import time
    assert motion.first_invalid_motion([a, a + 0.01 * (b - a)], deadline=time.perf_counter() - 1.0) is None
    assert motion.first_invalid_motion([a, b], deadline=time.perf_counter() + 60.0) == 0
    # the deadline holds within a motion: the refused motion's check (tens of state evaluations
    # on fresh caches, its 1 mrad bisection) stops at a deadline 1 ms away, with no verdict
    _, _, fresh = band_aware_space_information(planner.space, planner.ev, sides, no_contact=False,
                                               resolution=planner.params.resolution)
    n0 = planner.ev.evaluations
    assert fresh.first_invalid_motion([a, b], deadline=time.perf_counter() + 1e-3) is None
    n1 = planner.ev.evaluations
    assert fresh.deadline is None
    assert fresh.first_invalid_motion([a, b]) == 0
    assert n1 - n0 < 0.5 * (planner.ev.evaluations - n0)



def test_a_mode_searches_on_after_the_final_check_refuses_its_path(tmp_path):
    """Variant 20 of the trials' seed 1 (bands 67 and 182 N/m, lower band at 0.642 m, the goal
    2.3 cm nearer, 0.5 cm right and 3.4 cm lower, f_max 20 N, mode ABOVE, planner seed 5371).
    The first search's path, and its shortcut, fail the final-path check: a band's length jumps
    between the search's checked states. In the planner node of the trials this ended the mode
    (NO_PATH, "the path found fails the final check"); the planner now searches again with the
    next seed within the mode's budget and returns a path that passes the check."""
    import yaml
    from contact_aware_common.config import resolve_config_file
    from contact_aware_planning.ompl_objects import band_aware_space_information

    base = yaml.safe_load(open(resolve_config_file("stowing", "scenes")))
    sc = base["scene"]
    variant = {"band_low": (67.085, 0.91053, 0.641875), "band_high": (181.595, 0.95870, 0.785743)}
    for b in sc["bands"]:
        k, rest, height = variant[b["name"]]
        b["start"][2] = b["end"][2] = height
        b["stiffness"] = k
        b["rest_length"] = rest * float(np.linalg.norm(np.subtract(b["end"], b["start"])))
    sc["goal"]["position"] = [p + d for p, d in zip(sc["goal"]["position"], (-0.02321, -0.00545, -0.03355))]
    (tmp_path / "variant.yaml").write_text(yaml.safe_dump(base))
    scene = load_scene(str(tmp_path / "variant.yaml"))
    planner = ReachPlanner(ROBOT, scene, velocity_scale=0.2, collision_margin=0.03, impact_force=20.0,
                           band_force_limit=20.0)   # the demo's planner parameters at f_max 20 N
    r = planner.plan(ROBOT.home, PlanRequest(scene.goal.position, scene.goal.orientation, mode=ABOVE,
                                             seed=5371, time_limit=90.0))
    assert r.code == SUCCESS, r.message
    assert r.refused_paths >= 1          # the first search's path was refused, and the mode went on
    _, _, motion = band_aware_space_information(planner.space, planner.ev, r.sides, no_contact=False,
                                                resolution=planner.params.resolution)
    assert motion.first_invalid_motion(r.path) == -1
    assert np.linalg.norm(planner.ev.ps.ee_position(r.positions[-1]) - scene.goal.position) < 1e-3

def _state(si, q):
    s = si.allocState()
    for i in range(len(q)):
        s[i] = float(q[i])
    return s


def test_shortcutting_shortens_a_detour_and_stops_at_its_deadline():
    """postprocess.shortcut: a valid shortcut of a zig-zag is taken; with its deadline passed it
    returns the path as it was (the planner's time limit covers the shortcutting)."""
    import time

    from contact_aware_planning.postprocess import shortcut

    path = [np.array([0.0, 0.0]), np.array([1.0, 1.0]), np.array([2.0, 0.0]), np.array([3.0, 1.0])]
    always = lambda a, b: (True, 0.0)  # noqa: E731
    flat = lambda q: 0.0  # noqa: E731
    short = shortcut(path, always, flat, np.random.default_rng(0), iterations=50)
    assert len(short) < len(path)
    np.testing.assert_array_equal(short[0], path[0])
    np.testing.assert_array_equal(short[-1], path[-1])
    late = shortcut(path, always, flat, np.random.default_rng(0), iterations=50,
                    deadline=time.perf_counter() - 1.0)
    assert len(late) == len(path)
    # a motion refused once is not checked again: of the 50 random pairs of these 4 states,
    # the three pairs that skip a state are each checked at most once
    calls = []

    def never(a, b):
        calls.append((a.tobytes(), b.tobytes()))
        return False, math.inf
    kept = shortcut(path, never, flat, np.random.default_rng(0), iterations=50)
    assert [q.tolist() for q in kept] == [q.tolist() for q in path]
    assert 0 < len(calls) == len(set(calls)) <= 3


def test_the_grown_cabinet_meets_what_lies_within_the_uncertainty_of_a_box():
    """A robot geom is 'near' (may touch the real cabinet) exactly when MuJoCo's own distance
    from it to a nominal box is under the inflation: the check once grew the boxes in the
    compiled model, whose broadphase kept the nominal bounding volumes, and met nothing
    outside the nominal boxes (a finger 1 cm in front of the bay floor went unslowed)."""
    import mujoco

    from contact_aware_planning.planning_scene import PlanningScene

    ps = PlanningScene(ROBOT, SCENE)
    m, d = ps.model, ps.data
    a = ROBOT.home.copy()
    b = a.copy()
    b[1], b[3] = 0.3, -2.0   # the wrist towards the front of the bay
    checked = 0
    for s in np.linspace(0.0, 1.0, 21):
        q = a + s * (b - a)
        ps.set_q(q)
        dist = min(mujoco.mj_geomDistance(m, d, int(g), int(o), 0.5, None)
                   for g in ps.sm.geom_link for o in ps.sm.geom_object)
        if not 0.015 < dist < 0.2:
            continue  # in contact, or too far for either inflation
        inside = dist / np.sqrt(3) * 0.9   # a cube of this half-size fits in the distance
        assert ps.geoms_touching_grown_cabinet(q, (inside,) * 3).size == 0, (s, dist)
        assert ps.geoms_touching_grown_cabinet(q, (dist * 1.2,) * 3).size > 0, (s, dist)
        checked += 1
    assert checked >= 3


def test_the_collision_margin_counts_in_the_compiled_model():
    """``in_collision`` sets the collision margin on the compiled model (geom_margin), as the
    grown cabinet once set its sizes. MuJoCo's broadphase honours a margin at run time: a robot
    closer to a nominal box than the margin, by MuJoCo's own distance, is in collision; one
    farther is not."""
    import mujoco

    from contact_aware_planning.planning_scene import PlanningScene

    margin = 0.005
    ps, probe = PlanningScene(ROBOT, SCENE, collision_margin=margin), PlanningScene(ROBOT, SCENE, collision_margin=0.0)
    m, d = probe.model, probe.data
    a = ROBOT.home.copy()
    b = a.copy()
    b[1], b[3] = 0.3, -2.0   # the wrist towards the front of the bay
    within = beyond = 0
    for s in np.linspace(0.0, 1.0, 801):
        q = a + s * (b - a)
        probe.set_q(q)
        dist = min(mujoco.mj_geomDistance(m, d, int(g), int(o), 0.05, None)
                   for g in probe.sm.geom_link for o in probe.sm.geom_object)
        if 2e-4 < dist < margin - 5e-4:
            assert ps.in_collision(q) and not probe.in_collision(q), (s, dist)
            within += 1
        elif margin + 5e-4 < dist:
            assert not ps.in_collision(q), (s, dist)
            beyond += 1
    assert within >= 2 and beyond >= 10


def test_the_motion_validator_bisects_where_a_finger_nears_a_band(planner):
    """A motion of an OMPL RRTConnect path (mode ABOVE, sides ABOVE and BELOW) whose states
    0.02 rad apart are valid, the hand alone on the lower band, while for about 8 mrad in
    between the left finger presses it (an invalid state). The validator bisects where a
    finger's clearance to the band (``BandModel.clearance``) is within twice the surface's
    displacement, and rejects the motion; without the clearance it passed (one RRTConnect path
    in 60 then failed the 0.01 rad check of the test above)."""
    from contact_aware_planning.ompl_objects import band_aware_space_information
    from contact_aware_planning.postprocess import densify

    a = np.array([0.7667880543799835, -0.6934212131711206, -0.6011332993962664, -2.1060651780443163,
                  0.26447528669479153, 2.2890216208824485, 0.32025774226633014])
    b = np.array([0.8558354995243964, -0.6830866328499835, -0.6633657742308793, -2.0776682881543582,
                  0.29881558168230704, 2.3673504143055144, 0.27056036864927957])
    sides = (ABOVE, BELOW)
    ev = planner.ev
    fine = [ev.evaluate(q, sides) for q in densify([a, b], 0.002)]
    assert not all(e.valid for e in fine)
    assert any("panda_leftfinger" in e.reason for e in fine if not e.valid)
    coarse = [ev.evaluate(q, sides) for q in densify([a, b], planner.params.resolution)]
    assert all(e.valid for e in coarse)                           # the checked states are valid
    assert all(e.restricted_clearance < 0.02 for e in coarse)     # with the finger near the band
    si, checker, motion = band_aware_space_information(planner.space, ev, sides, no_contact=False,
                                                       resolution=planner.params.resolution)
    assert not motion.check(a, b)[0]


def test_the_clearance_is_the_motion_a_point_needs_to_touch_the_band():
    """Mode ABOVE (the band under the robot), a band 0.6 m long at 0.6 m height: a point touches it
    once it has crossed the rest plane and is below the band's path (less the band's radius), so
    its clearance is the larger of its distance to the plane and its height above the path."""
    from contact_aware_common.band_model import BandModel, ABOVE as UP

    bm = BandModel([0.5, 0.3, 0.6], [0.5, -0.3, 0.6], max_length=0.9, radius=0.004)
    side = float(np.sign(bm.crossing_side(np.zeros((1, 3)))[0]))       # the robot at the origin
    st = bm.evaluate(np.zeros((0, 3)), np.zeros(0, int), [], UP, robot_side=side)
    crossed_above = np.array([[0.52, 0.0, 0.63]])                          # 2 cm past the plane, 3 cm up
    assert bm.clearance(crossed_above, st, UP, robot_side=side) == pytest.approx(0.03 - 0.004)
    behind = np.array([[0.45, 0.1, 0.55]])                                 # 5 cm before the plane, below
    assert bm.clearance(behind, st, UP, robot_side=side) == pytest.approx(0.05)
    both = np.array([[0.47, 0.1, 0.66]])
    assert bm.clearance(both, st, UP, robot_side=side) == pytest.approx(max(0.03, 0.06 - 0.004))
    assert bm.clearance(np.array([[0.52, 0.4, 0.5]]), st, UP, robot_side=side) == np.inf  # outside the span
    assert bm.clearance(behind, st, UP, robot_side=side, upto=0.02) == 0.02                # beyond the horizon
    assert bm.clearance(crossed_above, st, UP, robot_side=side, upto=0.1) == pytest.approx(0.026)
    # a point on the path of a deformed band has no clearance
    pts = np.array([[0.52, 0.0, 0.55]])
    st = bm.evaluate(pts, np.zeros(1, int), ["panda_hand"], UP, robot_side=side)
    assert st.contact_links == ["panda_hand"]
    assert bm.clearance(pts, st, UP, robot_side=side) == pytest.approx(0.0, abs=1e-12)
    assert bm.clearance(pts + [0.0, 0.0, 0.01], st, UP, robot_side=side) == pytest.approx(0.01)


def test_the_join_clearance_counts_only_points_whose_joining_would_jump_the_length():
    """The band of the test above: a point 2 cm past the rest plane (3 cm up) would add 3.6 mm to
    the length by joining, a contact's onset, and is not counted; the same point 6 cm past the
    plane would add 14.1 mm, and its clearance is its height above the path."""
    from contact_aware_common.band_model import BandModel, ABOVE as UP

    bm = BandModel([0.5, 0.3, 0.6], [0.5, -0.3, 0.6], max_length=0.9, radius=0.004)
    side = float(np.sign(bm.crossing_side(np.zeros((1, 3)))[0]))
    st = bm.evaluate(np.zeros((0, 3)), np.zeros(0, int), [], UP, robot_side=side)
    near_plane = np.array([[0.52, 0.0, 0.63]])
    far_out = np.array([[0.56, 0.0, 0.63]])
    assert bm.join_clearance(near_plane, st, UP, robot_side=side, detour=5e-3) == np.inf
    assert bm.join_clearance(far_out, st, UP, robot_side=side, detour=5e-3) == pytest.approx(0.026)
    assert bm.join_clearance(far_out, st, UP, robot_side=side, detour=0.02) == np.inf
    assert bm.join_clearance(np.vstack([near_plane, far_out]), st, UP, robot_side=side, upto=0.01) == 0.01
    # once joined it is on the path: no clearance, and the length has jumped by the detour
    st2 = bm.evaluate(far_out - [0.0, 0.0, 0.03], np.zeros(1, int), ["panda_link7"], UP, robot_side=side)
    assert st2.length - st.length > 0.01
    assert bm.join_clearance(far_out - [0.0, 0.0, 0.03], st2, UP, robot_side=side) == np.inf  # on the path: no detour
