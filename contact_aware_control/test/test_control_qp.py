"""The contact-aware QP on its own: what each piece guarantees."""
import numpy as np
import pytest

from contact_aware_control.control_qp import ContactAwareQP, ContactTerm
from contact_aware_common.config import load_robot

ROBOT = load_robot("panda")
STEP = ROBOT.dq_max * 1e-3  # per tick at 1 kHz


def qp():
    return ContactAwareQP(ROBOT.stiffness, ROBOT.q_min, ROBOT.q_max, STEP)


def test_no_contact_returns_reference_clipped_by_step_bound():
    q = ROBOT.home.copy()
    q_ref = q + np.array([0.0005, 0.01, -0.01, 0.0, 0.001, -0.0001, 0.0])
    r = qp().solve(q, q, q_ref, [], 10.0)
    assert r.status == 0
    np.testing.assert_allclose(r.q_cmd, q + np.clip(q_ref - q, -STEP, STEP), atol=1e-6)


def test_command_stays_inside_joint_limits():
    q = ROBOT.q_max - 0.0005
    r = qp().solve(q, q, q + 0.1, [], 10.0)
    assert np.all(r.q_cmd <= ROBOT.q_max + 1e-12)
    np.testing.assert_allclose(r.q_cmd, ROBOT.q_max, atol=1e-6)


def _ju():
    return np.array([0.0, -0.55, 0.0, 0.3, 0.0, 0.08, 0.0])


@pytest.mark.parametrize("compliance", [0.0, 1e-5, 1.0 / 300.0])
def test_predicted_force_never_exceeds_limit_when_pushing(compliance):
    """Repeated ticks of a reference deep into a contact: the predicted force stops at f_max."""
    solver = qp()
    q = ROBOT.home.copy()
    q_cmd = q.copy()
    f = 2.0
    target = q - 0.3 * _ju() / np.linalg.norm(_ju())  # Ju (q_ref - q) < 0: into the contact
    for _ in range(300):
        r = solver.solve(q, q_cmd, target, [ContactTerm(_ju(), f, compliance)], 10.0)
        assert r.status == 0
        assert r.f_pred[0] <= 10.0 + 1e-6
        assert np.all(np.abs(r.q_cmd - q_cmd) <= STEP + 1e-12)
        q_cmd = r.q_cmd
    assert r.f_pred[0] > 9.9  # it does push up to the limit
    assert _ju() @ (q_cmd - q) < 0


def test_force_above_limit_is_reduced_through_the_slack():
    solver = qp()
    q = ROBOT.home.copy()
    # 40 N on a 10 N limit in static equilibrium: the impedance is loaded into the contact,
    # Kq (q - q_cmd) = Ju^T f. One step cannot remove 30 N: the QP stays feasible (slack) and
    # moves the command out of the contact by the full step.
    q_cmd = q - ROBOT.stiffness ** -1 * _ju() * 40.0
    r = solver.solve(q, q_cmd, q_cmd, [ContactTerm(_ju(), 40.0, 0.0)], 10.0)
    assert r.status == 0 and r.slack > 0
    assert _ju() @ (r.q_cmd - q_cmd) > 0
    assert r.f_pred[0] < 40.0


def test_a_force_the_model_says_no_step_can_hold_is_released_through_the_soft_rows():
    """A rigid contact measured at 5 N while the impedance is loaded as for 40 N (the quasi-static
    model then predicts about 40 N next tick whatever one step does, against a cap of
    max(f, f_max) = 10 N): the hard rows have no solution. The QP still solves, in one solve,
    says it used a soft row, and moves the command out of the contact by the full step of the
    joints that carry it; a proxsuite PRIMAL_INFEASIBLE is impossible."""
    q = ROBOT.home.copy()
    q_cmd = q - ROBOT.stiffness ** -1 * _ju() * 40.0
    r = qp().solve(q, q_cmd, q_cmd, [ContactTerm(_ju(), 5.0, 0.0)], 10.0)
    assert r.status == 0 and r.relaxed and not r.retried and not r.infeasible
    assert r.f_pred[0] > 10.0  # the model cannot do better in one step
    step = r.q_cmd - q_cmd
    carried = np.abs(_ju()) > 0
    np.testing.assert_allclose(np.abs(step[carried]), STEP[carried], rtol=1e-6)
    assert np.all(np.sign(step[carried]) == np.sign(_ju()[carried]))  # out of the contact


def test_the_soft_rows_are_unused_when_the_hard_rows_can_be_met():
    """The exact penalty: a contact at 8 N under its 10 N bound, pushed towards it; the soft rows
    stay at zero and the prediction stops at the bound."""
    solver = qp()
    q = ROBOT.home.copy()
    target = q - 0.3 * _ju() / np.linalg.norm(_ju())
    r = solver.solve(q, q, target, [ContactTerm(_ju(), 8.0, 1.0 / 300.0)], 10.0)
    assert r.status == 0 and not r.relaxed and r.slack < 1e-6 and r.f_pred[0] <= 10.0 + 1e-6


def test_leaving_a_contact_is_allowed():
    solver = qp()
    q = ROBOT.home.copy()
    away = q + 0.2 * _ju() / np.linalg.norm(_ju())
    r = solver.solve(q, q, away, [ContactTerm(_ju(), 0.2, 0.0)], 10.0)
    assert r.status == 0 and _ju() @ (r.q_cmd - q) > 0.5 * np.linalg.norm(STEP) * 0.1


@pytest.mark.parametrize("bad", ["q", "q_ref", "force", "Ju"])
def test_non_finite_input_holds_the_last_command(bad):
    solver = qp()
    q = ROBOT.home.copy()
    q_cmd = q + 0.001
    args = {"q": q.copy(), "q_ref": q + 0.05}
    c = ContactTerm(_ju(), 3.0, 0.0)
    if bad in args:
        args[bad][2] = np.nan
    elif bad == "force":
        c.force = np.nan
    else:
        c.Ju = c.Ju.copy()
        c.Ju[0] = np.inf
    r = solver.solve(args["q"], q_cmd, args["q_ref"], [c], 10.0)
    assert r.status == 1
    np.testing.assert_array_equal(r.q_cmd, q_cmd)


@pytest.mark.parametrize("bad", ["short Jacobian", "ragged", "negative compliance"])
def test_malformed_contact_data_holds_the_last_command(bad):
    solver = qp()
    q = ROBOT.home.copy()
    q_cmd = q + 0.001
    good = ContactTerm(_ju(), 3.0, 0.0)
    if bad == "short Jacobian":
        cs = [ContactTerm(_ju()[:5], 3.0, 0.0), ContactTerm(_ju()[:5], 1.0, 0.0)]
    elif bad == "ragged":
        cs = [good, ContactTerm(_ju()[:5], 1.0, 0.0)]
    else:
        cs = [good, ContactTerm(_ju(), 1.0, -1e-3)]
    r = solver.solve(q, q_cmd, q + 0.05, cs, 10.0)
    assert r.status == 1 and r.message
    np.testing.assert_array_equal(r.q_cmd, q_cmd)
    # and the solver still solves the next good tick
    assert solver.solve(q, q_cmd, q + 0.05, [good], 10.0).status == 0


@pytest.mark.parametrize("compliance", [1e-5, 1.0 / 300.0])
def test_contact_above_the_bound_is_released_not_pushed(compliance):
    """A contact that appears at twice the bound while the reference pushes into it: the
    predicted force never rises, and the command moves the link out along the normal."""
    solver = qp()
    Ju = _ju()
    q = ROBOT.home.copy()
    f = 20.0
    # the arm at rest against the contact: the command holds it there with Kq (q_cmd - q) = -Ju f
    q_cmd = q - Ju * f / ROBOT.stiffness
    q_ref = q - 0.05 * Ju / (Ju @ Ju)  # 5 cm deeper into the contact
    r = solver.solve(q, q_cmd, q_ref, [ContactTerm(Ju, f, compliance)], 10.0)
    assert r.status == 0, r.message
    assert r.f_pred[0] <= f + 1e-6
    assert r.f_pred[0] < f - 1e-3      # released
    assert Ju @ (r.q_pred - q) > 0     # out of the contact (Ju points out along the normal)


def _ju2():
    return np.array([0.1, -0.4, 0.05, 0.35, 0.1, 0.02, 0.05])


@pytest.mark.parametrize("grouped", [True, False])
def test_a_band_on_two_links_is_bounded_by_its_whole_load(grouped):
    """Two contacts of one band (group), the reference deep into both: their sum stops at the
    bound, where each alone would stop at the bound (twice the load). Without a group the
    sum does go past it, so the test can tell the two apart."""
    solver = qp()
    q = ROBOT.home.copy()
    q_cmd = q.copy()
    group = "band" if grouped else ""
    target = q - 0.3 * (_ju() + _ju2())
    for _ in range(400):
        terms = [ContactTerm(_ju(), 2.0, 1.0 / 300.0, group=group), ContactTerm(_ju2(), 2.0, 1.0 / 300.0, group=group)]
        r = solver.solve(q, q_cmd, target, terms, 10.0)
        assert r.status == 0, r.message
        assert np.all(r.f_pred <= 10.0 + 1e-6)
        if grouped:
            assert r.f_pred.sum() <= 10.0 + 1e-6
        q_cmd = r.q_cmd
    if grouped:
        assert r.f_pred.sum() > 9.9   # pushed up to the bound
    else:
        assert r.f_pred.sum() > 12.0  # each contact alone up to its bound


def test_a_band_above_its_load_bound_does_not_add_to_it():
    """Each contact under its own bound, their sum above it: the sum never grows."""
    solver = qp()
    q = ROBOT.home.copy()
    terms = [ContactTerm(_ju(), 7.0, 1.0 / 300.0, group="band"), ContactTerm(_ju2(), 6.0, 1.0 / 300.0, group="band")]
    q_cmd = q - (_ju() * 7.0 + _ju2() * 6.0) / ROBOT.stiffness  # at rest against both
    r = solver.solve(q, q_cmd, q - 0.3 * (_ju() + _ju2()), terms, 10.0)
    assert r.status == 0, r.message
    assert r.f_pred.sum() <= 13.0 + 1e-6
