"""Closed-loop behaviour of the controller core on the real MuJoCo physics (no ROS)."""
import math

import numpy as np
import pytest

from closed_loop import make_sim, run


def sweep(q1, sim):
    a = sim.robot.home.copy()
    b = a.copy()
    b[0] = q1
    return a, b


def test_soft_contact_force_bounded_where_plain_tracking_exceeds():
    f_max = 8.0
    sim = make_sim("band_push")
    a, b = sweep(1.0, sim)
    qp = run(sim, [0.0, 2.0], [a, b], f_max=f_max)
    assert qp.peak("band") > 0.8 * f_max  # the band was really pressed to the limit
    assert qp.peak("band") < 1.1 * f_max
    sim = make_sim("band_push")
    plain = run(sim, [0.0, 2.0], [a, b], law="plain", f_max=f_max)
    assert plain.peak("band") > 3 * f_max


@pytest.mark.parametrize("variance", ["mean", "sample"])
def test_the_force_form_estimator_keeps_the_band_push_under_the_bound(variance):
    """The estimator's force form is not biased stiff as the default compliance form is; the
    band push stays under the bound with it too (the Kalman filter once built on the same form
    trailed below the truth and peaked at 9.3 N here)."""
    f_max = 8.0
    sim = make_sim("band_push")
    a, b = sweep(1.0, sim)
    qp = run(sim, [0.0, 2.0], [a, b], f_max=f_max, estimator={"regression": "force", "variance": variance})
    assert 0.8 * f_max < qp.peak("band") < 1.1 * f_max
    assert retried_ticks(qp) <= len(qp.results) / 1000


def test_an_estimate_five_times_too_soft_on_the_point_estimate_keeps_the_band_push_under_the_bound():
    """The QP measures the force again every tick, so an error of the stiffness enters the
    force bound only through one tick's predicted increment (and the increment that brings a
    delayed measurement forward): the band push on the point estimate (z = 0) of a stiffness
    five times below the truth stays under the bound."""
    f_max = 8.0
    sim = make_sim("band_push")
    a, b = sweep(1.0, sim)
    soft = run(sim, [0.0, 2.0], [a, b], f_max=f_max, stiffness_confidence=0.0,
               estimate=lambda k, *_: (k / 5.0, 0.0) if math.isfinite(k) and k > 0 else (math.inf, math.inf))
    assert any(math.isfinite(k) for d in soft.estimates for k in d.values())  # the soft estimate was used
    assert 0.7 * f_max < soft.peak("band") < 1.1 * f_max


def retried_ticks(r) -> int:
    """Ticks whose first (warm-started) QP solve did not succeed within its budget (the retry
    drops the impact rows). With the proximal parameters carried over from the last solve: 8 of
    3500 in the band push with the force form (either variance), 2 at the rigid contact; with
    them restarted (``ContactAwareQP.solve``) 0-3 and 0."""
    return sum(res.retried for _, res in r.results)


def test_free_space_tracking_error_small_at_steady_state():
    sim = make_sim("stowing")
    a = sim.robot.home.copy()
    b = a + np.array([0.3, 0.2, -0.2, 0.3, 0.2, -0.2, 0.3])
    r = run(sim, [0.0, 1.5], [a, b], extra_ticks=1500)
    assert r.peak() == 0.0
    assert np.abs(r.q[-1] - b).max() < 1e-3
    assert r.outcome.code == "SUCCESS" and r.outcome.final_error < 0.01  # the node's goal monitor


def test_velocity_feedforward_follows_the_path_without_overshoot():
    """The impedance lags a moving reference by Kq^-1 Dq dq_ref (0.3 s on the wrist); aiming
    ahead by that much makes the arm follow the reference, and the arm stops at the goal."""
    errors = {}
    for ff in (False, True):
        sim = make_sim("stowing")
        a = sim.robot.home.copy()
        mid = a + np.array([0.25, 0.1, -0.1, 0.2, 0.4, -0.1, -0.3])
        b = a + np.array([0.3, 0.2, -0.2, 0.3, 0.2, -0.2, 0.3])
        r = run(sim, [0.0, 1.0, 2.0], [a, mid, b], velocity_feedforward=ff, extra_ticks=1000)
        e = np.linalg.norm(np.array(r.q_ref) - np.array(r.q), axis=1)[:2000]
        errors[ff] = np.median(e)
        if ff:
            past_goal = np.sign(b - mid) * (np.array(r.q[2000:]) - b)
            assert past_goal.max() < 3e-3  # overshoot
            assert np.abs(r.q[-1] - b).max() < 1e-3  # holds at the goal, not at the aim-ahead
    assert errors[True] < 0.005 and errors[False] > 4 * errors[True], errors


def test_rigid_contact_bounded_settles_and_moves_on():
    f_max = 15.0
    sim0 = make_sim("cabinet_low")
    home = sim0.robot.home
    through = home.copy()
    through[1], through[3] = 0.3, -2.0           # the wrist through the front edge of the bay ceiling
    start = home + 0.465 * (through - home)      # a few mm before the edge
    goal = home + 0.56 * (through - home)        # well behind it
    away = home + 0.40 * (through - home)        # clear of it again
    sim = make_sim("cabinet_low", q_init=start)
    r = run(sim, [0.0, 6.0], [start, goal], f_max=f_max, extra_ticks=3000)
    cab = r.peak("cabinet/")
    assert cab > 0.8 * f_max and cab < 1.1 * f_max
    assert not retried_ticks(r)
    # settles at the wall without oscillation while the reference would go on behind it
    hold = [max((f for (l, o), f in d.items() if o.startswith("cabinet/")), default=0.0) for d in r.forces[6500:9000]]
    assert min(hold) > 0.8 * f_max and np.std(hold) < 0.03 * f_max
    # the reference waits at the bound instead of running on into the wall: the command stays
    # within the impedance's offset for f_max of the arm (0.105 rad ahead before)
    assert max(np.abs(qr - q).max() for qr, q in zip(r.q_ref[6500:9000], r.q[6500:9000])) < 0.05
    # the goal monitor of the node ends such a goal: blocked at the force limit, no progress
    assert r.outcome.code == "STUCK" and "no progress" in r.outcome.message, r.outcome
    assert r.outcome.max_contact_force > 0.8 * f_max and not r.outcome.limit_violated
    # and a new goal away from the wall leaves it
    back = run(sim, [0.0, 4.0], [sim.q, away], f_max=f_max, extra_ticks=1500)
    assert back.peak("cabinet/") < 1.1 * f_max
    assert back.forces[-1] == {}
    assert np.abs(back.q[-1] - away).max() < 1e-3
    sim = make_sim("cabinet_low", q_init=start)
    plain = run(sim, [0.0, 6.0, 8.0], [start, goal, goal], law="plain", f_max=f_max, extra_ticks=0)
    assert plain.peak("cabinet/") > 3 * f_max


@pytest.fixture(scope="module")
def band_and_wall():
    sim = make_sim("two_contacts")
    a, b = sweep(1.0, sim)
    return run(sim, [0.0, 20.0], [a, b], f_max=15.0), (a, b)  # slow sweep: no impact on the wall


def test_band_and_cabinet_contacts_both_pressed_band_bounded(band_and_wall):
    f_max = 15.0
    r, (a, b) = band_and_wall
    assert r.peak("band") > 0.3 * f_max and r.peak("cabinet/wall") > 0.8 * f_max
    both = [d for d in r.forces if any(o == "band" for _, o in d) and any(o == "cabinet/wall" for _, o in d)]
    assert len(both) > 1000  # simultaneous for over a second
    assert r.peak("band") < 1.1 * f_max
    sim = make_sim("two_contacts")
    plain = run(sim, [0.0, 20.0], [a, b], law="plain", f_max=f_max, extra_ticks=0)
    assert plain.peak("cabinet/wall") > 2 * f_max


def test_band_and_cabinet_contacts_wall_bounded(band_and_wall):
    """The wall's force chattered 13-17 N from tick to tick (peak 17.1-17.4 N against 16.5 N)
    while the band pressed the same link and the reference ran on into the wall; with the
    trajectory clock standing at the bound it stays under the limit."""
    r, _ = band_and_wall
    assert r.peak("cabinet/") < 1.1 * 15.0


def test_stiffness_estimates_band_softer_than_cabinet():
    sim = make_sim("band_push")
    a, b = sweep(1.0, sim)
    soft = run(sim, [0.0, 2.0], [a, b], f_max=8.0)
    home = sim.robot.home
    through = home.copy()
    through[1], through[3] = 0.3, -2.0
    start, goal = home + 0.465 * (through - home), home + 0.56 * (through - home)
    sim = make_sim("cabinet_low", q_init=start)
    rigid = run(sim, [0.0, 6.0], [start, goal], f_max=15.0)

    def settled_estimate(r, prefix):
        vals = [k for d in r.estimates[-500:] for (l, o), k in d.items() if o.startswith(prefix)]
        return np.median(vals)

    k_band, k_cab = settled_estimate(soft, "band"), settled_estimate(rigid, "cabinet/")
    assert 50.0 < k_band < 5000.0
    assert k_cab > 10 * k_band
