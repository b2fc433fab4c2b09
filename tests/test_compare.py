"""``python -m smasv_mj.compare``: the convergence criterion and the command."""

from __future__ import annotations

import csv
import os
import subprocess
import sys

import numpy as np

from smasv_mj.compare import convergence_episode, moving_average


def test_moving_average_is_trailing_and_shorter_at_the_start():
    np.testing.assert_allclose(moving_average([1, 2, 3, 4], 2), [1, 1.5, 2.5, 3.5])


def test_convergence_episode_finds_where_a_curve_settles_on_its_plateau():
    rng = np.random.default_rng(0)
    # Rises linearly for 300 episodes, then stays at 100 with a little noise.
    curve = np.concatenate([np.linspace(0, 100, 300), np.full(700, 100.0)])
    episode, plateau = convergence_episode(curve + rng.normal(0, 1, 1000), 10, 0.1, 0.05)
    assert 280 <= episode <= 310
    assert abs(plateau - 100) < 1


def test_a_curve_still_rising_at_the_end_has_not_converged():
    episode, _ = convergence_episode(np.linspace(0, 100, 500), 10, 0.1, 0.05)
    assert episode is None


def test_compare_cli_writes_curves_and_the_convergence_table(tmp_path):
    cfgs = []
    for algo, body in [
        ("sac", "[sac]\nlearning_starts = 100\nbatch_size = 16\n"),
        ("ppo", "[ppo]\nn_steps = 64\nminibatches = 2\nepochs = 1\n"),
    ]:
        p = tmp_path / f"{algo}.toml"
        p.write_text(body + "actor_hidden = [8]\ncritic_hidden = [8]\n")
        cfgs += ["--config", f"{algo}={p}"]
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "smasv_mj.compare",
            "--task",
            "gym:Pendulum-v1",
            "--algos",
            "sac,ppo",
            "--seeds",
            "2",
            "--total-steps",
            "600",
            "--out",
            str(tmp_path / "cmp"),
            "--window",
            "2",
            "--torch-threads",
            "1",
            "--no-progress",
            *cfgs,
        ],
        capture_output=True,
        text=True,
        timeout=120,
        env={**os.environ, "OMP_NUM_THREADS": "1"},
    )
    assert out.returncode == 0, out.stderr[-2000:]
    cmp = tmp_path / "cmp"
    assert (cmp / "curves.png").stat().st_size > 1000
    with open(cmp / "curves.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 3  # 600 steps = 3 Pendulum episodes
    assert set(rows[0]) == {"episode", "sac_mean", "sac_std", "ppo_mean", "ppo_std"}
    table = (cmp / "convergence.md").read_text()
    assert "Criterion:" in table and "| sac | 2 |" in table and "| ppo | 2 |" in table
    for algo in ("sac", "ppo"):
        for seed in (1, 2):
            assert (cmp / "runs" / f"{algo}__{seed}" / "checkpoint.pt").exists()


def test_ray_without_ray_installed_is_one_error_line_and_exit_2(tmp_path, monkeypatch, capsys):
    from smasv_mj import compare

    monkeypatch.setitem(sys.modules, "ray", None)  # import ray raises ImportError
    code = compare.main(
        ["--task", "gym:Pendulum-v1", "--algos", "sac", "--seeds", "1", "--total-steps", "10",
         "--out", str(tmp_path), "--ray"]
    )  # fmt: skip
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "pip install -e '.[ray]'" in err[0]
