"""ROS-free closed loop for tests: MuJoCo simulator + contact estimation + controller core +
goal monitor, the same cores as the estimator and controller nodes (the nodes only add the
messages).

Ground-truth contacts reach the controller one tick late (as over DDS), with the estimator's
stiffness, and are brought forward with the contact model from the state they were measured
at (ControllerCore.tick's ``contacts_time``). The goal monitor's first outcome is kept in
``Run.outcome``; the loop runs on for ``extra_ticks`` after the trajectory's end regardless.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from contact_aware_control.contact_estimation import ContactEstimator, MeasuredContact
from contact_aware_control.controller import ContactInput, ControllerCore
from contact_aware_control.stiffness_estimation import StiffnessEstimator
from contact_aware_control.goal_monitor import GoalMonitor, MonitorConfig, Outcome, ee_distance_to
from contact_aware_control.trajectory import JointTrajectory
from contact_aware_common.config import load_robot, load_scene
from franka_sim_bridge.simulator import FrankaSim

SCENES = Path(__file__).resolve().parents[2] / "test" / "scenes"


@dataclass
class Run:
    forces: list = field(default_factory=list)        # per tick: {(link, object): force}
    q: list = field(default_factory=list)
    q_ref: list = field(default_factory=list)
    estimates: list = field(default_factory=list)     # per tick: {(link, object): stiffness given the controller}
    statuses: list = field(default_factory=list)
    results: list = field(default_factory=list)      # per tick: (contacts seen, QP result)
    outcome: Outcome | None = None                   # the goal monitor's verdict, when it ended

    def peak(self, prefix="") -> float:
        return max((f for d in self.forces for (l, o), f in d.items() if o.startswith(prefix)), default=0.0)


def make_sim(scene, q_init=None):
    sc = load_scene(str(SCENES / f"{scene}.yaml")) if (SCENES / f"{scene}.yaml").exists() else load_scene(scene)
    return FrankaSim(load_robot(sc.robot), sc, q_init=q_init)


def run(sim, times, points, *, law="qp", f_max=8.0, extra_ticks=1500, delay=1,
        monitor: MonitorConfig = MonitorConfig(), stop_at_outcome=False, estimator: dict | None = None,
        estimate=None, **kw) -> Run:
    """``stop_at_outcome``: when the goal monitor ends the goal, the core stops tracking and
    holds, as the controller node does (else the trajectory is tracked to the end);
    ``estimator``: the stiffness estimator's options (``StiffnessEstimator``'s keywords);
    ``estimate``: ``(true stiffness, estimate, variance) -> (stiffness, variance)``, what the
    controller is given instead of the estimator's output (an estimate of known error)."""
    ctl = ControllerCore(sim.robot, law=law, f_max=f_max, **kw)
    est = ContactEstimator(ctl.model, estimator=StiffnessEstimator(**(estimator or {})))
    traj = JointTrajectory(times, points)
    ctl.start(traj, sim.time)
    goal = GoalMonitor(traj.goal, traj.duration, f_max, sim.q, sim.time, monitor,
                       ee_distance=ee_distance_to(ctl.model, traj.goal))
    out = Run()
    hist = []
    for _ in range(int(times[-1] * 1000) + extra_ticks):
        q, t = sim.q, sim.time
        gt = sim.contacts()
        ests = est.update(q, [MeasuredContact(c.link, c.object, c.position, c.normal, c.force) for c in gt])
        seen = [(gt[e.index], e) for e in ests]
        given = [(e.stiffness, e.variance) if estimate is None else estimate(c.stiffness, e.stiffness, e.variance)
                 for c, e in seen]
        hist.append(([ContactInput(c.link, c.position, c.normal, e.force, k, c.object, v)
                      for (c, e), (k, v) in zip(seen, given)], t))
        contacts, t_c = hist[max(0, len(hist) - 1 - delay)]
        res = ctl.tick(t, q, contacts, contacts_time=t_c)
        if out.outcome is None:
            out.outcome = goal.step(t, ctl.trajectory_time(), q, res, elapsed=ctl.goal_time())
            if out.outcome is not None and stop_at_outcome:
                ctl.stop_tracking(None if out.outcome.code == "SUCCESS" else q)
        sim.set_command(res.q_cmd)
        sim.step()
        out.forces.append({(c.link, c.object): c.force for c in sim.contacts()})
        out.estimates.append({(c.link, c.object): k for (c, _), (k, _) in zip(seen, given)})
        out.q.append(sim.q)
        out.q_ref.append(res.q_ref)
        out.statuses.append(res.result.status)
        out.results.append(([(c.link, c.object, round(c.force, 2), c.stiffness) for c in contacts], res.result))
    assert not sim.unstable, "MuJoCo reported an unstable simulation"
    return out
