"""Pieces every agent and the training loop share: validated config dataclasses, the
non-finite guard, atomic checkpoint writes and RNG state capture."""

from __future__ import annotations

import dataclasses
import math
import os
import random
import tempfile
import typing
from pathlib import Path
from typing import Any

import numpy as np
import torch

from smasv_mj.inputs import InputError


class ConfigError(InputError):
    """A configuration file or value is invalid; the message names the key (an
    :class:`~smasv_mj.inputs.InputError`, so a ``ValueError``)."""


class NonFiniteError(RuntimeError):
    """NaN or inf in an observation, reward or loss; training stops before storing it."""


def field(default: Any, help: str, **kwargs) -> Any:  # noqa: A002 - mirrors argparse
    """A dataclass field whose ``help`` says what it is (shown by ``--help-config``)."""
    if isinstance(default, (list, dict)):
        raise TypeError("use a tuple for sequence defaults")
    return dataclasses.field(default=default, metadata={"help": help, **kwargs})


def reward_scale_field(default: float = 1.0) -> Any:
    """The ``reward_scale`` field every agent config has: rewards are multiplied by it
    before learning; logged returns stay unscaled."""
    return field(
        default, "rewards are multiplied by this before learning (logged returns stay unscaled)"
    )


def require_reward_scale(value: float) -> None:
    require(math.isfinite(value) and value > 0, f"reward_scale must be finite and > 0, got {value}")


def _coerce(value: Any, tp: Any, where: str) -> Any:
    origin = typing.get_origin(tp)
    if origin is tuple:
        args = typing.get_args(tp)
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f"{where}: expected a list, got {value!r}")
        elem = args[0]
        return tuple(_coerce(v, elem, f"{where}[{i}]") for i, v in enumerate(value))
    if tp is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{where}: expected true/false, got {value!r}")
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            if isinstance(value, float) and value.is_integer():
                return int(value)
            raise ConfigError(f"{where}: expected an integer, got {value!r}")
        return value
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"{where}: expected a number, got {value!r}")
        return float(value)
    if tp is dict:
        if not isinstance(value, dict):
            raise ConfigError(f"{where}: expected a table, got {value!r}")
        return dict(value)
    if tp is str:
        if not isinstance(value, str):
            raise ConfigError(f"{where}: expected a string, got {value!r}")
        return value
    raise TypeError(f"unsupported config type {tp!r} at {where}")


MAX_CONFIG_INT = 10**12
"""Largest |integer| a configuration value may have (a step count beyond it is an overflow)."""
MAX_CONFIG_FLOAT = 1e12
"""Largest |number| a configuration value may have."""
SIZE_LIMITS = {
    "buffer_size": (1, 10**7),
    "batch_size": (1, 10**6),
    "n_steps": (1, 10**7),
    "minibatches": (1, 10**6),
    "epochs": (1, 10**4),
    "updates_per_step": (1, 10**3),
    "update_every": (1, 10**3),
    "total_steps": (1, MAX_CONFIG_INT),
    "eval_episodes": (1, 10**6),
    "torch_threads": (0, 1024),
}
"""Allowed ranges of the settings that size memory or time: larger values would allocate or run
without end, not train."""
MAX_HIDDEN_WIDTH, MAX_HIDDEN_LAYERS = 65536, 64


def _check_range(where: str, key: str, v: Any, default: Any) -> None:
    """ConfigError naming ``where`` for a number that no setting can mean: non-finite (NaN only
    where the default is NaN, a "use the rule" sentinel), beyond ``MAX_CONFIG_*``, or outside
    ``SIZE_LIMITS`` / the hidden-width limits."""
    if isinstance(v, float):
        nan_ok = isinstance(default, float) and math.isnan(default)
        if math.isnan(v) and nan_ok:
            return
        if not math.isfinite(v) or abs(v) > MAX_CONFIG_FLOAT:
            raise ConfigError(
                f"{where} = {v}: allowed a finite number within +-{MAX_CONFIG_FLOAT:g}"
                + (" (or nan: the default rule)" if nan_ok else "")
            )
    elif isinstance(v, int) and not isinstance(v, bool):
        lo, hi = SIZE_LIMITS.get(key, (-MAX_CONFIG_INT, MAX_CONFIG_INT))
        if not lo <= v <= hi:
            raise ConfigError(f"{where} = {v}: out of range, allowed [{lo}, {hi}]")
    elif isinstance(v, tuple) and key.endswith("hidden"):
        if len(v) > MAX_HIDDEN_LAYERS or not all(1 <= w <= MAX_HIDDEN_WIDTH for w in v):
            raise ConfigError(
                f"{where} = {list(v)}: allowed at most {MAX_HIDDEN_LAYERS} widths in "
                f"[1, {MAX_HIDDEN_WIDTH}]"
            )
    elif isinstance(v, tuple):
        for i, x in enumerate(v):
            _check_range(f"{where}[{i}]", key, x, None)


def config_from_dict(cls, values: dict[str, Any], where: str):
    """Build config dataclass ``cls`` from ``values``: unknown keys, wrong types and values
    that ``cls.validate`` rejects raise ``ConfigError`` naming ``where.key``."""
    hints = typing.get_type_hints(cls)
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(values) - names)
    if unknown:
        raise ConfigError(
            f"{where}: unknown key(s) {', '.join(map(repr, unknown))}; "
            f"valid keys: {', '.join(sorted(names))}"
        )
    kwargs = {k: _coerce(v, hints[k], f"{where}.{k}") for k, v in values.items()}
    defaults = {f.name: f.default for f in dataclasses.fields(cls)}
    for k, v in kwargs.items():
        _check_range(f"{where}.{k}", k, v, defaults.get(k))
    cfg = cls(**kwargs)
    validate = getattr(cfg, "validate", None)
    if validate is not None:
        try:
            validate()
        except ConfigError as exc:
            raise ConfigError(f"{where}: {exc}") from None
    return cfg


def require(cond: bool, message: str) -> None:
    if not cond:
        raise ConfigError(message)


def describe_config(cls) -> str:
    """One line per field: name, default, help."""
    lines = []
    for f in dataclasses.fields(cls):
        lines.append(f"  {f.name} = {f.default!r}  # {f.metadata.get('help', '')}")
    return "\n".join(lines)


def check_finite(what: str, value: np.ndarray | float, step: int) -> None:
    arr = np.asarray(value)
    if not np.all(np.isfinite(arr)):
        bad = np.flatnonzero(~np.isfinite(arr.reshape(-1)))
        raise NonFiniteError(
            f"non-finite {what} at step {step} (indices {bad[:8].tolist()}, "
            f"values {arr.reshape(-1)[bad[:8]].tolist()}); the transition was not stored, "
            "the last checkpoint is intact"
        )


def atomic_torch_save(obj: Any, path: str | os.PathLike) -> None:
    """Write to a temporary file in the same folder, fsync, then ``os.replace``: a reader
    never sees a half-written checkpoint, and a crash mid-write keeps the previous one."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            torch.save(obj, fh)
            fh.flush()
            os.fsync(fh.fileno())
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp's 0600 would make shipped files private
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def global_rng_state() -> dict[str, Any]:
    """Python, numpy-global and torch RNG states (those an agent's own rng doesn't cover)."""
    state = {
        "python": random.getstate(),
        # Legacy global stream on purpose: third-party code (wrappers, envs) may draw from it.
        "numpy": np.random.get_state(legacy=False),  # noqa: NPY002
        "torch": torch.get_rng_state(),
    }
    if torch.cuda.is_available() and torch.cuda.is_initialized():
        state["torch_cuda"] = torch.cuda.get_rng_state_all()
    return state


def set_global_rng_state(state: dict[str, Any]) -> None:
    random.setstate(_tuplify(state["python"]))
    np.random.set_state(state["numpy"])  # noqa: NPY002
    torch.set_rng_state(state["torch"])
    if "torch_cuda" in state and torch.cuda.is_available():
        torch.cuda.set_rng_state_all(state["torch_cuda"])


def _tuplify(x):
    # Python's random state must be nested tuples; a checkpoint may hand back lists.
    if isinstance(x, (list, tuple)):
        return tuple(_tuplify(v) for v in x)
    return x


def resolve_device(name: str) -> torch.device:
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if name.startswith("cuda") and not torch.cuda.is_available():
        raise ConfigError(f"device {name!r} requested but torch sees no CUDA device")
    if not (name == "cpu" or name.startswith("cuda")):
        raise ConfigError(f"device must be 'cpu', 'cuda[:N]' or 'auto', got {name!r}")
    return torch.device(name)


def np_rng_state(rng: np.random.Generator) -> dict:
    return rng.bit_generator.state


def set_np_rng_state(rng: np.random.Generator, state: dict) -> None:
    rng.bit_generator.state = state
