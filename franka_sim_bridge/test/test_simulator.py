"""ROS-free tests of the scene builder and the simulator core (real MuJoCo physics)."""
from pathlib import Path

import dataclasses

import numpy as np
import pytest

from contact_aware_common.config import load_robot, load_scene
from franka_sim_bridge.simulator import CommandError, FrankaSim, make_sim

HERE = Path(__file__).parent
BAND_PUSH = str(HERE / "scenes" / "band_front.yaml")
CABINET_LOW = str(HERE.parents[1] / "test" / "scenes" / "cabinet_low.yaml")
BAND_SWEEP = str(HERE.parents[1] / "test" / "scenes" / "band_push.yaml")


def ramp(sim, a, b, steps, hold=0):
    for k in range(steps + hold):
        sim.set_command(a + (b - a) * min(1.0, k / steps))
        sim.step()


def test_holds_still_without_command():
    sim = make_sim()
    p0, _ = sim.ee_pose()
    sim.step(2000)  # 2 s of simulated time, no command: the home command is held
    p1, _ = sim.ee_pose()
    assert np.linalg.norm(p1 - p0) < 1e-3
    assert not sim.unstable


def test_joint_step_tracked_to_expected_steady_state():
    sim = make_sim()
    q_cmd = sim.robot.home.copy()
    q_cmd[[0, 3, 5]] += [0.2, 0.15, -0.1]
    sim.set_command(q_cmd)
    sim.step(100)
    early = np.abs(sim.q - q_cmd).max()
    sim.step(2900)
    # gravity is compensated and there is no contact: the impedance law's steady state is q_cmd
    assert np.abs(sim.q - q_cmd).max() < 1e-3
    assert early > 1e-2  # it is a step response, not a teleport
    assert np.abs(sim.dq).max() < 1e-3


def test_lockstep_core_is_deterministic():
    def run():
        sim = make_sim()
        a = sim.robot.home
        b = a + np.array([0.3, 0.4, 0.0, 0.3, 0.0, 0.2, 0.0])
        ramp(sim, a, b, 800, 200)
        return sim.q, sim.dq

    (q1, d1), (q2, d2) = run(), run()
    assert np.array_equal(q1, q2) and np.array_equal(d1, d2)


def test_band_push_force_matches_stretched_band_and_external_torques():
    sim = FrankaSim(load_robot("panda"), load_scene(BAND_PUSH))
    a = sim.robot.home.copy()
    b = a.copy()
    b[1], b[3] = 0.0, -1.8  # shoulder and elbow forward: the hand presses into the band
    ramp(sim, a, b, 1500, 1500)
    assert not sim.unstable
    contacts = sim.contacts()
    assert contacts, "the hand should touch the band"
    assert {c.object for c in contacts} == {"band"}
    band = sim.scene.band("band")
    length = sim.band_length("band")
    assert length > band.rest_length + 0.02
    # Static equilibrium of the band: force on the robot = anchor forces + band weight, with the
    # tension of a linear spring of the configured stiffness, T = k (L - L_rest).
    v = sim.band_vertices("band")
    tension = band.stiffness * (length - band.rest_length)
    u0 = (v[0] - v[1]) / np.linalg.norm(v[0] - v[1])
    u1 = (v[-1] - v[-2]) / np.linalg.norm(v[-1] - v[-2])
    f_model = tension * (u0 + u1) + band.mass * np.array([0.0, 0.0, -9.81])
    f_sim = sum(c.normal * c.force for c in contacts)
    assert np.linalg.norm(f_sim - f_model) < 0.2 * np.linalg.norm(f_model)
    # External joint torques = Ju^T f of the ground-truth contacts.
    tau_model = sum(sim.link_jacobian(c.link, c.position).T @ (c.normal * c.force) for c in contacts)
    tau_ext = sim.tau_ext_true  # the physics; the driver's model of it: test_external_torques_*
    assert np.linalg.norm(tau_ext - tau_model) < 0.1 * np.linalg.norm(tau_ext)
    # The wrench estimate is consistent with the torques it comes from.
    w = sim.external_wrench(tau_ext)
    assert np.linalg.norm(sim.ee_jacobian().T @ w - tau_ext) < 0.1 * np.linalg.norm(tau_ext) + 1e-6


def _settled_band_sweep(q1):
    """Joint 1 swept to ``q1``: the forearm presses sideways into the band of band_push.yaml."""
    sim = FrankaSim(load_robot("panda"), load_scene(BAND_SWEEP))
    a = sim.robot.home.copy()
    b = a.copy()
    b[0] = q1
    ramp(sim, a, b, int(q1 / 0.25 * 1000), 500)
    return sim, max(sim.contacts(), key=lambda c: c.force)


def test_reported_band_stiffness_matches_finite_difference_of_the_simulated_force():
    (sim_a, ca), (sim_b, cb) = _settled_band_sweep(0.55), _settled_band_sweep(0.57)
    assert ca.link == cb.link and ca.object == "band"
    # normal displacement of the contact point and the change of the normal force
    dx = float(ca.normal @ (sim_a.link_jacobian(ca.link, ca.position) @ (sim_b.q - sim_a.q)))
    k_fd = -(cb.force - ca.force) / dx
    assert k_fd > 0
    assert abs(ca.stiffness - k_fd) < 0.2 * k_fd, (ca.stiffness, k_fd)


def test_rigid_contact_with_cabinet_stops_link_and_force_rises():
    sim = make_sim(scene_name=CABINET_LOW)
    a = sim.robot.home.copy()
    b = a.copy()
    b[1], b[3] = 0.3, -2.0  # drives the wrist into the front edge of the bay ceiling
    forces = []
    for k in range(3000):
        sim.set_command(a + (b - a) * min(1.0, k / 3000))
        sim.step()
        if k in (1550, 2999):
            cab = [c for c in sim.contacts() if c.object.startswith("cabinet/")]
            assert cab, f"no cabinet contact at step {k}"
            forces.append(max(c.force for c in cab))
            # the link is stopped at the surface: almost no penetration
            pen = min(sim.data.contact[i].dist for i in range(sim.data.ncon))
            assert pen > -2e-3
    assert forces[1] > 1.2 * forces[0]
    assert all(c.stiffness == float("inf") for c in sim.contacts() if c.object.startswith("cabinet/"))
    # the arm is held back: far from its command
    assert np.abs(sim.q - b).max() > 0.05
    assert not sim.unstable


@pytest.mark.parametrize("bad", [
    [0.0] * 6,
    [float("nan")] + [0.0] * 6,
    [float("inf")] * 7,
    [5.0, 0.0, 0.0, -1.0, 0.0, 1.0, 0.0],  # joint 1 beyond its limit
    "not numbers",
])
def test_malformed_commands_are_rejected_and_last_valid_kept(bad):
    sim = make_sim()
    good = sim.robot.home + 0.05 * np.array([1, 0, 1, 0, 1, 0, 1])
    sim.set_command(good)
    with pytest.raises(CommandError):
        sim.set_command(bad)
    assert sim.rejected_commands == 1
    np.testing.assert_array_equal(sim.q_cmd, good)
    sim.step(1500)
    assert np.abs(sim.q - good).max() < 2e-3


def test_cabinet_pose_error_is_applied_by_simulator_only():
    scene = load_scene("stowing")
    robot = load_robot(scene.robot)
    real = FrankaSim(robot, scene, apply_pose_error=True)
    nominal = FrankaSim(robot, scene, apply_pose_error=False)
    bid = real.sm.link_body  # robot bodies only; look up the cabinet body by name
    import mujoco

    cab = mujoco.mj_name2id(real.model, mujoco.mjtObj.mjOBJ_BODY, "cabinet")
    d = real.data.xpos[cab] - nominal.data.xpos[cab]
    np.testing.assert_allclose(d, scene.cabinet_transform(True)[:3, 3] - scene.cabinet_transform(False)[:3, 3])
    assert np.linalg.norm(d) > 0.01 and bid


def _band_sweep_with_stiffness(k, substeps=0, q1=0.55):
    scene = load_scene(BAND_SWEEP)
    scene = dataclasses.replace(scene, bands=[dataclasses.replace(scene.bands[0], stiffness=float(k))])
    sim = FrankaSim(load_robot("panda"), scene, substeps=substeps)
    a = sim.robot.home.copy()
    b = a.copy()
    b[0] = q1
    forces = []
    ramp_steps = int(q1 / 0.25 * 1000)
    for i in range(ramp_steps + 800):
        sim.set_command(a + (b - a) * min(1.0, i / ramp_steps))
        sim.step()
        forces.append(sum(c.force for c in sim.contacts()))
    return sim, np.array(forces)


@pytest.mark.parametrize("k", [40.0, 300.0, 1000.0, 5000.0])
def test_band_force_is_the_band_statics_at_the_control_rate(k):
    """Over 40-5000 N/m: no instability, and the reported force (mean over the substeps of a
    control period) is the band's tension pulling at the contact, steady from tick to tick."""
    sim, forces = _band_sweep_with_stiffness(k)
    assert sim.fault is None and not sim.unstable
    contacts = sim.contacts()
    assert contacts and {c.object for c in contacts} == {"band"}
    band = sim.scene.band("band")
    v = sim.band_vertices("band")
    tension = band.stiffness * (sim.band_length("band") - band.rest_length)
    u0 = (v[0] - v[1]) / np.linalg.norm(v[0] - v[1])
    u1 = (v[-1] - v[-2]) / np.linalg.norm(v[-1] - v[-2])
    f_model = tension * (u0 + u1)  # the band's weight (0.98 N) rests partly on the robot
    f_sim = sum(c.normal * c.force for c in contacts)
    assert np.linalg.norm(f_sim - f_model) < 0.1 * np.linalg.norm(f_model) + band.mass * 9.81 * 1.05
    last = forces[-200:]
    assert last.min() > 0
    assert np.std(last) < 0.03 * np.mean(last) + 0.01  # no single-step impulses
    assert np.abs(np.diff(last)).max() < 0.05 * np.mean(last) + 0.05


def test_substeps_follow_the_stiffest_band():
    scene = load_scene("stowing")
    stiff = dataclasses.replace(scene, bands=[dataclasses.replace(b, stiffness=5000.0) for b in scene.bands])
    from franka_sim_bridge.simulator import stable_substeps

    assert stable_substeps(scene, 0.001) == 4
    assert stable_substeps(stiff, 0.001) >= 8


def test_instability_is_a_fault_that_stops_the_arm():
    """A 5000 N/m band with one physics step per millisecond blows up: the simulator stops the
    arm at its last good state, reports which body went unstable, and never reports a NaN."""
    sim, _ = _band_sweep_with_stiffness(5000.0, substeps=1, q1=0.3)
    assert sim.fault and "band" in sim.fault, sim.fault
    q_stop = sim.q
    assert np.all(np.isfinite(q_stop)) and np.all(np.isfinite(sim.external_torques()))
    assert np.abs(sim.dq).max() == 0.0
    assert sim.contacts() == []
    t = sim.time
    rejected = sim.rejected_commands
    sim.set_command(sim.robot.home + 0.1)  # ignored: the arm stays stopped
    sim.step(10)
    assert sim.rejected_commands == rejected + 1
    np.testing.assert_array_equal(sim.q, q_stop)
    assert sim.time == pytest.approx(t + 0.010)


def test_external_torques_have_the_robot_files_bias_noise_and_filter_lag():
    """tau_ext_hat_filtered as the driver reports it: bias + first-order low-pass of (truth +
    white noise), from the robot file's external_torque_sensor."""
    robot = load_robot("panda")
    assert np.any(robot.torque_bias != 0) and robot.torque_filter_cutoff > 0
    # at rest, in free space: the mean is the bias, the spread the filtered noise
    sim = FrankaSim(robot, load_scene(BAND_SWEEP), seed=3)
    tau = []
    for _ in range(3000):
        sim.step()
        tau.append(sim.external_torques())
    tau = np.array(tau[500:])
    np.testing.assert_allclose(tau.mean(axis=0), robot.torque_bias, atol=0.02)
    a = 1 - np.exp(-2 * np.pi * robot.torque_filter_cutoff * 1e-3)
    expected_std = robot.torque_noise_std * np.sqrt(a / (2 - a))  # white noise through y += a (x - y)
    np.testing.assert_allclose(tau.std(axis=0), expected_std, rtol=0.25)
    # a contact: the reported torque lags the truth by the filter (exactly, without noise)
    sim = FrankaSim(robot, load_scene(BAND_SWEEP), torque_noise_std=0.0)
    a_q = robot.home.copy()
    b_q = a_q.copy()
    b_q[0] = 0.8
    y = sim.external_torques() - robot.torque_bias
    worst, lag_seen = 0.0, 0.0
    for k in range(2500):
        sim.set_command(a_q + (b_q - a_q) * min(1.0, k / 1500))
        sim.step()
        y = y + a * (sim.tau_ext_true - y)
        worst = max(worst, float(np.abs(sim.external_torques() - robot.torque_bias - y).max()))
        lag_seen = max(lag_seen, float(np.abs(sim.external_torques() - robot.torque_bias - sim.tau_ext_true).max()))
    assert np.abs(sim.tau_ext_true).max() > 1.0  # the band was pushed
    assert worst < 1e-9
    assert lag_seen > 0.05  # the filter is not a pass-through
    # the ideal sensor on request
    ideal = FrankaSim(robot, load_scene(BAND_SWEEP), torque_bias=np.zeros(7), torque_noise_std=0.0,
                      torque_filter_cutoff=0.0)
    ideal.step(10)
    np.testing.assert_array_equal(ideal.external_torques(), ideal.tau_ext_true)
