"""Stiffness RLS and the joint-torque force measurement."""
import math

import numpy as np
import pytest

from contact_aware_control.contact_measurement import measure_forces
from contact_aware_control.stiffness_estimation import NormalStiffness, StiffnessEstimator, stiff_end
from contact_aware_control.robot_model import RobotModel
from franka_sim_bridge.config import load_robot, load_scene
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


def test_rls_converges_to_true_stiffness_with_noise():
    est = StiffnessEstimator()
    out = feed(est, 300.0, 1000, noise=0.02)
    k, var = out[-1][0]
    assert abs(k - 300.0) < 0.05 * 300.0
    assert math.isfinite(var) and var > 0
    assert abs(k - 300.0) < 3 * math.sqrt(var)  # the interval covers the truth


def test_rls_starts_rigid_and_keeps_rigid_contact_rigid():
    est = StiffnessEstimator()
    first = feed(est, 300.0, 5)[0][0]
    assert math.isinf(first[0])  # initial estimate: rigid
    c = NormalStiffness()
    for _ in range(100):
        c.update(2e-5, 2.0)  # 2 N per 20 um: a rigid contact's force rises with barely any motion
    assert c.stiffness > 5e4


def test_excitation_gate_blocks_updates_without_motion():
    est = StiffnessEstimator()
    feed(est, 300.0, 300)
    c = est.tracks[0].est
    n = c.updates
    q = est.last_q
    for _ in range(200):  # standing still where the push ended, force noise only
        est.update(q, [("panda_link5", "band", np.zeros(3), 5.0 + 0.01 * np.random.randn())], lambda i: JU)
    assert est.tracks[0].est is c and c.updates == n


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


def test_joint_torque_measurement_recovers_sim_forces():
    sc = load_scene(str(SCENES / "band_push.yaml"))
    sim = FrankaSim(ROBOT, sc)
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


def test_band_estimate_against_the_simulators_true_normal_stiffness():
    """A plain impedance push into a band (joint 1 sweep, 3 s): over every tick of a contact
    above 1 N, the estimate against the simulator's true normal stiffness of that contact.
    The figures of the README's "Stiffness estimation" on this push: median ratio 0.73,
    within a factor 2 63 % of the time, truth inside the 2-sigma interval 81 %."""
    model = RobotModel(ROBOT)
    est = StiffnessEstimator()
    sim = FrankaSim(ROBOT, load_scene(str(SCENES / "band_push.yaml")))
    a = ROBOT.home.copy()
    b = a.copy()
    b[0] = 0.75
    ratio, covered = [], []
    for k in range(3500):
        sim.set_command(a + (b - a) * min(1.0, k / 3000))
        sim.step()
        gt = sim.contacts()
        model.update(sim.q)
        ks = est.update(sim.q, [(c.link, c.object, c.position, c.force) for c in gt],
                        lambda i: model.reduced_jacobian(gt[i].link, gt[i].position, gt[i].normal))
        for c, (k_est, var) in zip(gt, ks):
            if c.force > 1.0 and math.isfinite(c.stiffness):
                ratio.append(k_est / c.stiffness)
                covered.append(abs(k_est - c.stiffness) <= 2 * math.sqrt(var))
    assert not sim.unstable
    ratio = np.array(ratio)
    assert len(ratio) > 1000
    assert 0.5 <= np.median(ratio) <= 2.0
    assert np.mean(np.abs(np.log(ratio)) <= math.log(2)) >= 0.5
    assert np.mean(covered) >= 0.7


def test_no_windup_without_excitation_variance_grows_estimate_stays():
    """Standing still for 2 s: the estimate keeps its value, its variance grows (bounded), and
    the stiff end of the interval, which the QP uses, rises."""
    est = StiffnessEstimator()
    k0, v0 = feed(est, 300.0, 600, noise=0.02)[-1][0]
    q = est.last_q
    for _ in range(2000):
        (k, v), = est.update(q, [("panda_link5", "band", np.zeros(3), 5.0 + 0.2 * np.random.randn())],
                             lambda i: JU)
    assert abs(k - k0) < 1e-9 * k0
    assert v > 4 * v0 and v <= est.tracks[0].est.P_max
    assert stiff_end(k, v, 2.0) > stiff_end(k0, v0, 2.0)


def test_estimate_stays_in_physical_range():
    c = NormalStiffness(k_min=10.0, k_max=1e5)
    for _ in range(200):
        c.update(0.01, 1e-4)   # a centimetre for 0.1 mN: "softer than anything"
    assert c.stiffness >= 10.0
    c = NormalStiffness(k_min=10.0, k_max=1e5)
    for _ in range(200):
        c.update(1.1e-4, 1e3)  # 1 kN for 0.1 mm
    assert math.isinf(c.stiffness)  # rigid: at k_max


def test_contact_moving_to_another_link_is_reset():
    est = StiffnessEstimator()
    feed(est, 300.0, 400)
    assert math.isfinite(est.tracks[0].est.stiffness)
    (k, _), = est.update(est.last_q, [("panda_link6", "band", np.zeros(3), 3.0)], lambda i: JU)
    assert math.isinf(k)  # the band left link 5 for link 6: the new contact starts rigid


def test_stiff_end():
    assert stiff_end(300.0, 100.0 ** 2, 2.0) == pytest.approx(500.0)
    assert math.isinf(stiff_end(math.inf, 0.0, 2.0))
    assert math.isinf(stiff_end(300.0, math.inf, 2.0))
    assert math.isinf(stiff_end(300.0, math.nan, 2.0))
    assert stiff_end(300.0, 0.0, 2.0) == 300.0
