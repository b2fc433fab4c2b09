"""``python -m smasv_mj.bench policy``: the shipped file against its layers left out one by one,
down to the actor alone, on the same recorded observations, and bad input as one line."""

from __future__ import annotations

import json

import pytest

from smasv_mj.bench.__main__ import main
from tests.test_colregs_teacher import _one_torch_thread  # noqa: F401 (autouse fixture)


def test_the_file_is_timed_beside_each_layer_left_out_on_the_same_observations(capsys):
    argv = ["policy", "--episodes", "1", "--max-steps", "60", "--repeats", "1", "--json"]
    assert main(argv) == 0
    out = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert out["steps"] == 60 and sum(out["counts"].values()) == 60
    # The shipped file has every layer, so every variant is there; the reference last.
    assert list(out["ms"]) == [
        "the file",
        "without the ship-free actor",
        "without the Rule 17 layer",
        "gate only",
        "actor alone (reference)",
    ]
    seen = [k for k, n in out["counts"].items() if n]
    assert seen  # every step got a kind
    for row in out["ms"].values():
        for kind, ms in row.items():
            assert (ms is None) == (kind not in seen)
            assert ms is None or ms > 0.0


@pytest.mark.parametrize(
    "extra, message",
    [
        (["--repeats", "0"], "--repeats must be at least 1"),
        (["--policy", "pretrained-static"], "no traffic input"),
        (["--policy", "missing.pt"], "no such policy file"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(capsys, extra, message):
    assert main(["policy", "--episodes", "1", "--max-steps", "5", *extra]) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1
