"""The SAC benchmark: its analytic FLOP count, and the command itself."""

from __future__ import annotations

import re
import subprocess
import sys

import torch
from torch.utils.flop_counter import FlopCounterMode

from smasv_mj.agents.sac import SAC, SACConfig
from smasv_mj.bench.sac import sac_update_flops

torch.set_num_threads(1)


def test_analytic_update_flops_equal_torchs_count_of_the_executed_matmuls():
    obs_dim, act_dim, batch = 28, 1, 64
    agent = SAC(
        obs_dim,
        act_dim,
        SACConfig(batch_size=batch, buffer_size=batch, learning_starts=0),
        torch.device("cpu"),
        seed=0,
    )
    obs, act = torch.randn(batch, obs_dim), torch.rand(batch, act_dim) * 2 - 1
    rew, discount = torch.randn(batch), torch.full((batch,), 0.99)
    with FlopCounterMode(display=False) as counter:
        agent.update(obs, act, rew, obs, discount)
    expected = sac_update_flops(obs_dim, act_dim, (256, 256), (256, 256, 256, 256), batch)
    assert counter.get_total_flops() == expected


def test_bench_sac_reports_ours_sb3_ratio_and_peak_fraction():
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "smasv_mj.bench",
            "sac",
            "--updates",
            "3",
            "--warmup",
            "1",
            "--repeats",
            "1",
            "--threads",
            "1",
            "--batch-size",
            "32",
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode == 0, out.stderr
    ours = float(re.search(r"ours:\s+([\d.]+) updates/s", out.stdout).group(1))
    sb3 = float(re.search(r"sb3:\s+([\d.]+) updates/s", out.stdout).group(1))
    ratio = float(re.search(r"ratio ours/sb3: ([\d.]+)x", out.stdout).group(1))
    frac = float(re.search(r"reaches ([\d.]+) % of it", out.stdout).group(1))
    assert ours > 0 and sb3 > 0 and 0 < frac < 100
    assert abs(ratio - ours / sb3) < 0.01 + 0.01 * ratio
