"""Impact-safe execution at the largest cabinet pose error (ROS-free, real MuJoCo physics):
the planner's timing slows the robot where it may touch the real cabinet, and the first
impact stays below 1.1 f_max; at the joint-speed timing the same motion hits at over 10 f_max."""
import dataclasses
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "contact_aware_control" / "test"))

from closed_loop import run  # noqa: E402
from contact_aware_planning.planner import ReachPlanner  # noqa: E402
from contact_aware_planning.postprocess import impact_safe_timing, time_parameterize  # noqa: E402
from contact_aware_common.config import load_robot, load_scene  # noqa: E402
from franka_sim_bridge.simulator import FrankaSim  # noqa: E402

F_MAX = 15.0


def _impact_peak(slow: bool):
    """The wrist driven towards the front edge of the bay ceiling of the nominal cabinet; the
    real cabinet is 3 cm closer in x and y and turned by 0.05 rad (the trials' largest error),
    so the wrist meets the edge where the nominal plan has free space."""
    nominal = load_scene(str(ROOT / "test" / "scenes" / "cabinet_low.yaml"))
    robot = load_robot(nominal.robot)
    real = dataclasses.replace(nominal, pose_error=np.array([-0.03, -0.03, 0.0, 0.0, 0.0, -0.05]))
    a = robot.home.copy()
    through = a.copy()
    through[1], through[3] = 0.3, -2.0
    b = a + 0.5 * (through - a)
    planner = ReachPlanner(robot, nominal, impact_force=F_MAX)
    t, p, _ = time_parameterize([a, b], robot.dq_max, 0.2)
    if slow:
        t, p, _ = impact_safe_timing(t, p, planner.near_displacement, planner.v_impact)
    out = run(FrankaSim(robot, real), t, p, f_max=F_MAX, extra_ticks=300, velocity_scale=0.2)
    forces = np.array([max((f for (_, o), f in d.items() if o.startswith("cabinet/")), default=0.0)
                       for d in out.forces])
    assert forces.max() > 0, "the wrist must meet the real cabinet"
    first = int(np.argmax(forces > 0))
    return float(forces[first:first + 200].max()), t[-1]


@pytest.mark.parametrize("slow", [False, True])
def test_first_impact_below_the_limit_only_with_impact_safe_timing(slow):
    peak, duration = _impact_peak(slow)
    if slow:
        assert peak <= 1.1 * F_MAX, peak
        assert duration > 3.0
    else:
        assert peak > 10 * F_MAX, peak  # the same motion at planning speed
