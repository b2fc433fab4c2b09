"""Policies by name for the command lines: ``pretrained``, ``autopilot``, ``random`` or a path.

A :class:`PolicySource` makes one controller per ship (``source.make(env, ship)``): a callable
``controller(observation) -> action`` (shape (1,), in [-1, 1]) with an optional ``reset()``
called after every ``env.reset()``. Learned policies (``smasv_mj.agents.load_policy``) are
stateless and shared by every ship; the autopilot and the random policy keep per-ship state.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from smasv_mj.colregs import SAFE_DISTANCE_M
from smasv_mj.evaluation.autopilot_policy import AutopilotPolicy

TEACHER_SPECS = ("teacher", "teacher-13d-17b", "teacher-13d-17b-obstacles")
"""The ``--policy`` names of the COLREGs teacher (:class:`TeacherPolicy`)."""
BUILTIN = ("pretrained", "autopilot", "random", *TEACHER_SPECS)
TEACHER_BASE = "pretrained-static"
"""Where the teacher is silent, the ``teacher`` policies steer with this shipped policy."""
TEACHER_OBSTACLE_M = SAFE_DISTANCE_M
"""``teacher-13d-17b-obstacles``' lidar clearance: the paper's 0.5 nm safe distance, m."""


class RandomPolicy:
    """Uniform random rudder commands in [-1, 1] (seeded): the floor of every table."""

    name = "random"

    def __init__(self, seed: int = 0):
        self.seed = int(seed)
        self.reset()

    def reset(self) -> None:
        self._rng = np.random.default_rng(self.seed)

    def __call__(self, observation=None) -> np.ndarray:
        return self._rng.uniform(-1.0, 1.0, size=1)


class TeacherPolicy:
    """The COLREGs teacher (:mod:`smasv_mj.tasks.colregs_teacher`) steering where it says the
    Rules ask the own ship to act, ``base`` (a learned policy) elsewhere: the reference the
    policies trained with it are measured against. Built on its first observation (the
    teacher needs the observation's keys and sizes)."""

    def __init__(self, base, rules_13d_17b: bool = False, obstacle_m: float | None = None):
        self.base, self.rules_13d_17b, self._teacher = base, bool(rules_13d_17b), None
        self.obstacle_m = obstacle_m
        self.name = "teacher-13d-17b" if rules_13d_17b else "teacher"
        if obstacle_m is not None:
            self.name += "-obstacles"

    def __call__(self, observation) -> np.ndarray:
        from smasv_mj.tasks.colregs_teacher import ColregsTeacher

        keys = list(observation)
        if self._teacher is None:
            sizes = [int(np.asarray(observation[k]).size) for k in keys]
            self._teacher = ColregsTeacher(
                keys,
                sizes,
                rules_13d_17b=self.rules_13d_17b,
                obstacle_clearance_m=self.obstacle_m,
            )
        flat = np.concatenate([np.asarray(observation[k], float).ravel() for k in keys])
        action, acts = self._teacher(flat)
        return np.asarray(action, float) if acts else self.base(observation)


@dataclass
class PolicySource:
    """What ``--policy`` named, and how to make a controller for one ship of an env."""

    spec: str
    label: str
    _learned: object | None = field(default=None, repr=False)
    seed: int = 0

    def make(self, env, ship: str = "own"):
        if self.spec == "autopilot":
            return AutopilotPolicy(env, ship)
        if self.spec == "random":
            # A different stream per ship, reproducible per seed.
            return RandomPolicy(self.seed * 1009 + sum(map(ord, ship)))
        if self.spec.startswith("teacher"):
            return TeacherPolicy(
                self._learned,
                rules_13d_17b=self.spec.startswith("teacher-13d-17b"),
                obstacle_m=TEACHER_OBSTACLE_M if self.spec.endswith("-obstacles") else None,
            )
        # One per ship: a policy with state (a Rule 17 manoeuvre under way) must not share it.
        fresh = getattr(self._learned, "fresh", None)
        return fresh() if callable(fresh) else self._learned


def policy_source(spec: str, seed: int = 0) -> PolicySource:
    """Resolve ``--policy``: ``pretrained``, ``autopilot``, ``random``, ``teacher`` (the
    COLREGs teacher where it acts, :data:`TEACHER_BASE` elsewhere; ``teacher-13d-17b`` with its
    Rule 13(d) / 17(b) readings; ``teacher-13d-17b-obstacles`` also lidar-aware, at
    :data:`TEACHER_OBSTACLE_M`) or a policy path.

    Raises:
        FileNotFoundError: ``pretrained`` is not shipped yet, or the path does not exist
            (the message says how to get one).
    """
    if spec in ("autopilot", "random"):
        return PolicySource(spec, spec, seed=seed)
    from smasv_mj.agents import load_policy

    if spec in TEACHER_SPECS:
        return PolicySource(spec, f"{spec} (+ {TEACHER_BASE})", load_policy(TEACHER_BASE), seed)

    learned = load_policy(spec)
    label = "pretrained" if spec == "pretrained" else Path(spec).name
    algo = getattr(learned, "algo", "")
    if algo:
        label = f"{label} ({algo})"
    return PolicySource(spec, label, learned, seed)
