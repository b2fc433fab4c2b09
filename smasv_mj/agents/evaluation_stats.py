"""The numbers of a policy's deterministic evaluation: one row per episode (outcome, steps,
return, closest approach, command change) and the rates and clearance figures over them."""

from __future__ import annotations

import numpy as np


def outcome_label(success: bool, collision: bool) -> str:
    return "success" if success else ("collision" if collision else "time-out")


def episode_row(
    i: int,
    seed: int,
    *,
    success: bool,
    collision: bool,
    steps: int,
    episode_return: float,
    closest_m: float,
    command_change: float,
) -> dict:
    """One evaluation episode as the JSON file and the printed listing show it."""
    return {
        "episode": i,
        "seed": int(seed),
        "outcome": outcome_label(success, collision),
        "steps": steps,
        "return": episode_return,
        "closest_m": closest_m,
        "command_change": command_change,
    }


def summarize(
    rows: list[dict], *, stream: int, conditions: str, safe_distance_m: float | None
) -> dict:
    """Rates over ``rows`` (from ``episode_row``, kept under ``per_episode``); with
    ``safe_distance_m`` (our tasks) the closest approach to a cylinder in the successful
    episodes against it. Success and collision exclude each other (``info`` of our tasks)."""
    success = [r["outcome"] == "success" for r in rows]
    collision = [r["outcome"] == "collision" for r in rows]
    stats = {
        "episodes": len(rows),
        "seed_stream": stream,
        "return_mean": float(np.mean([r["return"] for r in rows])),
        "return_std": float(np.std([r["return"] for r in rows])),
        "length_mean": float(np.mean([r["steps"] for r in rows])),
        # Mean |a_t - a_(t-1)| between decisions as a fraction of the action range: how much
        # the command dithers (a steering gear's rate limit averages a flipping command away).
        "command_change_mean": float(np.mean([r["command_change"] for r in rows])),
        "success_rate": float(np.mean(success)),
        "collision_rate": float(np.mean(collision)),
        "conditions": conditions,
    }
    ok = [
        r["closest_m"]
        for r, s in zip(rows, success, strict=True)
        if s and np.isfinite(r["closest_m"])
    ]
    if ok and safe_distance_m is not None:
        s1 = safe_distance_m
        stats["safe_distance_m"] = float(s1)
        stats["clearance_median_m"] = float(np.median(ok))
        stats["clearance_p10_m"] = float(np.percentile(ok, 10))
        stats["inside_s1_rate"] = float(np.mean(np.asarray(ok) < s1))
    stats["per_episode"] = rows
    return stats
