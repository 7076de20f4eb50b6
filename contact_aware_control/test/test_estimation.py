"""Stiffness RLS and the joint-torque force measurement."""
import math

import numpy as np
import pytest

from contact_aware_control.contact_measurement import measure_forces
from contact_aware_control.stiffness_estimation import Compliance, Stiffness, StiffnessEstimator, stiff_end
from contact_aware_common.robot_model import RobotModel
from contact_aware_common.config import load_robot, load_scene
from franka_sim_bridge.simulator import FrankaSim

from closed_loop import SCENES

ROBOT = load_robot("panda")
JU = np.array([0.0, -0.5, 0.0, 0.3, 0.0, 0.1, 0.0])


def feed(est, k_true, steps, speed=2e-4, noise=0.0, rng=None, obj="band"):
    """A contact pressed along -Ju at constant speed: f = k * depth (+ noise)."""
    rng = rng or np.random.default_rng(0)
    q = ROBOT.home.copy()
    direction = -JU / (JU @ JU)  # Ju direction = -1 m per unit
    out = []
    est.last_q = q
    for k in range(steps):
        depth = speed * k
        qk = q + direction * depth
        f = k_true * depth + (rng.normal(0, noise) if noise else 0.0)
        out.append(est.update(qk, [("panda_link5", obj, np.zeros(3), f)], lambda i: JU))
        est.last_q = qk
    return out


@pytest.mark.parametrize("regression", ["compliance", "force"])
def test_rls_converges_to_true_stiffness_with_noise(regression):
    est = StiffnessEstimator(regression=regression)
    out = feed(est, 300.0, 1000, noise=0.02)
    k, var = out[-1][0]
    assert abs(k - 300.0) < 0.05 * 300.0
    assert math.isfinite(var) and var > 0


def test_rls_starts_rigid_and_keeps_rigid_contact_rigid():
    est = StiffnessEstimator(regression="compliance")
    first = feed(est, 300.0, 5)[0][0]
    assert math.isinf(first[0])  # initial estimate: rigid
    c = Compliance()
    for _ in range(100):
        c.update(0.0, -0.5)  # force changes, no motion along the normal
    assert c.stiffness > 1e6


@pytest.mark.parametrize("regression", ["compliance", "force"])
def test_excitation_gate_blocks_updates_without_motion(regression):
    """Standing still where the push ended, with force noise only: once the sample interval
    holds no motion, no sample passes the gate and the estimate stands."""
    est = StiffnessEstimator(regression=regression)
    feed(est, 300.0, 300)
    c = est.tracks[0].est
    q, f_end = est.last_q, 300.0 * 2e-4 * 299
    stand = lambda: est.update(q, [("panda_link5", "band", np.zeros(3), f_end + 0.01 * np.random.randn())],  # noqa: E731
                               lambda i: JU)
    for _ in range(est.interval):  # the interval's last moving samples leave the window
        stand()
    n, k = c.updates, c.stiffness
    for _ in range(200):
        stand()
    assert est.tracks[0].est is c and c.updates == n and c.stiffness == k
    assert abs(k - 300.0) < 0.05 * 300.0


def test_reset_when_contact_disappears():
    est = StiffnessEstimator()
    feed(est, 300.0, 300)
    assert math.isfinite(est.tracks[0].est.stiffness)
    est.update(ROBOT.home, [], lambda i: JU)  # contact gone
    assert est.tracks == []
    out = est.update(ROBOT.home, [("panda_link5", "band", np.zeros(3), 1.0)], lambda i: JU)
    assert math.isinf(out[0][0])


def test_association_by_link_object_and_proximity():
    est = StiffnessEstimator(match_radius=0.05)
    feed(est, 300.0, 200, obj="")
    t = est.tracks[0]
    est.update(ROBOT.home, [("panda_link5", "", np.array([0.01, 0.0, 0.0]), 1.0)], lambda i: JU)
    assert est.tracks[0] is t  # same contact, moved 1 cm
    est.update(ROBOT.home, [("panda_link5", "", np.array([0.3, 0.0, 0.0]), 1.0)], lambda i: JU)
    assert est.tracks[0] is not t  # too far: a new contact


def test_two_contacts_of_one_link_on_one_object_keep_their_tracks():
    """Two contacts on the same link and band, 10 cm apart (the contact localiser publishes a
    finger's band contact on the hand beside the hand's own), listed in either order: each keeps
    its track from tick to tick, and they share the band's estimate."""
    est = StiffnessEstimator(match_radius=0.05)
    a, b = ("panda_hand", "band_low", np.zeros(3), 1.0), ("panda_hand", "band_low", np.array([0.1, 0.0, 0.0]), 2.0)
    est.update(ROBOT.home, [a, b], lambda i: JU)
    ta, tb = est.tracks
    for k in range(50):
        out = est.update(ROBOT.home, [b, a] if k % 2 == 0 else [a, b], lambda i: JU)
        assert len(out) == 2 and all(x is y for x, y in zip(est.tracks, [tb, ta] if k % 2 == 0 else [ta, tb]))
    assert ta.est is tb.est


def test_joint_torque_measurement_recovers_sim_forces():
    sc = load_scene(str(SCENES / "band_push.yaml"))
    # the ideal torque sensor (no bias, noise or lag): the NNLS split itself is tested here
    sim = FrankaSim(ROBOT, sc, torque_bias=np.zeros(7), torque_noise_std=0.0, torque_filter_cutoff=0.0)
    a = ROBOT.home.copy()
    b = a.copy()
    b[0] = 0.8
    for k in range(2500):
        sim.set_command(a + (b - a) * min(1.0, k / 1500))
        sim.step()
    contacts = sim.contacts()
    assert len(contacts) >= 1
    model = RobotModel(ROBOT)
    model.update(sim.q)
    Ju = np.array([model.reduced_jacobian(c.link, c.position, c.normal) for c in contacts])
    f, res = measure_forces(Ju, sim.external_torques())
    truth = np.array([c.force for c in contacts])
    assert np.all(f >= 0)
    # the dominant contact is measured within 10 %, the total within 10 %
    i = int(np.argmax(truth))
    assert abs(f[i] - truth[i]) < 0.1 * truth[i]
    assert abs(f.sum() - truth.sum()) < 0.1 * truth.sum()


def _band_push(q1_end, duration, est=None, model=None):
    """Plain impedance push of the band (joint 1 sweep) in the simulator; returns the final
    joint state, {link: (force, Ju)} and, with an estimator, (t, max force, estimate, its
    variance) per tick."""
    sim = FrankaSim(ROBOT, load_scene(str(SCENES / "band_push.yaml")))
    a = ROBOT.home.copy()
    b = a.copy()
    b[0] = q1_end
    log = []
    for k in range(int(duration * 1000) + 500):
        sim.set_command(a + (b - a) * min(1.0, k / (duration * 1000)))
        sim.step()
        if est is not None:
            gt = sim.contacts()
            model.update(sim.q)
            ks = est.update(sim.q, [(c.link, c.object, c.position, c.force) for c in gt],
                            lambda i: model.reduced_jacobian(gt[i].link, gt[i].position, gt[i].normal))
            log.append((sim.time, max((c.force for c in gt), default=0.0), *(ks[0] if ks else (math.nan, math.nan))))
    assert not sim.unstable
    model = model or RobotModel(ROBOT)
    model.update(sim.q)
    return sim.q, {c.link: (c.force, model.reduced_jacobian(c.link, c.position, c.normal))
                   for c in sim.contacts()}, log


@pytest.mark.parametrize("regression", ["compliance", "force"])
def test_band_estimate_matches_simulated_normal_stiffness_after_half_a_second(regression):
    """Half a second into a band push, against the simulator's normal stiffness at that depth:
    the compliance form within 20 %; the force form (the default), which trails the band as it
    tightens, within a factor 2, with the truth inside K +- 2 sd of its sample variance, so
    below the stiff end that the QP takes."""
    speed = 0.25  # rad/s of joint 1
    model = RobotModel(ROBOT)
    est = StiffnessEstimator(regression=regression)
    _, _, log = _band_push(0.75, 0.75 / speed, est, model)
    t0 = next(t for t, f, _, _ in log if f > 1.0)          # sustained contact begins
    k_est, var = next((k, v) for t, _, k, v in log if t >= t0 + 0.5)
    sd = math.sqrt(var)
    # the simulator's effective normal stiffness at that depth, from two settled pushes
    q1 = speed * (t0 + 0.5)
    qa, ca, _ = _band_push(q1, q1 / speed)
    qb, cb, _ = _band_push(q1 + 0.02, (q1 + 0.02) / speed)
    link = max(ca, key=lambda l: ca[l][0])
    (fa, ja), (fb, _) = ca[link], cb[link]
    k_sim = -(fb - fa) / float(ja @ (qb - qa))
    assert k_sim > 0
    if regression == "compliance":
        assert abs(k_est - k_sim) < 0.2 * k_sim, (k_est, k_sim)
    else:
        assert 0.5 * k_sim < k_est < 2.0 * k_sim, (k_est, k_sim)
        assert k_est - 2 * sd <= k_sim <= k_est + 2 * sd, (k_est, sd, k_sim)


def test_stiff_end():
    assert stiff_end(300.0, 100.0 ** 2, 2.0) == pytest.approx(500.0)
    assert math.isinf(stiff_end(math.inf, 0.0, 2.0))
    assert math.isinf(stiff_end(300.0, math.inf, 2.0))
    assert math.isinf(stiff_end(300.0, math.nan, 2.0))
    assert stiff_end(300.0, 0.0, 2.0) == 300.0


def _in_and_out(est, k_of_t, disturbance, steps=4000, noise=0.02):
    """A band contact pressed 5-15 mm in and out (0.8 s period) with the true stiffness
    ``k_of_t(t)``, plus force changes its motion does not explain (``disturbance(t)``, N: the
    band's other contacts, its sliding) and noise. Returns [(truth, estimate, variance)] after
    the first second."""
    rng = np.random.default_rng(1)
    direction = -JU / (JU @ JU)
    f, depth_prev, out = 0.0, 0.01, []
    for i in range(steps):
        t = 1e-3 * i
        depth = 0.01 + 0.005 * math.sin(2 * math.pi * t / 0.8)
        f += k_of_t(t) * (depth - depth_prev)
        depth_prev = depth
        measured = f + disturbance(t) + rng.normal(0, noise)
        (k, var), = est.update(ROBOT.home + direction * depth, [("panda_link5", "band", np.zeros(3), measured)],
                               lambda i: JU)
        if t > 1.0:
            out.append((k_of_t(t), k, var))
    return np.array(out)


def _unexplained(t):
    return 0.3 * math.sin(2 * math.pi * t / 0.13)


def test_the_force_form_follows_the_stiffness_where_unexplained_force_changes_make_the_compliance_form_stiff():
    """Force changes that the contact's motion does not explain are noise in the compliance
    form's regressor (and its gates select samples by that noise): it runs about twice too stiff
    here, while the force form, whose regressor is the motion, stays on the truth."""
    k_true = lambda t: 300.0  # noqa: E731
    comp = _in_and_out(StiffnessEstimator(regression="compliance"), k_true, _unexplained)
    force = _in_and_out(StiffnessEstimator(regression="force"), k_true, _unexplained)
    assert np.median(comp[:, 1] / comp[:, 0]) > 1.5
    assert 0.9 < np.median(force[:, 1] / force[:, 0]) < 1.1


def test_the_sample_variance_covers_a_stiffness_that_changes_within_the_window():
    """The true stiffness swings between 150 and 450 N/m (2 s period): the window's estimate
    lags it, so the interval of the window's mean misses it; the interval of one sample, the
    mean's variance times the samples averaged (1 / (1 - lam) = 50), holds it."""
    k_true = lambda t: 300.0 * (1 + 0.5 * math.sin(2 * math.pi * t / 2.0))  # noqa: E731
    cover = {}
    for variance in ("mean", "sample"):
        r = _in_and_out(StiffnessEstimator(regression="force", variance=variance), k_true, lambda t: 0.0)
        ok = np.isfinite(r[:, 1])
        cover[variance] = np.mean(np.abs(r[ok, 1] - r[ok, 0]) <= 2 * np.sqrt(r[ok, 2]))
    assert cover["sample"] > 0.9 and cover["mean"] < 0.8, cover


def test_the_force_form_starts_rigid_and_takes_a_contradicting_fit_as_rigid():
    est = Stiffness()
    assert math.isinf(est.stiffness) and math.isnan(est.stiffness_variance)
    for _ in range(20):
        est.update(1e-3, -0.5)  # the force falls as the contact is pressed: no spring
    assert math.isinf(est.stiffness) and math.isinf(est.stiffness_variance)


def test_unknown_estimator_options_are_refused():
    with pytest.raises(ValueError, match="regression"):
        StiffnessEstimator(regression="kalman")
    with pytest.raises(ValueError, match="variance"):
        StiffnessEstimator(variance="robust")
