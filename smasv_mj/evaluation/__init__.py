"""Running and reading episodes, shared by ``smasv_mj.render``, ``smasv_mj.evaluate`` and training.

* :func:`run_episode` is the one rollout: it steps an environment (dm_control or gymnasium)
  with a policy and returns an :class:`EpisodeRecord` (tracks, rudder, rewards, distances to
  obstacles and ships, per target ship the CPA and the encounter: :class:`TargetEncounter`).
* :mod:`~smasv_mj.evaluation.counterfactual`: the first avoidance manoeuvre against the same
  episode with no target ship; :mod:`~smasv_mj.evaluation.battery`: the COLREG battery;
  :mod:`~smasv_mj.evaluation.legs`: sea-area legs.
* :func:`policy_source` resolves ``--policy pretrained|autopilot|random|PATH``.
* :class:`AutopilotPolicy`: the LOS autopilot baseline.
"""

from smasv_mj.evaluation.autopilot_policy import AutopilotPolicy
from smasv_mj.evaluation.encounters import TargetEncounter
from smasv_mj.evaluation.episode import (
    EpisodeRecord,
    drive_targets_with,
    estimated_steps,
    run_episode,
)
from smasv_mj.evaluation.policies import BUILTIN, PolicySource, RandomPolicy, policy_source

__all__ = [
    "BUILTIN",
    "AutopilotPolicy",
    "EpisodeRecord",
    "PolicySource",
    "RandomPolicy",
    "TargetEncounter",
    "drive_targets_with",
    "estimated_steps",
    "policy_source",
    "run_episode",
]
