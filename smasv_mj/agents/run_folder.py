"""The run folder's plain files: its default name, ``command.txt``, ``config.toml``, the
``episodes.csv`` / ``eval.csv`` logs (appended, cut back on resume) and the RNG state in a form
``torch.load(weights_only=True)`` reads."""

from __future__ import annotations

import csv
import dataclasses
import math
import os
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch

EPISODES_CSV = "episodes.csv"
EPISODE_COLUMNS = ("global_step", "episode", "return", "length", "success", "collision", "wall_s")
EVAL_CSV = "eval.csv"
EVAL_COLUMNS = (
    "global_step",
    "episode",
    "mean_return",
    "std_return",
    "success_rate",
    "collision_rate",
)


def default_run_dir(task: str, algo: str, seed: int) -> Path:
    safe = "".join(ch if ch.isalnum() or ch in "-_." else "_" for ch in task)
    return Path("runs") / f"{safe}__{algo}__{seed}__{time.strftime('%Y%m%d-%H%M%S')}"


def append_command(run_dir: Path, command: str) -> None:
    """One line per session in ``command.txt``: when, and the command line that ran."""
    with open(run_dir / "command.txt", "a") as fh:
        fh.write(f"{time.strftime('%Y-%m-%dT%H:%M:%S%z')}  {command}\n")


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return "nan" if math.isnan(v) else repr(v)
    if isinstance(v, int):
        return str(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, (tuple, list)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{k} = {_toml_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(v)


def config_toml(run, algo_cfg) -> str:
    """The resolved ``RunConfig`` and algorithm config as a TOML file ``--config`` reads."""
    lines = ["# resolved configuration of this run (python -m smasv_mj.train --config FILE)"]
    values = dataclasses.asdict(run)
    task_options = values.pop("task_options")
    lines += [f"{k} = {_toml_value(v)}" for k, v in values.items()]
    if task_options:
        lines += ["", "[task_options]"]
        lines += [f"{k} = {_toml_value(v)}" for k, v in task_options.items()]
    lines += ["", f'["{run.algo}"]' if "-" in run.algo else f"[{run.algo}]"]
    lines += [f"{k} = {_toml_value(v)}" for k, v in dataclasses.asdict(algo_cfg).items()]
    return "\n".join(lines) + "\n"


class CsvAppender:
    """Rows appended to a CSV file (the header only when the file is new), flushed per row."""

    def __init__(self, path: Path, header):
        new = not path.exists() or path.stat().st_size == 0
        self.fh = open(path, "a", newline="")
        self.w = csv.writer(self.fh)
        if new:
            self.w.writerow(header)
            self.fh.flush()

    def write(self, row) -> None:
        self.w.writerow(row)
        self.fh.flush()

    def close(self) -> None:
        self.fh.close()


def truncate_csv(path: Path, column: str, below: int) -> None:
    """Keep only rows whose ``column`` < ``below`` (written before the checkpoint)."""
    if not path.exists():
        return
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    if not rows:
        return
    i = rows[0].index(column)
    kept = [rows[0]] + [r for r in rows[1:] if r and float(r[i]) < below]
    if len(kept) != len(rows):
        tmp = path.with_suffix(".csv.tmp")
        with open(tmp, "w", newline="") as fh:
            csv.writer(fh).writerows(kept)
        os.replace(tmp, path)


def rng_to_safe(state: dict) -> dict:
    """``global_rng_state()`` with numpy's legacy state as tensors and plain values (its key
    is an ndarray, which weights-only loading refuses)."""
    name, key, pos, has_gauss, cached = (
        state["numpy"]["bit_generator"],
        state["numpy"]["state"]["key"],
        state["numpy"]["state"]["pos"],
        state["numpy"]["has_gauss"],
        state["numpy"]["gauss"],
    )
    out = dict(state)
    out["numpy"] = {
        "name": name,
        "key": torch.from_numpy(key.astype(np.int64)),
        "pos": pos,
        "has_gauss": has_gauss,
        "gauss": cached,
    }
    return out


def rng_from_safe(state: dict) -> dict:
    """The inverse of ``rng_to_safe``, for ``set_global_rng_state``."""
    n = state["numpy"]
    out = dict(state)
    out["numpy"] = {
        "bit_generator": n["name"],
        "state": {"key": n["key"].numpy().astype(np.uint32), "pos": int(n["pos"])},
        "has_gauss": int(n["has_gauss"]),
        "gauss": float(n["gauss"]),
    }
    return out


def snapshot_path(run_dir: Path, step: int, online: bool = False) -> Path:
    """``snapshots/policy_<step>.pt``, or its ``_online`` twin (the learning actor of a run that
    evaluates an averaged one)."""
    suffix = "_online" if online else ""
    return Path(run_dir) / "snapshots" / f"policy_{step:09d}{suffix}.pt"


def snapshot_steps(run_dir: Path, online: bool = False) -> list[int]:
    """The steps of the run's snapshots (of the online twins with ``online``)."""
    return sorted(
        int(f.stem.split("_")[1])
        for f in (Path(run_dir) / "snapshots").glob("policy_*.pt")
        if f.stem.endswith("_online") == online
    )


def commands(run_dir: Path) -> list[str]:
    """Every ``command.txt`` line: when, and the command line of each session."""
    return (Path(run_dir) / "command.txt").read_text().strip().splitlines()


def first_eval_reaching(run_dir: Path, threshold: float) -> tuple[int, int] | None:
    """(global_step, training episodes) of the first in-training evaluation with success
    rate ≥ threshold, or None."""
    path = Path(run_dir) / EVAL_CSV
    if not path.exists():
        return None
    with open(path, newline="") as fh:
        for row in csv.DictReader(fh):
            if float(row["success_rate"]) >= threshold:
                return int(row["global_step"]), int(row["episode"])
    return None
