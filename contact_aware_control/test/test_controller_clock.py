"""The controller core's trajectory clock (ROS-free): it waits while a contact force is at its
bound and retraces the path while one is above it, for the contact-aware law only."""
import numpy as np
import pytest

from contact_aware_common.config import load_robot
from contact_aware_control.controller import ContactInput, ControllerCore
from contact_aware_control.trajectory import JointTrajectory

ROBOT = load_robot("panda")
F_MAX = 15.0  # bound (1 - 0.05) f_max = 14.25 N; retreat above 15 N; resume under 13.5 N


def wall(force, link="panda_link7", obj="cabinet/left_wall"):
    return [ContactInput(link, np.array([0.4, 0.1, 0.5]), np.array([0.0, 1.0, 0.0]), force, np.inf, obj, 0.0)]


def core(law="qp"):
    c = ControllerCore(ROBOT, law=law, f_max=F_MAX)
    q0 = ROBOT.home.copy()
    c.start(JointTrajectory([0.0, 4.0], [q0, q0 + 0.2]), 0.0)
    return c, q0


def drive(c, q0, forces, t0=0.0, link="panda_link7", obj="cabinet/left_wall"):
    """One tick per ms with the given contact forces (None: no contact); the trajectory times."""
    s = []
    for i, f in enumerate(forces):
        c.tick(t0 + (i + 1) * 1e-3, q0, [] if f is None else wall(f, link, obj))
        s.append(c.trajectory_time())
    return np.array(s)


def test_clock_runs_waits_at_the_bound_retreats_above_the_limit_and_resumes():
    c, q0 = core()
    s = drive(c, q0, [None] * 500)
    assert s[-1] == pytest.approx(0.5, abs=1e-9)           # runs with the ticks
    s = drive(c, q0, [14.3] * 300, t0=0.5)
    assert np.ptp(s) == pytest.approx(0.0, abs=1e-9)       # at the bound: waits
    assert c.goal_time() == pytest.approx(0.8, abs=1e-6)   # the goal's clock does not
    s = drive(c, q0, [16.0] * 200, t0=0.8)
    assert s[-1] == pytest.approx(0.5 - 0.2, abs=1e-6)     # above f_max: runs back
    s = drive(c, q0, [14.0] * 200, t0=1.0)                 # under the bound, within the margin
    assert np.ptp(s) == pytest.approx(0.0, abs=1e-9)
    assert c.tick(1.2, q0, wall(14.0)).clock_rate == 0.0    # reported to the goal monitor
    s = drive(c, q0, [13.0] * 200, t0=1.2)                 # a margin under it: runs again
    assert s[-1] - s[0] == pytest.approx(0.199, abs=1e-6)
    np.testing.assert_allclose(c.reference(1.4), c.trajectory(s[-1]))


FINGER = dict(link="panda_leftfinger", obj="band_low")


@pytest.mark.parametrize("force, ds", [(0.9, 0.1), (1.5, 0.05), (2.0, 0.0), (2.5, -0.05), (3.0, -0.1), (6.0, -0.1),
                                       (1.9, 0.01)])
def test_a_restricted_links_clock_is_proportional_to_its_distance_from_its_bound(force, ds):
    """A finger on a band (restricted, 2 N bound, RESTRICTED_SLOWDOWN 0.5 of it), its force
    steady: the clock runs at full rate up to 1 N, at half rate at 1.5 N, stands at 2 N, runs
    back at half rate at 2.5 N and at full rate from 3 N. The stop-go rule of the other links
    (wait at the bound, retrace over its margin), against the wrist's lag, cycled a finger on a
    trial's band between 1.5 and 3.4 N until STUCK."""
    c, q0 = core()
    drive(c, q0, [None] * 200)
    s = drive(c, q0, [force] * 100, t0=0.2, **FINGER)
    assert s[-1] - 0.2 == pytest.approx(ds, abs=1e-6)


def test_a_restricted_links_clock_leads_a_rising_force_by_the_arms_lag():
    """A finger's force rising at 4 N/s (a trial's, at 1-2 N): the clock acts on f + lag df/dt
    (lag 0.3 s, the wrist's Dq/Kq), so it stands before the force reaches the 2 N bound and
    retraces at 1.5 N; a force falling as fast gets no lead."""
    c, q0 = core()
    drive(c, q0, [None] * 200)
    rates = [c.tick(0.2 + (i + 1) * 1e-3, q0, wall(0.5 + 4.0 * i * 1e-3, **FINGER)).clock_rate for i in range(251)]
    f = 0.5 + 4.0 * np.arange(251) * 1e-3
    assert rates[0] == 1.0                                   # a new contact: no lead yet
    assert max(r for r, x in zip(rates, f) if 1.25 < x < 1.35) <= 0.05   # stands at ~1.3 N
    assert max(r for r, x in zip(rates, f) if x > 1.45) < -0.3           # and runs back from 1.5 N
    falling = [c.tick(0.5 + (i + 1) * 1e-3, q0, wall(1.5 - 4.0 * i * 1e-3, **FINGER)).clock_rate for i in range(100)]
    assert falling[-1] == pytest.approx(2.0 - (1.5 - 0.396), abs=1e-6)  # the steady rule at 1.104 N


def test_a_link_that_may_push_keeps_the_stop_go_rule_beside_a_finger():
    """A wall at its bound stops the clock whatever the finger allows; a finger over its bound
    makes it run back."""
    c, q0 = core()
    drive(c, q0, [None] * 200)
    assert c.tick(0.201, q0, wall(1.0, **FINGER) + wall(14.3)).clock_rate == 0.0
    c, q0 = core()
    drive(c, q0, [None] * 200)
    assert c.tick(0.201, q0, wall(2.5, **FINGER) + wall(14.3)).clock_rate == pytest.approx(-0.5)


def test_the_prediction_bias_lowers_a_restricted_links_bound():
    """A finger whose measured force stays above what the QP predicts (the arm does not move:
    the contact model is wrong by 0.6 N and more) learns the bias, and the QP then predicts the
    finger under its 2 N bound by it. Taking the bias off f_bound before the min with the
    finger's 2 N, as the first version did, left the bound at 2 N: in a trial the QP predicted
    2.0 N on every tick while the finger stayed at 2.6-2.8 N."""
    c, q0 = core()
    c.model.update(q0)
    p = c.model.frame_pose("panda_leftfinger").translation
    finger = [ContactInput("panda_leftfinger", p, np.array([1.0, 0.0, 0.0]), 2.6, 800.0, "band_low", 0.0)]
    preds = []
    for i in range(400):
        out = c.tick((i + 1) * 1e-3, q0, finger)
        preds.append(float(out.result.f_pred[0]))
    assert preds[0] == pytest.approx(2.0, abs=0.05)   # at first at the bound
    assert preds[-1] < 1.5                            # then under it by the learned bias
    assert min(preds) >= -1e-6                        # never a bound below zero


def test_the_baseline_laws_track_their_trajectory_whatever_the_force():
    c, q0 = core("plain")
    s = drive(c, q0, [40.0] * 300)
    assert s[-1] == pytest.approx(0.3, abs=1e-9)


def test_a_hold_for_the_inputs_stops_both_clocks():
    c, q0 = core()
    drive(c, q0, [None] * 100)
    for i in range(100):
        c.tick(0.1 + (i + 1) * 1e-3, q0, None)  # no contact information: held
    assert c.trajectory_time() == pytest.approx(0.1, abs=1e-9)
    assert c.goal_time() == pytest.approx(0.1, abs=1e-9)


def test_a_stamp_behind_the_last_one_does_not_advance_the_clock_twice():
    """A state stamped 1 s in the past, between two good ones, moves neither clock."""
    c, q0 = core()
    drive(c, q0, [None] * 100)                 # t = 0.1
    c.tick(0.101, q0, [])
    c.tick(0.0, q0, [])                        # the bad stamp
    c.tick(0.102, q0, [])
    assert c.trajectory_time() == pytest.approx(0.102, abs=1e-9)
    assert c.goal_time() == pytest.approx(0.102, abs=1e-9)


def test_a_gap_in_the_stamps_advances_the_clocks_by_at_most_the_clock_step():
    """A state stamped 0.5 s after the last one (a stalled loop) moves the reference and the
    goal's clock on by MAX_CLOCK_STEP, not by the gap; the ticks after it run as before."""
    from contact_aware_control.controller import MAX_CLOCK_STEP
    c, q0 = core()
    drive(c, q0, [None] * 100)                 # t = 0.1
    c.tick(0.6, q0, [])                        # 0.5 s later
    assert c.trajectory_time() == pytest.approx(0.1 + MAX_CLOCK_STEP, abs=1e-9)
    assert c.goal_time() == pytest.approx(0.1 + MAX_CLOCK_STEP, abs=1e-9)
    drive(c, q0, [None] * 10, t0=0.6)
    assert c.trajectory_time() == pytest.approx(0.1 + MAX_CLOCK_STEP + 0.01, abs=1e-9)


def _band_on(links_forces, obj="band_low"):
    return [ContactInput(l, np.array([0.4, 0.1, 0.5 + 0.05 * i]), np.array([0.0, 0.0, -1.0]), f, 300.0, obj, 100.0)
            for i, (l, f) in enumerate(links_forces)]


@pytest.mark.parametrize("load_bound", [True, False])
def test_a_band_on_two_links_waits_at_its_whole_load(load_bound):
    """8 N on link 6 and 8 N on link 7 of one band: 16 N of load against the 14.25 N bound,
    above f_max by more than the margin, so the reference retraces (the load can slide onto
    one link). Two bands of 8 N each, or the rule turned off, run on."""
    c = ControllerCore(ROBOT, law="qp", f_max=F_MAX, band_load_bound=load_bound)
    q0 = ROBOT.home.copy()
    c.start(JointTrajectory([0.0, 4.0], [q0, q0 + 0.2]), 0.0)
    for i in range(300):
        out = c.tick((i + 1) * 1e-3, q0, [] if i < 200 else _band_on([("panda_link6", 8.0), ("panda_link7", 8.0)]))
    assert out.clock_rate == (-1.0 if load_bound else 1.0)
    two = _band_on([("panda_link6", 8.0)]) + _band_on([("panda_link7", 8.0)], obj="band_high")
    for i in range(300, 600):
        out = c.tick((i + 1) * 1e-3, q0, two)
    assert out.clock_rate == 1.0


def test_a_goal_that_ends_while_the_clock_turns_round_holds_at_the_reference():
    """The last tick of a goal turned the clock from +1 to -1 (a force above the limit): the
    aim-ahead turned round with it, and the step-bounded command had not followed. The hold is
    the reference itself; it once was the command less the new aim-ahead, 0.18 rad off the
    arm on the wrist in a trial."""
    c = ControllerCore(ROBOT, law="qp", f_max=F_MAX)
    q0 = ROBOT.home.copy()
    traj = JointTrajectory([0.0, 4.0], [q0, q0 + np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.2])])
    c.start(traj, 0.0)
    q = q0.copy()
    for i in range(500):
        out = c.tick((i + 1) * 1e-3, q, [])
        q = out.q_ref.copy()  # the arm on the reference
    assert out.q_cmd[6] - out.q_ref[6] > 0.05  # the wrist's command aims ahead
    out = c.tick(0.501, q, wall(16.0))         # above the limit: the clock turns round
    assert out.clock_rate == -1.0
    c.stop_tracking()
    np.testing.assert_allclose(c.reference(0.502), traj(c.trajectory_time()), atol=1e-12)
    assert np.abs(c.reference(0.502) - q).max() < 0.01


def test_a_goal_that_ends_blocked_holds_where_the_arm_is():
    """STUCK at a wall: the reference waits inside it; the hold is the measured state, so the
    held arm does not go on pressing."""
    c, q0 = core()
    drive(c, q0, [None] * 500)
    drive(c, q0, [14.3] * 300, t0=0.5)
    assert np.abs(c.reference(0.8) - q0).max() > 0.02  # the waiting reference is ahead of the arm
    c.stop_tracking(q0)
    np.testing.assert_array_equal(c.reference(0.801), q0)
    out = c.tick(0.801, q0, wall(14.3))
    assert np.abs(out.q_ref - q0).max() == 0.0


def test_a_finger_on_the_band_keeps_its_own_bound_out_of_the_band_load():
    """8 N on link 7 and 1 N on a finger (restricted, 2 N) of one band: the band's load on its
    band links is 8 N, well under the bound; counting the finger's 2 N bound as the band's
    would stop the clock at 9 N."""
    c = ControllerCore(ROBOT, law="qp", f_max=F_MAX)
    q0 = ROBOT.home.copy()
    c.start(JointTrajectory([0.0, 4.0], [q0, q0 + 0.2]), 0.0)
    for i in range(300):
        out = c.tick((i + 1) * 1e-3, q0, _band_on([("panda_link7", 8.0), ("panda_leftfinger", 1.0)]))
    assert out.clock_rate == 1.0
