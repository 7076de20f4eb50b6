"""Node parameters over DDS: an invalid value stops the node at start with its name, and a
parameter the node reads only at start is read-only (ros2 param set is refused, not ignored);
the descriptor carries the schema's description and range (ros2 param describe)."""
import time

from rcl_interfaces.msg import Parameter as ParameterMsg, ParameterType, ParameterValue
from rcl_interfaces.srv import DescribeParameters, SetParameters


def test_an_invalid_parameter_stops_the_node_with_its_name(launch):
    ctl = launch("contact_aware_control.controller_node", {"velocity_scale": -1.0}, name="controller")
    assert ctl.wait(60) == 2
    assert "parameter 'velocity_scale' must be > 0.0, <= 1.0, got -1.0" in ctl.output
    ctl = launch("contact_aware_control.controller_node", {"scene": "no_such_scene"}, name="controller")
    assert ctl.wait(60) == 2 and "no_such_scene" in ctl.output  # the impact bound's scene
    sim = launch("franka_sim_bridge.sim_bridge_node", {"home": [0.1, 0.2]}, name="sim")
    assert sim.wait(60) == 2 and "parameter 'home' must be empty or have 7 values" in sim.output


def _call(probe, srv_type, name, request, timeout=30.0):
    client = probe.call(probe.node.create_client, srv_type, name)
    assert probe.wait_for(lambda: client.service_is_ready(), timeout), f"no service {name}"
    future = probe.call(client.call_async, request)
    assert probe.wait_for(future.done, timeout)
    return future.result()


def test_parameters_are_read_only_and_described(probe, launch):
    est = launch("contact_aware_control.estimator_node", {"forgetting": 0.97}, name="estimator")
    assert est.wait_for_output("stiffness estimator for panda", 60), est.output
    req = SetParameters.Request(parameters=[ParameterMsg(
        name="forgetting", value=ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=0.5))])
    res = _call(probe, SetParameters, "/stiffness_estimator/set_parameters", req)
    assert not res.results[0].successful and "read-only" in res.results[0].reason
    d = _call(probe, DescribeParameters, "/stiffness_estimator/describe_parameters",
              DescribeParameters.Request(names=["forgetting", "force_source"])).descriptors
    assert d[0].read_only and d[0].type == ParameterType.PARAMETER_DOUBLE and "forgetting" in d[0].description
    assert d[0].floating_point_range[0].from_value == 0.5 and d[0].floating_point_range[0].to_value == 1.0
    assert "one of ['measured', 'joint_torque']" in d[1].description
    time.sleep(0.1)
    assert est.alive()
