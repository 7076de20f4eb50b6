"""A contact particle filter over the scene's candidate contacts, ROS-free: which of the candidates
touch, when the torques alone cannot tell (Li, Zamora, Zheng, Coros, "Embracing Safe Contacts with
Contact-aware Planning and Control": the controller's bound needs each contact's link, point and
normal; in the spirit of Manuelli and Tedrake's contact particle filter, 2016).

NNLS over every candidate (``contact_localization``, step 2) spreads a torque over all the
candidates that explain part of it: two candidates with near-parallel rows ``Ju_i`` share the
force, and a torque that one contact explains is published as three smaller ones on links that
touch nothing. The controller then bounds the wrong links, and the real contact's force is
underestimated. A particle filter keeps a few hypotheses of *which* candidates touch and lets the
torques of successive states choose among them.

* **A particle** is a contact set S: at most ``max_contacts`` candidates, named by their keys
  (link, object, side, slot), which stay the same across the candidate refreshes. A candidate is
  a surface point of a link near an object (``ContactLocalizer``'s ``candidate_points`` per link
  and object): the particles move over the surface points the scene allows. A point that is no
  longer a candidate after a refresh becomes its link's nearest point on that object.
* **Its forces** solve the NNLS of the localiser restricted to S's columns (its cone
  directions): ``f_S = argmin_{f >= 0} ||A_S f - r||^2 + rho ||f||^2``. The forces are not
  sampled: given S they are a convex problem (as in the contact particle filter, where each
  particle's force is the QP's).
* **Its weight** is multiplied at every filter step by the penalised likelihood

      w_S <- w_S exp(-(||A_S f_S - r||^2 + sum_{c in S} tau_c^2) / (2 sigma^2)),

  with sigma the residual's spread (torque noise and model error, ``sigma``) and tau_c the
  torque a contact must explain to be worth adding (``contact_torque``; ``unlikely_torque`` for a
  link outside ``band_contact_links`` on a band, which the planner keeps off the bands). The
  penalty is the prior over contact sets: the fewest contacts that explain the torque.
* **The motion model** (each filter step, before the weights) moves a particle with probability
  ``move_probability``: it drops one of its contacts, adds a candidate, or swaps one for another
  candidate: another point of the same link on the same object (a step over the surface) or a
  point of another link on that object. An added candidate is drawn where the published set's
  residual calls for it (``_proposal``), as the contact particle filter adds particles where the
  residual is large.
* **Resampling** (systematic) when the effective sample size falls below half the particles.
  The published set is the particle of largest weight, which the motion model leaves in place.
* **Its rate.** The filter steps every ``filter_states`` states (the contact set changes over
  tens of milliseconds, slower than the driver's torque filter lets a change show); in between,
  only the published set's forces are solved, on every state's torques.

What it costs: on a filter step, one small NNLS per distinct set of the particles (the particles share sets),
warm-started from the same set's last solution (``ContactLocalizer._nnls``): mostly one 7 x 7
Cholesky each. The full NNLS over every candidate is not solved.
"""
from __future__ import annotations

import numpy as np


class ContactParticleFilter:
    def __init__(self, particles=16, max_contacts=3, sigma=0.3, contact_torque=0.3, unlikely_torque=0.5,
                 move_probability=0.25, filter_states=5, seed=0):
        if int(particles) < 1 or int(max_contacts) < 1:
            raise ValueError("particles and max_contacts must be >= 1")
        if not (sigma > 0 and contact_torque >= 0 and unlikely_torque >= 0 and 0 <= move_probability <= 1):
            raise ValueError("sigma must be > 0, the torques >= 0, move_probability in [0, 1]")
        self.n, self.max_contacts = int(particles), int(max_contacts)
        self.two_sigma2 = 2.0 * float(sigma) ** 2
        self.cost = (float(contact_torque) ** 2, float(unlikely_torque) ** 2)
        self.move_probability = float(move_probability)
        self.filter_states = int(filter_states)
        if self.filter_states < 1:
            raise ValueError(f"filter_states must be >= 1, got {filter_states}")
        self._states = 0
        self.rng = np.random.default_rng(seed)
        self.sets: list[frozenset] = [frozenset()] * self.n
        self.log_w = np.zeros(self.n)
        self.best: frozenset = frozenset()

    def step(self, A, r, keys, bounds, objects, unlikely, solve) -> np.ndarray:
        """One state: the columns' forces of the most likely contact set (0 outside it).

        A (n x columns) and r (n) are the localiser's NNLS problem, ``keys[g]`` the key of
        candidate g, whose columns are ``bounds[g]:bounds[g+1]``; ``objects[g]`` its object,
        ``unlikely[g]`` whether it is a link outside ``band_contact_links`` on a band.
        ``solve(cols, name)`` is the NNLS on the columns ``cols`` (a problem called ``name``
        from one state to the next: the localiser warm-starts it)."""
        index = {k: g for g, k in enumerate(keys)}
        self._states += 1
        if self._states % self.filter_states and all(k in index for k in self.best):
            return self._solve(A, r, self.best, index, bounds, unlikely, solve)[0]  # between steps
        group = {}
        for k in keys:  # a point gone at a refresh: the nearest point of its (link, object, side)
            group.setdefault(k[:3], k)
        sets = [frozenset(k if k in index else group[k[:3]] for k in s if k in index or k[:3] in group)
                for s in self.sets]
        top = int(np.argmax(self.log_w))  # the published set stays a hypothesis: it does not move
        solved = {sets[top]: self._solve(A, r, sets[top], index, bounds, unlikely, solve)}
        propose = self._proposal(A, r - A @ solved[sets[top]][0], bounds)
        sets = [s if i == top else self._move(s, index, keys, objects, propose) for i, s in enumerate(sets)]
        for s in sets:
            if s not in solved:
                solved[s] = self._solve(A, r, s, index, bounds, unlikely, solve)
        self.log_w = self.log_w + np.array([solved[s][1] for s in sets])
        self.log_w -= self.log_w.max()
        self.sets = sets
        self.best = sets[int(np.argmax(self.log_w))]
        w = np.exp(self.log_w)
        if w.sum() ** 2 < 0.5 * self.n * np.sum(w * w):
            self._resample(w)
        return solved[self.best][0]

    @staticmethod
    def _proposal(A, e, bounds) -> np.ndarray:
        """Where an added contact is drawn: candidate g with probability proportional to how
        much torque its best column explains of the published set's residual e,
        ``max(0, max_j A_j^T e / |A_j|)`` over its columns j, plus a floor of a tenth of the
        mean, so that every candidate can enter."""
        g = np.maximum(A.T @ e, 0.0) / np.maximum(np.linalg.norm(A, axis=0), 1e-12)
        score = np.maximum.reduceat(g, bounds[:-1])
        score = score + 0.1 * max(float(score.mean()), 1e-9)
        return score / score.sum()

    def _move(self, s: frozenset, index, keys, objects, propose) -> frozenset:
        if self.rng.random() >= self.move_probability or not keys:
            return s
        u = self.rng.random()
        members = sorted(s)  # not the set's order, which follows the strings' hashes: reproducible
        if s and (u < 1 / 3 or len(s) >= self.max_contacts and u < 2 / 3):
            return s - {members[self.rng.integers(len(s))]}             # drop one
        if s and u < 2 / 3:          # swap one: another point of its link, or a link on its object
            k = members[self.rng.integers(len(s))]
            near = self.rng.random() < 0.5
            mates = [j for j, o in enumerate(objects) if o == objects[index[k]] and keys[j] not in s
                     and (not near or keys[j][:3] == k[:3])]
            return s - {k} | {keys[mates[self.rng.integers(len(mates))]]} if mates else s
        if len(s) < self.max_contacts:                                  # add one, as the data call
            return s | {keys[int(self.rng.choice(len(keys), p=propose))]}
        return s

    def _solve(self, A, r, s, index, bounds, unlikely, solve) -> tuple[np.ndarray, float]:
        """The set's column forces and its log-likelihood increment."""
        f = np.zeros(A.shape[1])
        if not s:
            return f, -float(r @ r) / self.two_sigma2
        cols = np.concatenate([np.arange(bounds[index[k]], bounds[index[k] + 1]) for k in sorted(s)])
        x = solve(cols, s)
        f[cols] = x
        penalty = sum(self.cost[bool(unlikely[index[k]])] for k in s)
        res = float(np.sum((A[:, cols] @ x - r) ** 2))  # the set's columns only: the rest are zero
        return f, -(res + penalty) / self.two_sigma2

    def _resample(self, w):
        positions = (self.rng.random() + np.arange(self.n)) / self.n
        idx = np.minimum(np.searchsorted(np.cumsum(w / w.sum()), positions), self.n - 1)
        self.sets = [self.sets[i] for i in idx]
        self.log_w = np.zeros(self.n)
