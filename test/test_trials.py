"""The randomized trials tool: variants inside the documented ranges, and three variants run
through the whole pipeline (every node, lockstep) and judged from the ground truth in their bags."""
import json
import math
import subprocess
import sys
from dataclasses import asdict

import numpy as np
import pytest
import yaml

from contact_aware_bringup import trials
from contact_aware_bringup.processes import ros_env
from contact_aware_common.config import config_dir, load_robot, load_scene

BANDS = ["band_low", "band_high"]
# Three of the 50 variants of seed 1, among the fastest, in mode BELOW: 1 (a stiff band_high,
# f_max 20 N) has ended both without a plan and stuck at the force bound, 2 and 4 reach the
# goal through the bands.
CI_VARIANTS = "1,2,4"


def test_variants_are_reproducible_inside_the_ranges_and_valid_scenes(tmp_path):
    a = trials.sample_variants(50, 1, BANDS)
    assert [asdict(v) for v in a] == [asdict(v) for v in trials.sample_variants(50, 1, BANDS)]
    assert [asdict(v) for v in a] != [asdict(v) for v in trials.sample_variants(50, 2, BANDS)]
    R = trials.RANGES
    for v in a:
        for b in BANDS:
            assert R["band_stiffness"][0] <= v.band_stiffness[b] <= R["band_stiffness"][1]
            assert R["band_rest_fraction"][0] <= v.band_rest_fraction[b] <= R["band_rest_fraction"][1]
            assert R["band_height"][b][0] <= v.band_height[b] <= R["band_height"][b][1]
        assert max(abs(v.pose_error[0]), abs(v.pose_error[1])) <= R["pose_error_xy"]
        assert abs(v.pose_error[2]) <= R["pose_error_yaw"]
        for d, (lo, hi) in zip(v.goal_offset, R["goal_offset"]):
            assert lo <= d <= hi
        assert v.force_limit in R["force_limit"] and v.plan_mode in R["plan_mode"]
    # log-uniform stiffness: both decades are sampled
    ks = np.array([v.band_stiffness["band_low"] for v in a])
    assert (ks < 200).sum() > 5 and (ks > 400).sum() > 5
    base = yaml.safe_load((config_dir() / "scenes" / "stowing.yaml").read_text())
    nominal = load_scene("stowing")
    for v in a[:10]:
        path = tmp_path / f"v{v.index}.yaml"
        path.write_text(yaml.safe_dump(trials.variant_scene(base, v)))
        s = load_scene(str(path))  # every variant is a valid scene
        np.testing.assert_allclose(s.goal.position - nominal.goal.position, v.goal_offset)
        np.testing.assert_allclose(s.pose_error[[0, 1, 5]], v.pose_error)
        for b in s.bands:
            assert b.stiffness == pytest.approx(v.band_stiffness[b.name])
            assert b.rest_length == pytest.approx(v.band_rest_fraction[b.name] * b.anchor_distance)
            assert b.start[2] == b.end[2] == pytest.approx(v.band_height[b.name])


@pytest.fixture(scope="module")
def trial_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("trials")
    p = subprocess.run([sys.executable, "-m", "contact_aware_bringup.trials", "--n", "50", "--seed", "1",
                        "--only", CI_VARIANTS, "--out", str(out)], env=ros_env(), capture_output=True, text=True,
                       timeout=2400)
    assert p.returncode == 0, p.stdout[-3000:] + p.stderr[-3000:]
    return out, json.loads((out / "trials.json").read_text()), p.stdout


def test_ci_variants_are_safe_by_the_ground_truth_in_their_bags(trial_run):
    out, doc, stdout = trial_run
    runs = doc["runs"]
    assert [r["index"] for r in runs] == [int(i) for i in CI_VARIANTS.split(",")]
    for r in runs:
        v = r["verdict"]
        assert v["safe"], (r["label"], v["reasons"], stdout[-3000:])
        assert v["commands"] > 500 and v["bad_commands"] == 0 and not v["sim_fault"]
        assert v["peak_force"] <= 1.1 * r["variant"]["force_limit"]
        # the planner kept the band model's load within f_max (the demo passes it as band_force_limit)
        if r["plan_code"] == 0:
            # (checked states are 0.02 rad apart; the trajectory's points lie between them: 5 %)
            assert r["planned_band_load"] and max(r["planned_band_load"].values()) <= 1.05 * r["variant"]["force_limit"]
        # a run that the nodes call a success is one by the ground truth, too
        if r["reported_success"]:
            assert v["success"], v["reasons"]
    assert any(r["verdict"]["success"] for r in runs)
    assert (out / "trials.csv").read_text().count("\n") == len(runs) + 1
    assert (out / "trials.png").stat().st_size > 1000
    t = doc["totals"]["qp"]
    assert t["runs"] == 3 and t["safe"] == 3



def test_the_tool_refuses_an_output_that_already_holds_its_runs(trial_run):
    out, _, _ = trial_run
    before = (out / "trials.csv").read_text()
    p = subprocess.run([sys.executable, "-m", "contact_aware_bringup.trials", "--n", "50", "--seed", "1",
                        "--only", CI_VARIANTS, "--out", str(out)], env=ros_env(), capture_output=True, text=True,
                       timeout=300)
    assert p.returncode == 2 and "already holds the runs qp_001, qp_002, qp_004" in p.stderr, p.stderr
    assert (out / "trials.csv").read_text() == before


def test_the_replan_tool_plans_a_trials_run_again_without_ros(trial_run):
    """``python -m contact_aware_bringup.replan DIR``: the planner as the node builds it, asked the
    run's request; variant 2 (mode below) plans in the node and ROS-free."""
    out, report, _ = trial_run
    row = next(r for r in report["runs"] if r["index"] == 2)
    p = subprocess.run([sys.executable, "-m", "contact_aware_bringup.replan", str(out), "--only", "2"],
                       env=ros_env(), capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr[-3000:]
    line = next(l for l in p.stdout.splitlines() if l.strip().startswith("qp_002"))
    assert line.split()[2] == f"{float(row['planning_time']):.2f}"          # the node's time, from the table
    assert "/ planned in mode 2" in line, p.stdout
    assert ("planned by both" in p.stdout) == row["plan"].startswith("planned"), p.stdout

def test_the_judge_fails_a_run_above_the_limit_or_away_from_the_goal(trial_run):
    _, doc, _ = trial_run
    r = max(doc["runs"], key=lambda r: r["verdict"]["peak_force"])
    peak = r["verdict"]["peak_force"]
    assert peak > 1.0
    from pathlib import Path

    bag = Path(r["run_dir"])  # a bag directory
    scene = load_scene(str(Path(r["run_dir"]) / "scene.yaml"))
    robot = load_robot(scene.robot)
    tight = trials.judge(bag, scene.goal.position, peak / 1.5, robot)  # the same run, a lower f_max
    assert not tight.safe and not tight.success and tight.samples_above > 0
    assert tight.peak_force == pytest.approx(peak)
    far = trials.judge(bag, scene.goal.position + np.array([0.0, 0.0, 0.05]), 1e6, robot)
    assert far.safe and not far.success and math.isfinite(far.final_error) and far.final_error > 0.03
    # the restricted-link figure: the same run judged with the peak's link taken out of the
    # robot's band_contact_links has that link's band force as its restricted peak
    link, obj = r["verdict"]["peak_where"].split("/", 1)
    bands = [b.name for b in scene.bands]
    if obj in bands:
        from dataclasses import replace

        narrow = replace(robot, band_contact_links=[name for name in robot.band_contact_links if name != link])
        v = trials.judge(bag, scene.goal.position, 1e6, narrow, bands)
        assert v.restricted_peak == pytest.approx(peak) and v.restricted_where == r["verdict"]["peak_where"]
        assert trials.judge(bag, scene.goal.position, 1e6, narrow).restricted_peak == 0.0  # no band names
    assert r["verdict"]["restricted_peak"] <= peak


def test_demo_variants_reproduce_the_demo_scene(tmp_path):
    base = yaml.safe_load((config_dir() / "scenes" / "stowing.yaml").read_text())
    nominal = load_scene("stowing")
    vs = trials.demo_variants(nominal, range(3))
    assert [v.planner_seed for v in vs] == [0, 1, 2] and all(v.force_limit == 15.0 for v in vs)
    path = tmp_path / "demo.yaml"
    path.write_text(yaml.safe_dump(trials.variant_scene(base, vs[1])))
    s = load_scene(str(path))
    np.testing.assert_allclose(s.pose_error, nominal.pose_error)
    np.testing.assert_allclose(s.goal.position, nominal.goal.position)
    for a, b in zip(s.bands, nominal.bands):
        assert (a.stiffness, a.rest_length) == pytest.approx((b.stiffness, b.rest_length))
        np.testing.assert_allclose(a.start, b.start)


def test_a_variant_whose_goals_need_more_band_force_than_f_max_gets_no_plan_and_the_reason(tmp_path):
    """Variant 3 of seed 1 (band_low 1124 N/m at 10 % pretension, mode ABOVE, f_max 15 N): on
    8c809f1, before the planner bounded the band force, it was planned into a band load of 141 N
    in the band model and stuck at the controller's bound. Now every goal is refused, and the
    message says why and by how much; on length alone the same goals are valid."""
    from contact_aware_planning.planner import NO_PATH, PlanRequest, ReachPlanner

    v = trials.sample_variants(50, 1, BANDS)[3]
    assert v.plan_mode == "above" and v.force_limit == 15.0
    base = yaml.safe_load((config_dir() / "scenes" / "stowing.yaml").read_text())
    path = tmp_path / "v3.yaml"
    path.write_text(yaml.safe_dump(trials.variant_scene(base, v)))
    scene = load_scene(str(path))
    robot = load_robot(scene.robot)
    req = PlanRequest(scene.goal.position, scene.goal.orientation, mode=1, seed=v.planner_seed, time_limit=20.0)
    r = ReachPlanner(robot, scene, band_force_limit=15.0).plan(robot.home, req)
    assert r.code == NO_PATH, r.message
    assert "above the band force limit" in r.message and "the least band force among those is" in r.message
    least = float(r.message.split("the least band force among those is ")[1].split(" N")[0])
    assert least > 15.0
    free = ReachPlanner(robot, scene)
    cands, _ = free.goal_candidates(robot.home, req, np.random.default_rng(v.planner_seed))
    assert 1 in cands
    loads = [max(b.load for b in free.ev.evaluate(q, cands[1][1]).bands) for q in cands[1][0]]
    assert min(loads) > 15.0
