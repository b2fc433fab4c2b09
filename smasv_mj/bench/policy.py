"""``python -m smasv_mj.bench policy``: cost per call of a policy file's rule layers.

A shipped policy file can be more than an actor: the Rule 17(a)(i) stand-on gate, the Rule
17(a)(ii) manoeuvre layer and a ship-free actor all run on every call
(:class:`smasv_mj.agents.policy.Policy`). This benchmark records the observations of real
episodes (``--task``, default ``env_train_traffic``: obstacles and 0-3 ships, sailed by the file
itself), then feeds the same observations, in order, to the file as it is and to the same file
with its layers left out one by one, down to the actor alone (the reference, measured in the same
run): the median time per call, per kind of step:

* ``no ship``: no ship in the observation;
* ``stood on``: the gate leaves the ships out (the own ship stands on, before Rule 17(a)(ii));
* ``teacher acts``: the COLREGs teacher reads a ship to act for (a give-way duty, or Rule
  17(a)(ii) reached);
* ``ship, no threat``: ships in view, none of the above;
* ``layer steering``: the file's Rule 17 layer had a manoeuvre under way after the call.

Each variant keeps its own state (a layer's manoeuvre under way follows the observations as they
come). One torch thread (as a policy call in evaluation runs); times are wall clock and move with
the machine: read the ratios to the actor alone.
"""

from __future__ import annotations

import json
import statistics
import time

import numpy as np

KINDS = ("no ship", "stood on", "teacher acts", "ship, no threat", "layer steering")
LAYER_KEYS = {
    "without the ship-free actor": ("ship_free_policy", "ship_free_when"),
    "without the Rule 17 layer": ("rule_17_manoeuvre",),
    "gate only": ("ship_free_policy", "ship_free_when", "rule_17_manoeuvre"),
    "actor alone (reference)": (
        "ship_free_policy",
        "ship_free_when",
        "rule_17_manoeuvre",
        "stand_on_gate",
    ),
}


def add_arguments(parser) -> None:
    """Flags of ``python -m smasv_mj.bench policy``."""
    parser.add_argument("--policy", default="pretrained", help="a policy file or shipped name")
    parser.add_argument("--task", default="env_train_traffic", help="task whose episodes to record")
    parser.add_argument("--episodes", type=int, default=4, help="episodes recorded")
    parser.add_argument("--seed", type=int, default=1, help="the task's seed (episode i: seed+i)")
    parser.add_argument("--max-steps", type=int, default=400, help="steps recorded per episode")
    parser.add_argument("--repeats", type=int, default=3, help="passes over the observations")
    parser.add_argument("--json", action="store_true", help="print one JSON object")


def _variants(source: str) -> dict:
    from smasv_mj.agents.checkpoint import load_policy_file
    from smasv_mj.agents.policy import Policy, load_policy, resolve_policy_path

    meta = load_policy_file(resolve_policy_path(source))
    out = {"the file": load_policy(source)}
    for name, keys in LAYER_KEYS.items():
        if not any(meta.get(k) for k in keys):
            continue  # the file has none of these: the variant is the file itself
        out[name] = Policy({k: v for k, v in meta.items() if k not in keys})
    return out


def record(policy, task: str, episodes: int, seed: int, max_steps: int):
    """``(observations (n, obs_dim), kinds (n,))`` of ``episodes`` episodes of ``task`` sailed
    by ``policy`` (at most ``max_steps`` each); the kinds of :data:`KINDS`."""
    import smasv_mj
    from smasv_mj.agents.rule_17_manoeuvre import layer_teacher
    from smasv_mj.agents.stand_on_gate import teacher_options
    from smasv_mj.evaluation import run_episode

    # The reading the layer and the switch act on (lidar-aware, Rule 13(d) / 17(b), the file's
    # overtaken_hold).
    teacher = layer_teacher(
        policy.obs_keys, policy.meta["obs_sizes"], **teacher_options(policy.meta)
    )
    obs, kinds = [], []
    for i in range(episodes):
        env = smasv_mj.load(task, seed=seed + i)

        def ctl(ob):
            flat = policy.flatten(ob)
            action = policy(ob)
            x = np.asarray(flat, np.float64)[None]
            _, acts, stand_on, _ = teacher.label(x)
            layer = getattr(policy, "manoeuvre", None)
            if layer is not None and layer.phase is not None:
                kind = "layer steering"
            elif not teacher.reading(x)[0]["present"].any():
                kind = "no ship"
            elif stand_on[0]:
                kind = "stood on"
            elif acts[0]:
                kind = "teacher acts"
            else:
                kind = "ship, no threat"
            obs.append(np.array(flat, np.float32))
            kinds.append(kind)
            return action

        ctl.reset = policy.reset
        run_episode(env, ctl, seed=seed + i, max_steps=max_steps)
    return np.stack(obs), np.array(kinds)


def time_calls(policy, obs: np.ndarray, repeats: int) -> np.ndarray:
    """Median seconds per call of ``policy`` on each observation, over ``repeats`` passes in
    order (the policy reset before each pass)."""
    times = np.zeros((repeats, len(obs)))
    for r in range(repeats):
        policy.reset()
        for k, x in enumerate(obs):
            t0 = time.perf_counter()
            policy(x)
            times[r, k] = time.perf_counter() - t0
    return np.median(times, axis=0)


def main(args) -> int:
    import torch

    from smasv_mj.inputs import InputError

    torch.set_num_threads(1)
    for name in ("episodes", "max_steps", "repeats"):
        if getattr(args, name) < 1:
            raise InputError(f"--{name.replace('_', '-')} must be at least 1")
    variants = _variants(args.policy)  # a missing or damaged file: one error line (cli)
    shipped = variants["the file"]
    if (
        not shipped.obs_keys
        or "traffic" not in shipped.obs_keys
        or not shipped.meta.get("obs_sizes")
    ):
        raise InputError(
            f"{args.policy}: the policy has no traffic input (or no obs_sizes): no rule layers "
            "to time"
        )
    obs, kinds = record(shipped, args.task, args.episodes, args.seed, args.max_steps)
    res = {"policy": str(args.policy), "task": args.task, "steps": int(len(obs)), "ms": {}}
    for name, pol in variants.items():
        t = time_calls(pol, obs, args.repeats)
        res["ms"][name] = {
            k: (1e3 * statistics.median(t[kinds == k].tolist()) if (kinds == k).any() else None)
            for k in KINDS
        }
    res["counts"] = {k: int((kinds == k).sum()) for k in KINDS}
    if args.json:
        print(json.dumps(res))
        return 0
    ref = res["ms"].get("actor alone (reference)")
    print(
        f"{args.policy}: {res['steps']} observations from {args.episodes} {args.task} "
        "episode(s), median ms per call (x the actor alone), 1 torch thread"
    )
    print(f"{'':30s}" + "".join(f"{k:>22s}" for k in KINDS))
    print(f"{'steps':30s}" + "".join(f"{res['counts'][k]:>22d}" for k in KINDS))
    for name, row in res["ms"].items():
        cells = []
        for k in KINDS:
            v = row[k]
            if v is None:
                cells.append(f"{'-':>22s}")
            elif ref is not None and ref[k]:
                cells.append(f"{f'{v:.3f} (x{v / ref[k]:.1f})':>22s}")
            else:
                cells.append(f"{v:>22.3f}")
        print(f"{name:30s}" + "".join(cells))
    return 0
