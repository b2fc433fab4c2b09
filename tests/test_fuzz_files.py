"""Fuzz suite over the binary inputs: policy files and training checkpoints.

Each generated file (damaged bytes: flipped, truncated, emptied, appended, non-UTF-8; or a
well-formed file with a wrong, missing, impossible or non-finite entry) either loads and then
holds exactly what was saved, or raises :class:`CheckpointError` (an ``InputError``, a
``ValueError``) naming the file. Any other exception fails. Derandomised: the same corpus on
every run.
"""

from __future__ import annotations

import copy
import io
import itertools
import math
from pathlib import Path

import numpy as np
import pytest
import torch
from fuzz_support import FUZZ, OUTCOMES, byte_damage
from hypothesis import given, settings
from hypothesis import strategies as st

from smasv_mj.agents.checkpoint import DIGEST_KEY, CheckpointError, digest, save_checked
from smasv_mj.agents.policy import load_policy
from smasv_mj.agents.runner import RunConfig, Trainer, load_checkpoint
from smasv_mj.agents.sac import SACConfig
from smasv_mj.inputs import InputError
from smasv_mj.train import build_parser, resolve_resume

_n = itertools.count()


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory) -> Path:
    """A finished 120-step SAC run on Pendulum with tiny networks."""
    d = tmp_path_factory.mktemp("fuzz_run") / "run"
    run = RunConfig(
        task="gym:Pendulum-v1",
        total_steps=120,
        eval_every=0,
        progress=False,
        device="cpu",
        torch_threads=1,
    )
    sac = SACConfig(
        learning_starts=60, batch_size=16, buffer_size=1000, actor_hidden=(8,), critic_hidden=(8,)
    )
    assert Trainer(run, sac, d).train() == 0
    return d


@pytest.fixture(scope="module")
def originals(run_dir):
    pol = torch.load(run_dir / "policy.pt", weights_only=True)
    ck = torch.load(run_dir / "checkpoint.pt", weights_only=True)
    return {
        "policy": (pol, (run_dir / "policy.pt").read_bytes()),
        "checkpoint": (ck, (run_dir / "checkpoint.pt").read_bytes()),
    }


def _file(work: Path, data: bytes) -> Path:
    p = work / f"f_{next(_n):05d}.pt"
    p.write_bytes(data)
    return p


def _torch_bytes(obj) -> bytes:
    buf = io.BytesIO()
    torch.save(obj, buf)
    return buf.getvalue()


NASTY = [
    math.nan,
    math.inf,
    -5,
    -1,
    0,
    10**18,
    "x",
    None,
    [],
    {},
    True,
    1e300,
    "gym:os:system",
    "gym:fuzz_marker_module:Env-v0",
    torch.tensor([math.nan]),
    torch.zeros(0),
]


def _paths(obj, prefix=()):
    """Every key path into nested dicts (tensors are leaves)."""
    if isinstance(obj, dict):
        for k, v in obj.items():
            yield (*prefix, k)
            yield from _paths(v, (*prefix, k))


def _set(obj, path, value) -> None:
    for k in path[:-1]:
        obj = obj[k]
    obj[path[-1]] = value


def _delete(obj, path) -> None:
    for k in path[:-1]:
        obj = obj[k]
    del obj[path[-1]]


def _poison_tensor(obj, path, how) -> bool:
    for k in path[:-1]:
        obj = obj[k]
    t = obj[path[-1]]
    if not isinstance(t, torch.Tensor) or not t.is_floating_point() or t.numel() == 0:
        return False
    t = t.clone()
    if how == "nan":
        t.view(-1)[0] = math.nan
    elif how == "inf":
        t.view(-1)[-1] = math.inf
    elif how == "shape":
        t = t.reshape(-1)[:-1].clone() if t.numel() > 1 else torch.zeros(3)
    else:
        t = t * 1.001  # a silent edit: only the digest tells
    obj[path[-1]] = t
    return True


@st.composite
def damaged(draw, kind: str, originals):
    """(how, file bytes, expected content or None) for a damaged ``kind`` file."""
    obj, raw = originals[kind]
    mode = draw(st.sampled_from(["bytes", "bytes", "entry", "entry", "tensor", "rehash"]))
    if mode == "bytes":
        how, data = byte_damage(raw, draw)
        return how, data
    doc = copy.deepcopy(obj)
    paths = sorted(_paths(doc), key=repr)
    path = draw(st.sampled_from(paths))
    if mode == "entry":
        if draw(st.booleans()):
            _set(doc, path, draw(st.sampled_from(NASTY)))
        else:
            _delete(doc, path)
    else:
        tensor_paths = [p for p in paths if isinstance(_get(doc, p), torch.Tensor)]
        path = draw(st.sampled_from(tensor_paths))
        _poison_tensor(doc, path, draw(st.sampled_from(["nan", "inf", "shape", "scale"])))
    if mode == "rehash" or draw(st.booleans()):
        # A tampered file whose writer also recomputed the digest: only the content checks
        # (structure, counters, finiteness, shapes) can refuse it.
        doc[DIGEST_KEY] = _digest_or_none(doc)
    return f"{mode} {path}", _torch_bytes(doc)


def _get(obj, path):
    for k in path:
        obj = obj[k]
    return obj


def _digest_or_none(doc):
    try:
        return digest(doc)
    except TypeError:
        return "0" * 64


def _same_content(loaded: dict, original: dict) -> bool:
    return digest(loaded) == digest(original)


@settings(FUZZ, max_examples=100)
@given(data=st.data())
def test_fuzz_policy_files(tmp_path_factory, originals, data):
    work = tmp_path_factory.getbasetemp()
    how, raw = data.draw(damaged("policy", originals))
    path = _file(work, raw)
    try:
        policy = load_policy(path)
    except InputError as exc:
        assert isinstance(exc, CheckpointError), exc
        assert str(path) in str(exc), f"{how}: the error does not name the file: {exc}"
        OUTCOMES["policy", "refused"] += 1
        return
    # Loaded: the weights are finite and act finitely on any finite observation.
    a = policy(np.zeros(policy.obs_dim, np.float32))
    assert np.all(np.isfinite(a)) and np.all(np.abs(a) <= 1.0), how
    original = originals["policy"][0]
    sd = policy.actor.state_dict()
    ref = original["policy"]["state_dict"]
    if not all(torch.equal(sd[k], ref[k]) for k in ref):
        # Only a tampered file with a recomputed digest may differ, and then only finitely.
        assert how.startswith(("entry", "tensor", "rehash")), how
    OUTCOMES["policy", "ok"] += 1


@settings(FUZZ, max_examples=80)
@given(data=st.data())
def test_fuzz_checkpoint_files(tmp_path_factory, originals, data):
    work = tmp_path_factory.getbasetemp()
    how, raw = data.draw(damaged("checkpoint", originals))
    path = _file(work, raw)
    try:
        ckpt = load_checkpoint(path)
    except InputError as exc:
        assert isinstance(exc, CheckpointError), exc
        assert str(path) in str(exc), f"{how}: the error does not name the file: {exc}"
        OUTCOMES["checkpoint", "refused"] += 1
        return
    c = ckpt["counters"]
    assert c["global_step"] >= 0 and c["episodes"] >= 0, how
    if how in ("flip", "truncate", "append", "insert"):
        # A damaged byte that still loads must have left the content as it was saved.
        assert _same_content(ckpt, originals["checkpoint"][0]), how
    # What loads must resume (the configuration as train --resume builds it) or be refused.
    run_dir = work / f"resume_{next(_n):05d}"
    run_dir.mkdir()
    (run_dir / "checkpoint.pt").write_bytes(raw)
    try:
        args = build_parser().parse_args(["--resume", str(run_dir), "--no-progress"])
        run, algo_cfg, ck, saved = resolve_resume(args)
        Trainer(run, algo_cfg, run_dir, resume=ck, saved_run=saved)
    except InputError as exc:
        assert str(run_dir) in str(exc), f"{how}: the error does not name the run: {exc}"
        OUTCOMES["checkpoint", "refused at resume"] += 1
        return
    OUTCOMES["checkpoint", "ok"] += 1


def test_saved_files_carry_a_digest_of_their_content(run_dir):
    for name in ("checkpoint.pt", "policy.pt"):
        d = torch.load(run_dir / name, weights_only=True)
        assert d[DIGEST_KEY] == digest(d)


def test_digest_covers_every_tensor_byte(tmp_path):
    obj = {"a": torch.arange(4.0), "b": {"c": [1, 2.5, "x"]}}
    save_checked(obj, tmp_path / "x.pt")
    d = torch.load(tmp_path / "x.pt", weights_only=True)
    d["a"][2] = 2.0000002
    assert digest(d) != d[DIGEST_KEY]
