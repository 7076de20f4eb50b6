"""Validation of the scene and robot files: errors name the field."""
import textwrap

import numpy as np
import pytest
import yaml

from contact_aware_common.config import (ConfigError, config_dir, load_robot, load_scene, pose_from_matrix,
                                         pose_matrix)


def test_shipped_files_load():
    robot = load_robot("panda")
    assert robot.n == 7 and robot.joint_names[0] == "panda_joint1"
    assert robot.within_limits(robot.home)
    fr3 = load_robot("fr3")
    assert fr3.joint_names[3] == "fr3_joint4" and fr3.q_max[5] > robot.q_max[5]
    scene = load_scene("stowing")
    assert len(scene.bands) == 2 and scene.goal is not None
    for band in scene.bands:
        assert band.max_length >= band.anchor_distance > band.rest_length
    assert np.linalg.norm(scene.pose_error[:3]) > 0.01


def test_pose_from_matrix_inverts_pose_matrix():
    for pose in ([0.5, -0.1, 0.2, 0.3, -0.4, 2.5], [0, 0, 0, 0, 0, 0], [1, 2, 3, -3.0, 1.2, -0.05]):
        np.testing.assert_allclose(pose_from_matrix(pose_matrix(pose)), pose, atol=1e-12)


def test_a_scene_with_its_pose_known_is_the_real_cabinet_as_nominal():
    """The diagnostic copy (``with_known_pose``): its nominal cabinet and bands are where the
    original's real (simulated) ones are, and the original is left as it was."""
    scene = load_scene("stowing")
    error = scene.pose_error.copy()
    known = scene.with_known_pose()
    np.testing.assert_allclose(known.cabinet_transform(with_error=False), scene.cabinet_transform(with_error=True),
                               atol=1e-12)
    assert not np.any(known.pose_error)
    for band in scene.bands:
        np.testing.assert_allclose(known.band_anchors(band, with_error=False),
                                   scene.band_anchors(band, with_error=True), atol=1e-12)
    np.testing.assert_array_equal(scene.pose_error, error)
    assert not np.allclose(scene.cabinet_transform(with_error=False), scene.cabinet_transform(with_error=True))


def _write_variant(tmp_path, mutate):
    data = yaml.safe_load((config_dir() / "scenes" / "stowing.yaml").read_text())
    mutate(data["scene"])
    p = tmp_path / "broken.yaml"
    p.write_text(yaml.safe_dump(data))
    return str(p)


@pytest.mark.parametrize("mutate, field", [
    (lambda s: s.update(colour="red"), "scene.colour"),
    (lambda s: s["bands"][0].pop("stiffness"), "scene.bands[0].stiffness"),
    (lambda s: s["bands"][1].__setitem__("stiffness", -5.0), "scene.bands[1].stiffness"),
    (lambda s: s["bands"][0].__setitem__("max_length", 0.3), "scene.bands[0].max_length"),
    (lambda s: s["cabinet"]["boxes"][2].__setitem__("size", [0.4, -0.1, 0.02]), "scene.cabinet.boxes[2].size"),
    (lambda s: s["cabinet"].__setitem__("pose", [0.5, 0.0]), "scene.cabinet.pose"),
    (lambda s: s["goal"].__setitem__("orientation", [0.0, 0.0, 0.0, 2.0]), "scene.goal.orientation"),
    (lambda s: s["bands"][0].__setitem__("strech", 1.0), "scene.bands[0].strech"),
])
def test_broken_scene_names_the_field(tmp_path, mutate, field):
    path = _write_variant(tmp_path, mutate)
    with pytest.raises(ConfigError) as e:
        load_scene(path)
    assert field in str(e.value)


def test_not_yaml(tmp_path):
    p = tmp_path / "x.yaml"
    p.write_text(textwrap.dedent("scene: [unclosed\n"))
    with pytest.raises(ConfigError, match="not valid YAML"):
        load_scene(str(p))


def test_mujoco_warnings_go_to_stderr_not_to_a_log_file_in_the_working_directory(tmp_path):
    """MuJoCo's default handler appends to MUJOCO_LOG.TXT in the working directory."""
    import subprocess
    import sys

    code = ("import mujoco, contact_aware_common.scene_builder\n"
            "m = mujoco.MjModel.from_xml_string('<mujoco><worldbody><body><joint/><geom size=\".1\"/>"
            "</body></worldbody></mujoco>')\n"
            "d = mujoco.MjData(m); d.qpos[:] = float('nan'); mujoco.mj_step(m, d)\n")
    r = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert "[mujoco] warning: Nan, Inf or huge value in QPOS" in r.stderr
    assert not (tmp_path / "MUJOCO_LOG.TXT").exists()
