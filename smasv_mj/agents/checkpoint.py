"""Checkpoint and policy files that cannot run code or lie.

* Read with ``torch.load(weights_only=True, mmap=True)``: no pickled code runs, and a damaged
  size field maps a file region instead of allocating memory.
* Every file written carries ``sha256``: a digest of its whole content (each tensor's dtype,
  shape and bytes, every key and value), computed before writing and checked on reading, so a
  flipped byte anywhere in the data is refused, not resumed.
* The structure is checked: the format, the keys a reader needs with their types, counters that
  are non-negative integers, dimensions in range, finite network weights.
* Every problem is a :class:`CheckpointError` naming the file (never ``EOFError``,
  ``KeyError``, ``IsADirectoryError`` ...).

Files written before digests existed (no ``sha256`` key) still load, with their structure and
weights checked.
"""

from __future__ import annotations

import hashlib
import math
import os
import struct
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import torch

from smasv_mj.agents.common import atomic_torch_save
from smasv_mj.inputs import InputError, check_regular_file

POLICY_FORMAT = "smasv_mj.policy/1"
CHECKPOINT_FORMAT = "smasv_mj.checkpoint/1"
DIGEST_KEY = "sha256"
MAX_FILE_BYTES = 64 * 1024**3
"""Largest checkpoint file read (64 GiB; a 1 M-transition replay memory is ~0.5 GB)."""
MAX_DIM = 1_000_000
"""Largest observation or action dimension a file may declare."""
_TEMP_GLOBS = (".checkpoint.pt.*.tmp", ".policy.pt.*.tmp")


class CheckpointError(InputError):
    """A checkpoint or policy file is missing, damaged or inconsistent; the message names it."""


class CheckpointNotFoundError(CheckpointError, FileNotFoundError):
    """No checkpoint or policy file where one was named (also a ``FileNotFoundError``)."""


# --- the digest -------------------------------------------------------------------------------
def _feed(h, obj: Any) -> None:
    if isinstance(obj, torch.Tensor):
        t = obj.detach().cpu().contiguous()
        h.update(b"T" + str(t.dtype).encode() + repr(tuple(t.shape)).encode())
        if t.numel():
            h.update(t.reshape(-1).view(torch.uint8).numpy().data)
    elif isinstance(obj, Mapping):
        items = sorted(obj.items(), key=lambda kv: (type(kv[0]).__name__, repr(kv[0])))
        h.update(b"D" + struct.pack("<q", len(items)))
        for k, v in items:
            _feed(h, k)
            _feed(h, v)
    elif isinstance(obj, (list, tuple)):
        h.update((b"L" if isinstance(obj, list) else b"U") + struct.pack("<q", len(obj)))
        for v in obj:
            _feed(h, v)
    elif obj is None or isinstance(obj, (bool, int, float, str, bytes, torch.Size)):
        h.update(b"S" + type(obj).__name__.encode() + b":" + repr(obj).encode() + b";")
    elif isinstance(obj, (torch.dtype, torch.device)):
        h.update(b"S" + type(obj).__name__.encode() + b":" + str(obj).encode() + b";")
    else:
        raise TypeError(f"cannot digest a {type(obj).__name__} in a checkpoint")


def digest(obj: Mapping) -> str:
    """SHA-256 of a checkpoint or policy dict's content, its ``sha256`` entry left out."""
    h = hashlib.sha256()
    _feed(h, {k: v for k, v in obj.items() if k != DIGEST_KEY})
    return h.hexdigest()


def save_checked(obj: dict, path: str | os.PathLike) -> None:
    """``obj`` with its digest, written atomically (temporary file, fsync, rename)."""
    atomic_torch_save({**obj, DIGEST_KEY: digest(obj)}, path)


def output_problem(out: str | os.PathLike, sources: Sequence[str | os.PathLike] = ()) -> str | None:
    """Why a policy file cannot be written at ``out`` by a command that reads ``sources``: a
    folder is there, or ``out`` is one of the sources (the copy would replace the file it is
    made from, and a failed check later would leave neither). None when it can be written."""
    out = Path(out)
    if out.is_dir():
        return f"{out}: is a folder; give the path of the policy file to write"
    for source in sources:
        source = Path(source)
        same = out.resolve() == source.resolve()
        if not same and out.exists() and source.exists():
            same = os.path.samefile(out, source)
        if same:
            return (
                f"{out}: is the file the copy is made from ({source}); write the copy "
                "elsewhere (the source is left as it is)"
            )
    return None


def remove_stale_temp_files(run_dir: str | os.PathLike) -> list[Path]:
    """Delete the temporary files an atomic write killed mid-way left behind (in the run folder
    and its ``snapshots/``); returns what was removed."""
    run_dir = Path(run_dir)
    removed = []
    for folder in (run_dir, run_dir / "snapshots"):
        if not folder.is_dir():
            continue
        for pattern in (*_TEMP_GLOBS, ".policy_*.pt.*.tmp"):
            for p in folder.glob(pattern):
                try:
                    p.unlink()
                    removed.append(p)
                except OSError:
                    pass
    return removed


# --- reading ----------------------------------------------------------------------------------
def read_checked(path: str | os.PathLike, what: str = "checkpoint") -> dict:
    """The dict in a file written by :func:`save_checked` (or by an older version without a
    digest), its digest verified. Only reading is checked here; see :func:`check_checkpoint`
    and :func:`check_policy_meta` for the content."""
    path = Path(path)
    if not path.exists() and not path.is_symlink():
        raise CheckpointNotFoundError(f"{path}: no such {what} file")
    size = check_regular_file(path, f"{what} file", CheckpointError, max_bytes=MAX_FILE_BYTES)
    if size == 0:
        raise CheckpointError(f"{path}: empty file (0 bytes), not a {what}")
    with open(path, "rb") as fh:
        magic = fh.read(4)
    if magic != b"PK\x03\x04":
        raise CheckpointError(
            f"{path}: not a torch {what} file (torch.save writes a zip archive starting "
            f"with PK; this one starts with {magic!r})"
        )
    try:
        data = torch.load(path, map_location="cpu", weights_only=True, mmap=True)
    except Exception as exc:  # noqa: BLE001 - torch raises anything from EOFError to KeyError
        detail = str(exc).splitlines()[0][:200] if str(exc) else type(exc).__name__
        raise CheckpointError(
            f"{path}: damaged or not a torch {what} file ({type(exc).__name__}: {detail})"
        ) from None
    if not isinstance(data, dict):
        raise CheckpointError(f"{path}: holds a {type(data).__name__}, not a smasv_mj {what}")
    if DIGEST_KEY in data:
        stored = data[DIGEST_KEY]
        try:
            actual = digest(data)
        except TypeError as exc:
            raise CheckpointError(f"{path}: unexpected content: {exc}") from None
        if stored != actual:
            raise CheckpointError(
                f"{path}: checksum mismatch (stored sha256 {str(stored)[:16]}..., content "
                f"{actual[:16]}...): the file was damaged after it was written"
            )
    return data


def _int(path, key, value, lo, hi) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
        raise CheckpointError(f"{path}: {key} = {value!r}; allowed an integer in [{lo}, {hi}]")
    return value


def _need(path, d: Mapping, key: str, kind, where: str = ""):
    if not isinstance(d, Mapping) or key not in d:
        raise CheckpointError(f"{path}: missing {where}{key}")
    if not isinstance(d[key], kind) or (kind is int and isinstance(d[key], bool)):
        raise CheckpointError(
            f"{path}: {where}{key} is a {type(d[key]).__name__}, expected "
            f"{getattr(kind, '__name__', kind)}"
        )
    return d[key]


def check_finite_tensors(path, obj: Any, where: str = "") -> None:
    """CheckpointError naming the first tensor in ``obj`` holding NaN or inf."""
    if isinstance(obj, torch.Tensor):
        if obj.is_floating_point() and obj.numel() and not bool(torch.isfinite(obj).all()):
            raise CheckpointError(f"{path}: {where or 'a tensor'} holds NaN or inf values")
    elif isinstance(obj, Mapping):
        for k, v in obj.items():
            check_finite_tensors(path, v, f"{where}.{k}" if where else str(k))
    elif isinstance(obj, (list, tuple)):
        for i, v in enumerate(obj):
            check_finite_tensors(path, v, f"{where}[{i}]")


def check_policy_meta(path, meta: Mapping) -> None:
    """CheckpointError unless ``meta`` is a policy's meta dict a :class:`Policy` can be built
    from: dimensions in range, a known actor kind, finite weights."""
    _int(path, "obs_dim", _need(path, meta, "obs_dim", int), 1, MAX_DIM)
    _int(path, "act_dim", _need(path, meta, "act_dim", int), 1, MAX_DIM)
    task = meta.get("task", "")
    if not isinstance(task, str):
        raise CheckpointError(f"{path}: task is a {type(task).__name__}, expected a string")
    keys = meta.get("obs_keys")
    if keys is not None and not (
        isinstance(keys, (list, tuple)) and all(isinstance(k, str) for k in keys)
    ):
        raise CheckpointError(f"{path}: obs_keys must be a list of strings, got {keys!r}")
    p = _need(path, meta, "policy", dict)
    _need(path, p, "kind", str, "policy.")
    hidden = _need(path, p, "hidden", (list, tuple), "policy.")
    if not all(isinstance(n, int) and not isinstance(n, bool) and 1 <= n <= 65536 for n in hidden):
        raise CheckpointError(f"{path}: policy.hidden = {hidden!r}; allowed sizes in [1, 65536]")
    sd = _need(path, p, "state_dict", dict, "policy.")
    if not all(isinstance(v, torch.Tensor) for v in sd.values()):
        raise CheckpointError(f"{path}: policy.state_dict holds something other than tensors")
    check_finite_tensors(path, sd, "policy.state_dict")
    # The actor is built from obs_dim, hidden and act_dim before its weights are loaded: sizes
    # that the stored weights do not account for would allocate a network of any size.
    dims = [meta["obs_dim"], *hidden, meta["act_dim"]]
    implied = sum(a * b + b for a, b in zip(dims[:-1], dims[1:], strict=False))
    stored = sum(int(v.numel()) for v in sd.values())
    if implied > stored:
        raise CheckpointError(
            f"{path}: obs_dim {meta['obs_dim']}, policy.hidden {list(hidden)} and act_dim "
            f"{meta['act_dim']} need {implied:,} weights; the file stores {stored:,}"
        )
    norm = p.get("obs_norm")
    if norm is not None:
        for k in ("mean", "std"):
            t = _need(path, norm, k, torch.Tensor, "policy.obs_norm.")
            if tuple(t.shape) != (meta["obs_dim"],):
                raise CheckpointError(
                    f"{path}: policy.obs_norm.{k} has shape {tuple(t.shape)}, expected "
                    f"({meta['obs_dim']},)"
                )
        check_finite_tensors(path, norm, "policy.obs_norm")
        if not bool((norm["std"] > 0).all()):
            raise CheckpointError(f"{path}: policy.obs_norm.std must be > 0")
        clip = _need(path, norm, "clip", (int, float), "policy.obs_norm.")
        if not (math.isfinite(clip) and clip > 0):
            raise CheckpointError(f"{path}: policy.obs_norm.clip = {clip!r}; allowed (0, inf)")
    for key in ("global_step", "episodes"):
        if key in meta:
            _int(path, key, meta[key], 0, 2**62)


def check_checkpoint(path, ckpt: Mapping) -> None:
    """CheckpointError unless ``ckpt`` has what resuming needs, with possible values."""
    fmt = ckpt.get("format")
    if fmt != CHECKPOINT_FORMAT:
        raise CheckpointError(
            f"{path}: not a smasv_mj training checkpoint (format {fmt!r}, expected "
            f"{CHECKPOINT_FORMAT!r})"
        )
    from smasv_mj.agents import ALGOS

    algo = _need(path, ckpt, "algo", str)
    if algo not in ALGOS:
        raise CheckpointError(f"{path}: algo {algo!r}; allowed: {', '.join(ALGOS)}")
    run = _need(path, ckpt, "run_config", dict)
    task = _need(path, run, "task", str, "run_config.")
    if run.get("algo", algo) != algo:
        raise CheckpointError(f"{path}: run_config.algo {run.get('algo')!r} differs from {algo!r}")
    if not task:
        raise CheckpointError(f"{path}: run_config.task is empty")
    _need(path, ckpt, "algo_config", dict)
    _int(path, "obs_dim", _need(path, ckpt, "obs_dim", int), 1, MAX_DIM)
    _int(path, "act_dim", _need(path, ckpt, "act_dim", int), 1, MAX_DIM)
    c = _need(path, ckpt, "counters", dict)
    for key in ("global_step", "episodes"):
        _int(path, f"counters.{key}", _need(path, c, key, int, "counters."), 0, 2**62)
    _int(
        path,
        "counters.last_eval_step",
        _need(path, c, "last_eval_step", int, "counters."),
        -1,
        c["global_step"],
    )
    wall = _need(path, c, "wall_s", (int, float), "counters.")
    if isinstance(wall, bool) or not (math.isfinite(wall) and wall >= 0):
        raise CheckpointError(f"{path}: counters.wall_s = {wall!r}; allowed a number >= 0")
    recent = _need(path, ckpt, "recent", dict)
    for k, v in recent.items():
        if not isinstance(v, list) or not all(
            isinstance(x, (int, float)) and not isinstance(x, bool) for x in v
        ):
            raise CheckpointError(f"{path}: recent.{k} must be a list of numbers")
    agent = _need(path, ckpt, "agent", dict)
    # Networks, optimiser moments and running statistics; the stored transitions were checked
    # finite as they were collected and the digest covers them.
    nets = {k: v for k, v in agent.items() if k not in ("buffer", "rollout")}
    check_finite_tensors(path, nets, "agent")
    _need(path, ckpt, "rng", dict)
    meta = {
        "obs_dim": ckpt["obs_dim"],
        "act_dim": ckpt["act_dim"],
        "obs_keys": ckpt.get("obs_keys"),
        "task": task,
        "policy": _need(path, ckpt, "policy", dict),
    }
    check_policy_meta(path, meta)


def load_checkpoint_file(path: str | os.PathLike) -> dict:
    """A verified, checked training checkpoint (``checkpoint.pt``)."""
    ckpt = read_checked(path, "checkpoint")
    check_checkpoint(path, ckpt)
    if DIGEST_KEY not in ckpt:
        print(
            f"note: {path} was written before checkpoints carried a checksum: its content is "
            "checked, its bytes cannot be verified (the next save adds the checksum)",
            file=sys.stderr,
        )
    return ckpt


def load_policy_file(path: str | os.PathLike) -> dict:
    """A verified, checked policy file's meta dict (``policy.pt``, a snapshot, the shipped
    one); a checkpoint file gives the policy meta it holds."""
    from smasv_mj.agents.policy import policy_meta_from_checkpoint

    data = read_checked(path, "policy")
    fmt = data.get("format")
    if fmt == CHECKPOINT_FORMAT:
        check_checkpoint(path, data)
        return policy_meta_from_checkpoint(data)
    if fmt != POLICY_FORMAT:
        raise CheckpointError(
            f"{path}: not a smasv_mj policy or checkpoint (format {fmt!r}, expected "
            f"{POLICY_FORMAT!r} or {CHECKPOINT_FORMAT!r})"
        )
    check_policy_meta(path, data)
    return data


def _step_of(path: Path) -> int | None:
    """The ``global_step`` a run folder's file records (not verified), or None if unreadable."""
    try:
        data = torch.load(path, map_location="cpu", weights_only=True, mmap=True)
    except Exception:  # noqa: BLE001 - damaged files are reported when chosen
        return None
    if not isinstance(data, dict):
        return None
    step = data.get("global_step")
    if step is None and isinstance(data.get("counters"), dict):
        step = data["counters"].get("global_step")
    return step if isinstance(step, int) and not isinstance(step, bool) else None


def newest_policy_source(run_dir: Path) -> Path:
    """A run folder's newest policy: ``policy.pt`` unless ``checkpoint.pt`` records a later step
    (a run killed between writing the two), or whichever of them exists."""
    pol, ck = run_dir / "policy.pt", run_dir / "checkpoint.pt"
    if not pol.exists() and not ck.exists():
        raise CheckpointNotFoundError(f"{run_dir}: no policy.pt or checkpoint.pt in this folder")
    if not ck.exists():
        return pol
    if not pol.exists():
        return ck
    sp, sc = _step_of(pol), _step_of(ck)
    if sp is not None and sc is not None and sc > sp:
        return ck
    return pol
