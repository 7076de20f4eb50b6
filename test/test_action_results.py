"""Only the result responses our action servers send are taken (spinner.checked_result, used by
the demo and the tests' action helpers)."""
from __future__ import annotations

import pytest


def _response(action, status, **fields):
    r = action.Impl.GetResultService.Response()
    r.status = status
    for k, v in fields.items():
        setattr(r.result, k, v)
    return r


@pytest.mark.parametrize("action_name", ["ExecuteTrajectory", "PlanReach"])
def test_a_result_is_taken_only_with_a_status_that_agrees_with_its_error_code(action_name):
    from action_msgs.msg import GoalStatus

    from contact_aware_bringup.spinner import checked_result
    from contact_aware_msgs import action as actions

    A = getattr(actions, action_name)
    ok = A.Result.SUCCESS
    bad = next(v for k, v in vars(A.Result).items() if k.isupper() and isinstance(v, int) and v != ok)
    # what the servers send
    assert checked_result("a", _response(A, GoalStatus.STATUS_SUCCEEDED, error_code=ok, message="done"), ok).message == "done"
    assert checked_result("a", _response(A, GoalStatus.STATUS_ABORTED, error_code=bad), ok).error_code == bad
    assert checked_result("a", _response(A, GoalStatus.STATUS_CANCELED, error_code=bad), ok).error_code == bad
    # an unknown goal's answer, and rclpy's empty result after an execute callback raised:
    # both carry error code 0, which reads as SUCCESS
    for status in (GoalStatus.STATUS_UNKNOWN, GoalStatus.STATUS_ABORTED):
        with pytest.raises(RuntimeError, match="not a result its server sends"):
            checked_result("a", _response(A, status), ok)
    with pytest.raises(RuntimeError):
        checked_result("a", _response(A, GoalStatus.STATUS_SUCCEEDED, error_code=bad), ok)
