"""Independent runs (training seeds, evaluation episodes) one after another in this process, or
as Ray tasks on a local Ray instance or a cluster: ``--ray [ADDRESS]`` on the command lines.

    python -m smasv_mj.compare --ray            # a local Ray instance on this machine
    python -m smasv_mj.compare --ray auto       # the cluster this node belongs to (ray start)
    python -m smasv_mj.compare --ray ray://HEAD:10001

Ray is an optional extra (``pip install -e ".[ray]"``); without it ``--ray`` stops with a
one-line error. Each task asks for one CPU and its worker gets ``MUJOCO_GL`` (this process's
value, ``egl`` if unset), ``PYOPENGL_PLATFORM`` when set, and ``OMP_NUM_THREADS=1`` in its
environment before it imports anything, so MuJoCo's GL backend is fixed before MuJoCo loads
and one task does not oversubscribe its core. A task is an ordinary module-level function:
the serial path calls the same function with the same arguments, so for the same seeds and
the same torch thread count the results are the same numbers.

On a cluster every node needs this package installed (``pip install -e ".[ray]"`` in the
same checkout path) and output folders on storage every node sees (NFS): tasks write their
run folders where they run.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from typing import Any

from smasv_mj.inputs import InputError

LOCAL = "local"


class RayUnavailable(InputError):
    """``--ray`` was asked for but Ray is not installed or cannot be reached (a command line
    reports it as one line, exit 2)."""


def add_ray_argument(parser) -> None:
    parser.add_argument(
        "--ray",
        nargs="?",
        const=LOCAL,
        default=None,
        metavar="ADDRESS",
        help="run the runs as Ray tasks: a local Ray instance (no ADDRESS), 'auto' "
        "(the cluster of this node) or ray://HOST:PORT; needs the .[ray] extra",
    )


def worker_env() -> dict[str, str]:
    """Environment of every Ray worker, set before the worker imports MuJoCo or torch."""
    env = {"MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl"), "OMP_NUM_THREADS": "1"}
    for key in ("PYOPENGL_PLATFORM", "SMASV_MJ_GL", "SMASV_MJ_GL_CHECKED"):
        if key in os.environ:
            env[key] = os.environ[key]
    return env


def ray_init(address: str = LOCAL):
    """Start (``local``) or join (``auto``, ``ray://…``, ``HOST:PORT``) a Ray instance once per
    process; returns the ``ray`` module."""
    try:
        import ray
    except ImportError:
        raise RayUnavailable(
            "--ray needs Ray, an optional extra: pip install -e '.[ray]' (or 'ray[default]')"
        ) from None
    if not ray.is_initialized():
        kwargs: dict[str, Any] = {
            "runtime_env": {"env_vars": worker_env()},
            "log_to_driver": True,
        }
        if address == LOCAL:
            kwargs.update(address="local", include_dashboard=False)
        else:
            kwargs["address"] = address
        try:
            ray.init(**kwargs)
        except (ConnectionError, RuntimeError, ValueError) as exc:
            raise RayUnavailable(f"--ray {address}: cannot start or reach Ray: {exc}") from None
    return ray


def map_runs(
    fn: Callable[..., Any],
    jobs: Sequence[tuple],
    *,
    ray_address: str | None = None,
    num_cpus: float = 1.0,
) -> list[Any]:
    """``[fn(*job) for job in jobs]``, serially (``ray_address`` None) or as Ray tasks of
    ``num_cpus`` each; results in the order of ``jobs``. An exception in a task is raised here
    (Ray wraps it; its ``cause`` is the original)."""
    if ray_address is None:
        return [fn(*job) for job in jobs]
    ray = ray_init(ray_address)
    remote = ray.remote(num_cpus=num_cpus, max_retries=0)(fn)
    refs = [remote.remote(*job) for job in jobs]
    try:
        return ray.get(refs)
    except ray.exceptions.RayTaskError as exc:
        cause = getattr(exc, "cause", None)
        if isinstance(cause, BaseException):
            raise cause from None
        raise


def worker_facts() -> dict[str, Any]:
    """What a task sees of its worker: the environment this module sets and whether MuJoCo or
    torch were already imported when the task started (``map_runs(worker_facts, [()])``)."""
    import sys

    return {
        "env": {k: os.environ.get(k) for k in worker_env()},
        "mujoco_imported": "mujoco" in sys.modules,
        "pid": os.getpid(),
    }
