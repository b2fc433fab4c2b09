"""Ray as the engine for independent runs (``--ray``): the same numbers as the serial path.

Ray is an optional extra (``pip install -e ".[ray]"``); without it these tests are skipped and
say so. They start one local Ray instance (a few seconds) shared by the module."""

from __future__ import annotations

import csv
import os

import pytest

from smasv_mj import parallel

ray = pytest.importorskip("ray", reason="Ray is an optional extra: pip install -e '.[ray]'")


@pytest.fixture(scope="module")
def local_ray():
    os.environ.setdefault("MUJOCO_GL", "egl")
    parallel.ray_init(parallel.LOCAL)
    yield ray
    ray.shutdown()


def test_ray_workers_get_mujoco_gl_before_anything_imports_mujoco(local_ray):
    (facts,) = parallel.map_runs(parallel.worker_facts, [()], ray_address=parallel.LOCAL)
    assert facts["pid"] != os.getpid()
    assert facts["env"]["MUJOCO_GL"] == os.environ["MUJOCO_GL"]
    assert facts["env"]["OMP_NUM_THREADS"] == "1"
    assert not facts["mujoco_imported"]  # set before the worker loaded MuJoCo


def test_an_error_in_a_task_is_raised_as_itself(local_ray):
    import json

    with pytest.raises(json.JSONDecodeError):
        parallel.map_runs(json.loads, [("1",), ("not json",)], ray_address=parallel.LOCAL)


def _returns(run_dir):
    with open(run_dir / "episodes.csv", newline="") as fh:
        return [(r["global_step"], r["return"]) for r in csv.DictReader(fh)]


def test_compare_on_ray_gives_the_serial_numbers(tmp_path, local_ray):
    from smasv_mj import compare

    cfg = tmp_path / "sac.toml"
    cfg.write_text(
        "[sac]\nlearning_starts = 100\nbatch_size = 16\nactor_hidden = [8]\ncritic_hidden = [8]\n"
    )
    common = [
        "--task",
        "gym:Pendulum-v1",
        "--algos",
        "sac",
        "--seeds",
        "2",
        "--total-steps",
        "400",
        "--window",
        "1",
        "--torch-threads",
        "1",
        "--no-progress",
        "--config",
        f"sac={cfg}",
    ]
    assert compare.main([*common, "--out", str(tmp_path / "serial")]) == 0
    assert compare.main([*common, "--out", str(tmp_path / "ray"), "--ray"]) == 0
    for seed in (1, 2):
        a = _returns(tmp_path / "serial" / "runs" / f"sac__{seed}")
        b = _returns(tmp_path / "ray" / "runs" / f"sac__{seed}")
        assert len(a) == 2 and a == b
    assert _returns(tmp_path / "serial" / "runs" / "sac__1") != _returns(
        tmp_path / "serial" / "runs" / "sac__2"
    )


def _without_times(x):
    if isinstance(x, dict):
        return {k: _without_times(v) for k, v in x.items() if k not in ("wall_s", "figure")}
    if isinstance(x, list):
        return [_without_times(v) for v in x]
    return x


def test_evaluate_on_ray_gives_the_serial_results(tmp_path, local_ray):
    import json

    from smasv_mj import evaluate

    common = [
        "--policy",
        "autopilot",
        "--areas",
        "dover",
        "--episodes",
        "2",
        "--max-steps",
        "40",
        "--colregs",
        "env3_colregs",
        "--multi",
        "multi_ship_3",
        "--no-figures",
    ]
    assert evaluate.main([*common, "--out", str(tmp_path / "serial")]) == 0
    assert evaluate.main([*common, "--out", str(tmp_path / "ray"), "--ray"]) == 0
    a, b = (json.loads((tmp_path / d / "results.json").read_text()) for d in ("serial", "ray"))
    for section in ("areas", "colregs", "multi_ship"):
        assert _without_times(a[section]) == _without_times(b[section]), section
    assert a["failed"] == [] and len(a["areas"]["dover"]["episodes"]) == 2
    assert a["colregs"]["env3_colregs"]["targets"] and a["multi_ship"]["multi_ship_3"]["outcomes"]
