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



@pytest.fixture
def action_server(rclpy_session):
    """The goal's own server, over DDS (accepts, executes for 1.5 s, succeeds), and a factory of
    a second server's result service on the same name, which answers every request at once with
    status UNKNOWN, as a server that does not know the goal does. Yields (name, make_other)."""
    import threading
    import time

    from rclpy.action import ActionServer
    from rclpy.callback_groups import ReentrantCallbackGroup
    from rclpy.executors import MultiThreadedExecutor

    from contact_aware_msgs.action import ExecuteTrajectory as A

    name = f"/test_action_results/execute_{time.monotonic_ns() % 10**9}"
    node = rclpy_session.create_node("own_server")

    def execute(handle):
        time.sleep(1.5)
        handle.succeed()
        return A.Result(error_code=A.Result.SUCCESS, message="reached the goal", duration=1.5)

    group = ReentrantCallbackGroup()
    server = ActionServer(node, A, name, execute_callback=execute, callback_group=group)
    executor = MultiThreadedExecutor(num_threads=4)
    executor.add_node(node)
    others = []

    def make_other(answers: list):
        other = rclpy_session.create_node(f"other_server_{len(others)}")

        def unknown(request, response):
            response.status = 0  # GoalStatus.STATUS_UNKNOWN, with an empty result
            answers.append(bytes(request.goal_id.uuid))
            return response
        srv = other.create_service(A.Impl.GetResultService, f"{name}/_action/get_result", unknown)
        executor.add_node(other)
        others.append(other)
        return other, srv

    stop = threading.Event()
    thread = threading.Thread(target=lambda: [executor.spin_once(timeout_sec=0.02) for _ in iter(stop.is_set, True)],
                              daemon=True)
    thread.start()
    yield name, make_other
    stop.set()
    thread.join(5)
    server.destroy()
    for n in [node] + others:
        executor.remove_node(n)
        n.destroy_node()


def _send(probe, name):
    from contact_aware_msgs.action import ExecuteTrajectory as A

    caller = probe.action(A, name)
    assert caller.wait_for_server(30)
    handle = caller.send(A.Goal(), timeout=30)
    assert handle.accepted
    return caller, handle


def test_one_unknown_answer_does_not_end_the_goal(probe, action_server):
    """A server that does not know the goal answers the first result request (empty result,
    error code 0) and goes away: ActionCaller.result asks again and takes the goal's own
    result, after its 1.5 s of execution."""
    import time

    name, make_other = action_server
    answers = []
    other, srv = make_other(answers)
    caller, handle = _send(probe, name)
    t0 = time.monotonic()
    got = {}

    def ask():
        got["r"] = caller.checked(handle, timeout=30, retry=0.3)
    import threading
    th = threading.Thread(target=ask)
    th.start()
    goal_id = bytes(handle.goal_id.uuid)
    assert probe.wait_for(lambda: goal_id in answers, 10), "the second server never answered the goal's request"
    other.destroy_service(srv)
    th.join(30)
    assert got["r"].message == "reached the goal" and time.monotonic() - t0 > 1.0


def test_a_second_server_that_keeps_answering_unknown_is_an_error_not_a_success(probe, action_server):
    name, make_other = action_server
    answers = []
    make_other(answers)
    caller, handle = _send(probe, name)
    with pytest.raises(RuntimeError, match="second server"):
        caller.checked(handle, timeout=30, retry=0.2)
    assert answers.count(bytes(handle.goal_id.uuid)) == 4
