"""ROS-free closed loop for tests: MuJoCo simulator + stiffness estimator + controller core.

Ground-truth contacts reach the controller one tick late (as over DDS), with the estimator's
stiffness, and are brought forward with the contact model (ControllerCore.contact_terms).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from contact_aware_control.controller import ContactInput, ControllerCore
from contact_aware_control.stiffness_estimation import StiffnessEstimator
from contact_aware_control.trajectory import JointTrajectory
from contact_aware_common.config import load_robot, load_scene
from franka_sim_bridge.simulator import FrankaSim

SCENES = Path(__file__).resolve().parents[2] / "test" / "scenes"


@dataclass
class Run:
    forces: list = field(default_factory=list)        # per tick: {(link, object): force}
    q: list = field(default_factory=list)
    q_ref: list = field(default_factory=list)
    estimates: list = field(default_factory=list)     # per tick: {(link, object): stiffness}
    statuses: list = field(default_factory=list)
    results: list = field(default_factory=list)      # per tick: (contacts seen, QP result)

    def peak(self, prefix="") -> float:
        return max((f for d in self.forces for (l, o), f in d.items() if o.startswith(prefix)), default=0.0)


def make_sim(scene, q_init=None):
    sc = load_scene(str(SCENES / f"{scene}.yaml")) if (SCENES / f"{scene}.yaml").exists() else load_scene(scene)
    return FrankaSim(load_robot(sc.robot), sc, q_init=q_init)


def run(sim, times, points, *, law="qp", f_max=8.0, extra_ticks=1500, delay=1, **kw) -> Run:
    ctl = ControllerCore(sim.robot, law=law, f_max=f_max, **kw)
    est = StiffnessEstimator()
    ctl.start(JointTrajectory(times, points), sim.time)
    out = Run()
    hist = []
    for _ in range(int(times[-1] * 1000) + extra_ticks):
        q = sim.q
        gt = sim.contacts()
        ctl.model.update(q)
        ks = est.update(q, [(c.link, c.object, c.position, c.force) for c in gt],
                        lambda i: ctl.model.reduced_jacobian(gt[i].link, gt[i].position, gt[i].normal))
        hist.append(([ContactInput(c.link, c.position, c.normal, c.force, k[0], c.object, k[1])
                      for c, k in zip(gt, ks)], q))
        contacts, q_c = hist[max(0, len(hist) - 1 - delay)]
        res = ctl.tick(sim.time, q, contacts, q_contacts=q_c)
        sim.set_command(res.q_cmd)
        sim.step()
        out.forces.append({(c.link, c.object): c.force for c in sim.contacts()})
        out.estimates.append({(c.link, c.object): k[0] for c, k in zip(gt, ks)})
        out.q.append(sim.q)
        out.q_ref.append(res.q_ref)
        out.statuses.append(res.result.status)
        out.results.append(([(c.link, c.object, round(c.force, 2), c.stiffness) for c in contacts], res.result))
    assert not sim.unstable, "MuJoCo reported an unstable simulation"
    return out
