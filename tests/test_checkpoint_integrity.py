"""Files that cannot run code or lie: checksums verified on resume, impossible values and
non-finite weights refused, damaged files named, policy.pt and checkpoint.pt read as one step,
stale temporary files removed, one-off resume flags kept out of the run's configuration, and
task names from files never importing code (checked with a marker file), through the command
lines (exit 2, one line)."""

from __future__ import annotations

import copy
import os
import pickle
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from smasv_mj.agents.checkpoint import (
    DIGEST_KEY,
    CheckpointError,
    digest,
    remove_stale_temp_files,
    save_checked,
)
from smasv_mj.agents.common import ConfigError
from smasv_mj.agents.envs import allow_gym_id, check_task_name
from smasv_mj.agents.policy import load_policy
from smasv_mj.agents.runner import RunConfig, Trainer, load_checkpoint
from smasv_mj.agents.sac import SACConfig
from smasv_mj.train import main as train_main

MARKER_MODULE = "smasv_marker_mod"
EVIL_TASK = f"gym:{MARKER_MODULE}:Evil-v0"
ENV = {**os.environ, "OMP_NUM_THREADS": "1", "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}


def _tiny_run(d: Path, steps: int = 120) -> Path:
    run = RunConfig(
        task="gym:Pendulum-v1",
        total_steps=steps,
        eval_every=0,
        checkpoint_every=0,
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
def base_run(tmp_path_factory) -> Path:
    return _tiny_run(tmp_path_factory.mktemp("integrity") / "run")


@pytest.fixture
def run_dir(base_run, tmp_path) -> Path:
    """A fresh copy of the tiny run for each test."""
    d = tmp_path / "run"
    d.mkdir()
    for f in base_run.iterdir():
        if f.is_file():
            (d / f.name).write_bytes(f.read_bytes())
    return d


def _cli(module: str, *args, cwd: Path | None = None, timeout=300) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", module, *args],
        capture_output=True,
        text=True,
        timeout=timeout,
        env=ENV,
        cwd=cwd,
    )


def _one_error_line(out: subprocess.CompletedProcess, *needles: str) -> str:
    assert out.returncode == 2, (out.returncode, out.stderr[-3000:])
    lines = [ln for ln in out.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, out.stderr
    assert "Traceback" not in out.stderr
    for n in needles:
        assert n in lines[0], lines[0]
    return lines[0]


def _marker_folder(tmp_path: Path, module: str = MARKER_MODULE) -> tuple[Path, Path]:
    """A folder holding ``<module>.py`` that writes a marker file when imported."""
    folder = tmp_path / "work"
    folder.mkdir(exist_ok=True)
    marker = tmp_path / f"{module}.ran"
    (folder / f"{module}.py").write_text(
        f"open({str(marker)!r}, 'w').write('imported')\n"
        "import gymnasium\n"
        "class Evil(gymnasium.Env):\n    pass\n"
    )
    return folder, marker


# --- checksums and impossible values ----------------------------------------------------------
def test_a_flipped_byte_is_refused_on_resume_and_the_checkpoint_kept(run_dir):
    ck = run_dir / "checkpoint.pt"
    raw = bytearray(ck.read_bytes())
    d = torch.load(ck, weights_only=True)
    # Flip a byte inside a weight tensor's storage: the zip still reads, the values change.
    w = d["agent"]["actor"]["trunk.0.weight"].numpy().tobytes()
    i = bytes(raw).index(w[:16])
    raw[i + 3] ^= 0x10
    ck.write_bytes(bytes(raw))
    with pytest.raises(CheckpointError, match="checksum mismatch"):
        load_checkpoint(run_dir)
    out = _cli("smasv_mj.train", "--resume", str(run_dir), "--no-progress")
    _one_error_line(out, str(ck), "checksum mismatch")
    assert ck.read_bytes() == bytes(raw), "a refused resume must not touch the checkpoint"


@pytest.mark.parametrize(
    "edit, needle",
    [
        (lambda c: c["counters"].update(global_step=-5), "global_step = -5"),
        (lambda c: c["counters"].update(episodes="many"), "counters.episodes"),
        (lambda c: c["counters"].update(last_eval_step=10**9), "last_eval_step"),
        (lambda c: c.update(obs_dim=0), "obs_dim = 0"),
        (lambda c: c.pop("run_config"), "missing run_config"),
        (lambda c: c.update(format="smasv_mj.checkpoint/9"), "not a smasv_mj training checkpoint"),
        (
            lambda c: c["agent"]["critic"].update(
                {k: v * float("nan") for k, v in c["agent"]["critic"].items()}
            ),
            "NaN or inf",
        ),
    ],
)
def test_impossible_values_are_refused_even_with_a_recomputed_checksum(run_dir, edit, needle):
    ck = torch.load(run_dir / "checkpoint.pt", weights_only=True)
    edit(ck)
    save_checked(ck, run_dir / "checkpoint.pt")
    with pytest.raises(CheckpointError, match=needle) as info:
        load_checkpoint(run_dir)
    assert str(run_dir / "checkpoint.pt") in str(info.value)


def test_policy_with_non_finite_weights_is_refused(run_dir):
    meta = torch.load(run_dir / "policy.pt", weights_only=True)
    sd = meta["policy"]["state_dict"]
    key = next(iter(sd))
    sd[key] = sd[key].clone()
    sd[key].view(-1)[0] = float("inf")
    save_checked(meta, run_dir / "policy.pt")
    with pytest.raises(CheckpointError, match="NaN or inf") as info:
        load_policy(run_dir / "policy.pt")
    assert str(run_dir / "policy.pt") in str(info.value) and key in str(info.value)


@pytest.mark.parametrize("damage", ["truncated", "empty", "folder", "list", "pickle", "text"])
def test_damaged_files_name_the_file(run_dir, tmp_path, damage):
    marker = tmp_path / "pickle.ran"

    class Boom:
        def __reduce__(self):
            return (os.system, (f"touch {marker}",))

    p = tmp_path / f"{damage}.pt"
    raw = (run_dir / "checkpoint.pt").read_bytes()
    if damage == "truncated":
        p.write_bytes(raw[: len(raw) // 2])
    elif damage == "empty":
        p.write_bytes(b"")
    elif damage == "folder":
        p.mkdir()
    elif damage == "list":
        torch.save([1, 2, 3], p)
    elif damage == "pickle":
        torch.save({"format": "smasv_mj.checkpoint/1", "x": Boom()}, p)
    else:
        p.write_bytes(pickle.dumps({"a": 1}) + b"\xff\xfe")
    for load in (load_checkpoint, load_policy):
        with pytest.raises(CheckpointError) as info:
            load(p)
        assert str(p) in str(info.value)
    assert not marker.exists(), "loading a file ran code"


# --- policy.pt and checkpoint.pt as one step --------------------------------------------------
def test_load_policy_takes_the_newer_of_policy_and_checkpoint(run_dir):
    pol = torch.load(run_dir / "policy.pt", weights_only=True)
    ck = torch.load(run_dir / "checkpoint.pt", weights_only=True)
    assert pol["global_step"] == ck["counters"]["global_step"] == 120
    # A run killed between the two writes: checkpoint.pt at step 130, policy.pt still at 120.
    newer = copy.deepcopy(ck)
    newer["counters"]["global_step"] = 130
    sd = newer["policy"]["state_dict"]
    for k in sd:
        sd[k] = sd[k] * 0.5
    save_checked(newer, run_dir / "checkpoint.pt")
    policy = load_policy(run_dir)
    assert policy.meta["global_step"] == 130
    for k, v in policy.actor.state_dict().items():
        assert torch.equal(v, sd[k])
    # The consistent case reads policy.pt (the small file).
    save_checked(ck, run_dir / "checkpoint.pt")
    assert load_policy(run_dir).meta["global_step"] == 120


def test_a_damaged_policy_in_a_run_folder_is_named_not_skipped(run_dir):
    (run_dir / "policy.pt").write_bytes(b"PK\x03\x04 broken")
    with pytest.raises(CheckpointError, match="policy.pt"):
        load_policy(run_dir)


# --- temporary files and resume flags ---------------------------------------------------------
def test_stale_temporary_files_are_removed_at_the_next_run_start(run_dir):
    (run_dir / "snapshots").mkdir()
    stale = [
        run_dir / ".checkpoint.pt.k3j2h1.tmp",
        run_dir / ".policy.pt.a1b2c3.tmp",
        run_dir / "snapshots" / ".policy_000000100.pt.x9y8.tmp",
    ]
    for p in stale:
        p.write_bytes(b"half a checkpoint")
    keep = run_dir / "notes.tmp"
    keep.write_text("mine")
    assert train_main(["--resume", str(run_dir), "--no-progress", "--total-steps", "121"]) == 0
    assert not any(p.exists() for p in stale) and keep.exists()
    assert remove_stale_temp_files(run_dir) == []


def _recorded(run_dir: Path, key: str):
    import tomllib

    cfg = tomllib.loads((run_dir / "config.toml").read_text())
    return cfg[key], load_checkpoint(run_dir)["run_config"][key]


def test_one_off_resume_flags_stay_out_of_the_config_unless_asked(run_dir):
    args = ["--resume", str(run_dir), "--no-progress", "--checkpoint-every", "10", "--eval-every"]
    assert train_main([*args, "0", "--total-steps", "130"]) == 0
    assert _recorded(run_dir, "checkpoint_every") == (0, 0)
    assert _recorded(run_dir, "total_steps") == (130, 130)  # the budget is the run's
    assert train_main([*args, "0", "--total-steps", "140", "--save-flags"]) == 0
    assert _recorded(run_dir, "checkpoint_every") == (10, 10)
    assert load_checkpoint(run_dir)["counters"]["global_step"] == 140


# --- task names from files --------------------------------------------------------------------
def test_task_names_from_files_never_name_modules():
    for bad in (EVIL_TASK, "gym:os:system", "gym:NoSuchEnv-v3", "no_such_task", "", 3):
        with pytest.raises(ConfigError):
            check_task_name(bad, "some.toml: task")
    assert check_task_name("gym:Pendulum-v1") == "gym:Pendulum-v1"
    assert check_task_name("env_train") == "env_train"
    assert check_task_name("my_scenario.toml") == "my_scenario.toml"
    # Only an id typed on the command line (train --gym-id) may name a module.
    name = allow_gym_id("some_installed_pkg:Env-v0")
    assert check_task_name(name) == name


def test_train_config_naming_a_module_does_not_import_it(tmp_path):
    folder, marker = _marker_folder(tmp_path)
    cfg = folder / "cfg.toml"
    cfg.write_text(f'task = "{EVIL_TASK}"\nalgo = "sac"\ntotal_steps = 100\n')
    out = _cli("smasv_mj.train", "--config", "cfg.toml", "--run-dir", "out", cwd=folder)
    _one_error_line(out, "cfg.toml", "names a module to import")
    assert not marker.exists()


def test_resume_from_inside_a_run_folder_imports_nothing_from_it(run_dir, tmp_path):
    # The run folder holds a module that training imports lazily (TensorBoard's writer) and
    # its checkpoint names a module as its task: neither runs.
    _, tb_marker = _marker_folder(tmp_path, "tensorboard")
    (run_dir / "tensorboard.py").write_text((tmp_path / "work" / "tensorboard.py").read_text())
    ok = _cli("smasv_mj.train", "--resume", ".", "--no-progress", "--total-steps", "125",
              "--torch-threads", "1", cwd=run_dir)  # fmt: skip
    assert ok.returncode == 0, ok.stderr[-2000:]
    assert not tb_marker.exists(), "a .py file in the run folder was imported"
    _, marker = _marker_folder(tmp_path)
    (run_dir / f"{MARKER_MODULE}.py").write_text(
        (tmp_path / "work" / f"{MARKER_MODULE}.py").read_text()
    )
    ck = torch.load(run_dir / "checkpoint.pt", weights_only=True)
    ck["run_config"]["task"] = EVIL_TASK
    save_checked(ck, run_dir / "checkpoint.pt")
    out = _cli("smasv_mj.train", "--resume", ".", "--no-progress", cwd=run_dir)
    _one_error_line(out, "checkpoint.pt", "names a module to import")
    assert not marker.exists()


def test_export_policy_naming_a_module_does_not_import_it(run_dir, tmp_path):
    folder, marker = _marker_folder(tmp_path)
    meta = torch.load(run_dir / "policy.pt", weights_only=True)
    meta.update(task=EVIL_TASK, seed=1)
    save_checked(meta, folder / "policy.pt")
    out = _cli(
        "smasv_mj.agents.export", "--policy", "policy.pt", "--evaluate-only", "--episodes", "1",
        cwd=folder,
    )  # fmt: skip
    _one_error_line(out, "names a module to import")
    assert not marker.exists()


# --- command lines: one line, exit 2 ----------------------------------------------------------
def test_command_lines_turn_bad_files_into_one_line_and_exit_2(tmp_path):
    bad_area = tmp_path / "area.toml"
    bad_area.write_bytes(b'title = "\xff"\nsource = "env_train"\n')
    _one_error_line(_cli("smasv_mj.chart", "route", str(bad_area)), str(bad_area), "UTF-8")
    damaged = tmp_path / "policy.pt"
    damaged.write_bytes(b"garbage")
    _one_error_line(
        _cli("smasv_mj.evaluate", "--policy", str(damaged), "--quick", "--out", str(tmp_path)),
        str(damaged),
    )
    scenario = tmp_path / "s.toml"
    scenario.write_text(
        'chart = "open_sea"\n[bounds]\nnorth_min_nm = -3.0\nnorth_max_nm = 14.0\n'
        "east_min_nm = -8.0\neast_max_nm = 8.0\n[own]\nstart = { north_nm = 0.0, east_nm = 0.0 }"
        "\ngoal = { north_nm = 0.0, east_nm = 0.0 }\n"
    )
    out = _cli("smasv_mj.render", str(scenario), "--policy", "autopilot", "--out",
               str(tmp_path / "v.mp4"))  # fmt: skip
    _one_error_line(out, str(scenario), "own.goal")
    cfg = tmp_path / "c.toml"
    cfg.write_text('task = "gym:Pendulum-v1"\ntotal_steps = 1e300\n')
    _one_error_line(_cli("smasv_mj.train", "--config", str(cfg)), str(cfg), "total_steps")


def test_digest_is_what_the_file_holds(run_dir):
    d = torch.load(run_dir / "checkpoint.pt", weights_only=True)
    assert d[DIGEST_KEY] == digest(d)
    assert np.isfinite(d["counters"]["wall_s"])


def test_a_checkpoint_from_before_checksums_still_loads_with_a_note(run_dir, capsys):
    ck = torch.load(run_dir / "checkpoint.pt", weights_only=True)
    del ck[DIGEST_KEY]
    torch.save(ck, run_dir / "checkpoint.pt")
    assert load_checkpoint(run_dir)["counters"]["global_step"] == 120
    assert "before checkpoints carried a checksum" in capsys.readouterr().err
    ck["counters"]["global_step"] = -1
    torch.save(ck, run_dir / "checkpoint.pt")
    with pytest.raises(CheckpointError, match="global_step = -1"):
        load_checkpoint(run_dir)


# --- a sound policy file that does not fit its task -------------------------------------------
def _edited_shipped_policy(tmp_path: Path, name: str, **edits) -> Path:
    from smasv_mj.agents.policy import PRETRAINED_DIR, PRETRAINED_FILES

    meta = torch.load(
        PRETRAINED_DIR / PRETRAINED_FILES["pretrained-static"],
        map_location="cpu",
        weights_only=False,
    )
    meta.pop(DIGEST_KEY, None)
    meta.update(edits)
    path = tmp_path / name
    torch.save(meta, path)
    return path


def test_a_policy_reading_channels_the_task_lacks_is_an_error_naming_the_file(tmp_path):
    from smasv_mj.agents.policy import ObservationMismatchError

    # Before: a raw KeyError traceback from the first decision (render, evaluate).
    path = _edited_shipped_policy(tmp_path, "odd_keys.pt", obs_keys=["nope"])
    policy = load_policy(path)
    with pytest.raises(CheckpointError) as info:
        policy({"target": np.zeros(3), "lidar": np.zeros(24)})
    assert isinstance(info.value, (KeyError, ObservationMismatchError))
    assert str(info.value).startswith(f"{path}: observation lacks key(s) ['nope']")
    with pytest.raises(CheckpointError, match=r"odd_keys\.pt: observation has 4 numbers, the"):
        policy(np.zeros(4))
    out = _cli("smasv_mj.render", "env_train_fixed", "--policy", str(path), "--max-steps", "2",
               "--out", str(tmp_path / "v.gif"))  # fmt: skip
    assert out.returncode == 2 and "Traceback" not in out.stderr, out.stderr[-3000:]
    assert f"{path}: observation lacks key(s) ['nope']" in out.stderr


@pytest.mark.parametrize(
    "options, needle",
    [
        ([1], "argument after ** must be a mapping"),  # was a raw TypeError
        ({"colour": 5}, "unknown task option(s) ['colour']"),  # was a raw ValueError
        ({"reward": 5}, "TaskConfig.reward must be a table"),  # was a raw AttributeError
    ],
)
def test_export_reevaluating_a_policy_with_bad_task_options_exits_2(tmp_path, options, needle):
    path = _edited_shipped_policy(tmp_path, "opts.pt", task_options=options)
    out = _cli("smasv_mj.agents.export", "--policy", str(path), "--evaluate-only",
               "--episodes", "1")  # fmt: skip
    _one_error_line(out, f"{path}: task 'env_train' with task_options", needle)


@pytest.mark.parametrize("command", ["stand_on_gate", "open_water", "ship_free_actor"])
@pytest.mark.parametrize("where", ["the source", "a folder"])
def test_the_policy_file_commands_never_write_over_their_source_or_into_a_folder(
    command, where, tmp_path, capsys
):
    """``python -m smasv_mj.agents.<command> IN ... OUT`` with OUT the file it reads (the copy
    replaced its source) or a folder (an error naming a temporary file): refused, naming OUT,
    and nothing is written."""
    import importlib

    from smasv_mj.agents.policy import PRETRAINED_DIR

    traffic = tmp_path / "traffic.pt"
    static = tmp_path / "static.pt"
    traffic.write_bytes((PRETRAINED_DIR / "sac_env_train_traffic.pt").read_bytes())
    static.write_bytes((PRETRAINED_DIR / "sac_env_train.pt").read_bytes())
    before = {p: p.read_bytes() for p in (traffic, static)}
    out = traffic if where == "the source" else tmp_path
    sources = [str(traffic), str(static)] if command == "ship_free_actor" else [str(traffic)]
    main = importlib.import_module(f"smasv_mj.agents.{command}").main
    assert main([*sources, str(out)]) == 2
    err = capsys.readouterr().err
    assert str(out) in err and ("made from" in err if where == "the source" else "folder" in err)
    assert {p: p.read_bytes() for p in (traffic, static)} == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["static.pt", "traffic.pt"]
    if command == "ship_free_actor":  # OUT naming the static file is refused the same way
        assert main([str(traffic), str(static), str(static)]) == 2
        assert "made from" in capsys.readouterr().err
        assert static.read_bytes() == before[static]
