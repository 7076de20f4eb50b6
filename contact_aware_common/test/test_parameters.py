"""Parameter schemas (generate_parameter_library's format) and the shipped parameters file."""
import math

import pytest

from contact_aware_common import parameters as P
from contact_aware_common.config import ConfigError, load_params_file

SCHEMAS = {  # node name -> (package, schema)
    "contact_aware_controller": ("contact_aware_control", "controller"),
    "stiffness_estimator": ("contact_aware_control", "estimator"),
    "contact_localizer": ("contact_aware_control", "localizer"),
    "contact_aware_planner": ("contact_aware_planning", "planner"),
    "franka_sim_bridge": ("franka_sim_bridge", "sim_bridge"),
}


@pytest.mark.parametrize("node", sorted(SCHEMAS))
def test_every_schema_loads_with_valid_defaults_and_descriptions(node):
    name, specs = P.load_schema(P.schema_file(*SCHEMAS[node]))
    assert name == node and specs
    for spec in specs.values():
        assert spec.description and spec.read_only  # the nodes read their parameters once
        assert P.check(spec, spec.default) == ""


def test_the_demo_parameters_file_names_known_parameters_with_valid_values():
    _, params = load_params_file("stowing")
    assert set(params) == set(SCHEMAS)
    for node, values in params.items():
        _, specs = P.load_schema(P.schema_file(*SCHEMAS[node]))
        unknown = set(values) - set(specs)
        assert not unknown, (node, unknown)
        for k, v in values.items():
            assert P.check(specs[k], v) == "", (node, k, v)


def test_defaults_agree_between_the_nodes_and_the_demo():
    """One force limit, one velocity scale, one collision margin: the defaults are the demo's."""
    _, params = load_params_file("stowing")
    for node, key in (("contact_aware_controller", "force_limit"), ("contact_aware_planner", "velocity_scale"),
                      ("contact_aware_planner", "collision_margin"), ("contact_aware_planner", "impact_force"),
                      ("contact_aware_planner", "band_force_limit"), ("franka_sim_bridge", "lockstep_timeout")):
        default = P.load_schema(P.schema_file(*SCHEMAS[node]))[1][key].default
        assert params[node][key] == default, (node, key)
    assert params["contact_aware_planner"]["impact_force"] == params["contact_aware_controller"]["force_limit"]
    assert params["contact_aware_planner"]["band_force_limit"] == params["contact_aware_controller"]["force_limit"]



@pytest.mark.parametrize("s, value, words", [
    (P.ParameterSpec("p", "double", 1.0, validation={"gt<>": [0.0]}), -1.0, "must be > 0.0"),
    (P.ParameterSpec("p", "double", 1.0, validation={"gt<>": [0.0]}), math.nan, "finite"),
    (P.ParameterSpec("p", "double", 1.0), math.inf, "finite"),
    (P.ParameterSpec("p", "double", 1.0), "fast", "must be a double"),
    (P.ParameterSpec("p", "int", 1, validation={"bounds<>": [1, 10]}), 11, "in [1, 10]"),
    (P.ParameterSpec("p", "string", "qp", validation={"one_of<>": [["qp", "plain"]]}), "pid", "one of"),
    (P.ParameterSpec("p", "double_array", [0.0, 0.0, 0.0], validation={"fixed_size<>": [3]}), [0.1], "exactly 3"),
    (P.ParameterSpec("p", "double_array", [0.0], validation={"element_bounds<>": [0.0, 1.0]}), [2.0], "each entry"),
    (P.ParameterSpec("p", "double_array", []), [1.0, math.nan], "finite"),
])
def test_invalid_values_are_named(s, value, words):
    assert words in P.check(s, value)


def test_a_broken_schema_is_a_clear_error(tmp_path):
    f = tmp_path / "bad.yaml"
    f.write_text("node:\n  x:\n    type: float\n    default_value: 1.0\n")
    with pytest.raises(ConfigError, match="parameter 'x' needs a type"):
        P.load_schema(f)
    f.write_text("node:\n  x:\n    type: double\n    default_value: -1.0\n    validation:\n      gt<>: [0.0]\n")
    with pytest.raises(ConfigError, match="the default value must be > 0.0"):
        P.load_schema(f)
    f.write_text("node:\n  x:\n    type: double\n    default_value: 1.0\n    validation:\n      positive: []\n")
    with pytest.raises(ConfigError, match="validation must map validators"):
        P.load_schema(f)


def test_a_broken_parameters_file_is_a_clear_error(tmp_path):
    f = tmp_path / "p.yaml"
    f.write_text("contact_aware_controller:\n  force_limit: 15.0\n")
    with pytest.raises(ConfigError, match="exactly one mapping, 'ros__parameters'"):
        load_params_file(str(f))


def test_stamps_of_whole_seconds_from_accumulated_float_time():
    """The simulator's time is a sum of 1 ms steps; 10 000 of them are 9.99999999999 s, which
    was stamped (9, 0), a state 1 s in the past (the controller's clock then jumped a second)."""
    from contact_aware_common import ros_interface as ri

    t = 0.0
    last = -1.0
    for _ in range(12_000):
        t += 0.001
        s = ri.stamp_from_seconds(t)
        assert 0 <= s.nanosec < 1_000_000_000
        v = ri.seconds_from_stamp(s)
        assert abs(v - t) < 1e-9 and v > last
        last = v
