"""gymnasium ids for every task, ``smasv_mj/<CamelTask>-v0`` (one per ``smasv_mj.ALL_TASKS``).

Three ways to get the ids into a process:

* ``gymnasium.make("smasv_mj.envs:smasv_mj/EnvTrain-v0")``: gymnasium imports this module
  first, so the id resolves in any fresh process (Ray workers, subprocess vector envs);
* ``import smasv_mj.envs`` (or ``gymnasium.register_envs(smasv_mj.envs)``, which keeps linters
  from dropping the import), then ``gymnasium.make("smasv_mj/EnvTrain-v0")``;
* gymnasium < 1.0 only: nothing, its plugin system calls :func:`register_envs` through the
  ``gymnasium.envs`` entry point this package declares. gymnasium 1.0 removed that system.

Registering lists the tasks (which imports the task suite, not torch); gymnasium builds an
id's environment with ``smasv_mj.tasks.gym.make_registered``.
"""

from __future__ import annotations

ENV_ID_PREFIX = "smasv_mj/"
ENTRY_POINT = "smasv_mj.tasks.gym:make_registered"
"""What gymnasium calls to build an id's environment."""


def env_id(task_name: str) -> str:
    """gymnasium id of a registered task: ``env_train`` -> ``smasv_mj/EnvTrain-v0``."""
    camel = "".join(part[:1].upper() + part[1:] for part in task_name.replace("-", "_").split("_"))
    return f"{ENV_ID_PREFIX}{camel}-v0"


def register_envs() -> list[str]:
    """Register one gymnasium id per task (idempotent); returns the ids."""
    from gymnasium.envs.registration import register, registry

    from smasv_mj.tasks import ALL_TASKS

    ids = []
    for name in ALL_TASKS:
        gid = env_id(name)
        if gid not in registry:
            register(id=gid, entry_point=ENTRY_POINT, kwargs={"task_name": name})
        ids.append(gid)
    return ids


register_envs()
