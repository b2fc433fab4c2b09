"""Wheel smoke test: build the wheel, install it into a fresh venv and use it from another folder.

The fresh venv holds only the wheel (``pip install --no-deps``); its dependencies come from this
test's own interpreter through a ``.pth`` line naming that interpreter's site-packages (a plain
path line: the editable install's finder ``.pth`` there is not executed, so the checkout cannot
shadow the wheel). The test checks that ``smasv_mj`` and every data file are imported from the
new venv, then, from an empty folder: every task loads, the gymnasium id resolves, a 300-step
training run finishes, a short clip renders and ``chart list`` lists every area.
It runs in the README's test command (no marker skips it); about a minute on two cores.
"""

from __future__ import annotations

import json
import os
import shutil
import site
import subprocess
import sys
import sysconfig
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _source_files() -> list[str]:
    """What a user's clone holds: tracked files and untracked ones git does not ignore."""
    r = subprocess.run(
        ["git", "ls-files", "-co", "--exclude-standard"],
        cwd=ROOT,
        capture_output=True,
        text=True,
    )
    if r.returncode != 0:
        pytest.skip(f"not a git checkout: {r.stderr.strip()}")
    return [f for f in r.stdout.splitlines() if (ROOT / f).is_file()]


def _run(cmd, cwd, env, timeout=300):
    r = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)
    assert r.returncode == 0, f"{cmd}\nstdout:\n{r.stdout[-3000:]}\nstderr:\n{r.stderr[-3000:]}"
    return r


SMOKE = r"""
import json, sys
from pathlib import Path
import smasv_mj, smasv_mj.resources as res
from smasv_mj import ALL_TASKS, load
out = {"file": smasv_mj.__file__, "data": {k: str(res.data_dir(k)) for k in res.DATA_KINDS},
       "checkout": res.checkout_root() is not None, "tasks": []}
for name in ALL_TASKS:
    env = load(name, seed=0)
    ts = env.reset()
    out["tasks"].append([name, sum(v.size for v in ts.observation.values())])
import gymnasium
genv = gymnasium.make("smasv_mj.envs:smasv_mj/EnvTrain-v0")
obs, _ = genv.reset(seed=0)
out["gym_obs"] = int(obs.shape[0])
from importlib.metadata import entry_points
eps = entry_points(group="gymnasium.envs")
out["entry_points"] = [e.value for e in eps if e.name == "smasv_mj"]
from smasv_mj.agents import load_policy
pol = load_policy("pretrained")  # the shipped file, from the installed package, gate and all
env = load("env_train_traffic", seed=0)
a = pol(env.reset().observation)
out["pretrained"] = {
    "gated": pol.gate is not None,
    "rule_17": pol.manoeuvre is not None,
    "ship_free": pol.ship_free is not None,
    "action": [float(x) for x in a],
}
print(json.dumps(out))
"""


def test_the_wheel_works_from_another_folder(tmp_path):
    src = tmp_path / "src"
    for rel in _source_files():
        dst = src / rel
        dst.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(ROOT / rel, dst)
    env = {
        k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV", "PYTHONHOME")
    }
    env.update(MUJOCO_GL=env.get("MUJOCO_GL", "egl"), PYTHONNOUSERSITE="1")

    # 1. the wheel: package data inside
    wheels = tmp_path / "wheels"
    _run(
        [sys.executable, "-m", "pip", "wheel", str(src), "-w", str(wheels), "--no-deps"]
        + ["--no-build-isolation", "-q"],
        tmp_path,
        env,
    )
    (wheel,) = wheels.glob("smasv_mj-*.whl")
    import zipfile

    names = set(zipfile.ZipFile(wheel).namelist())
    for rel in (
        "smasv_mj/_data/mjcf/smasv/smasv.xml",
        "smasv_mj/_data/charts/chesapeake.toml",
        "smasv_mj/_data/charts/enc/US4MD81M/US4MD81M.000",
        "smasv_mj/_data/charts/enc/US4MD81M/README.md",
        "smasv_mj/_data/scenarios/env3_colregs.toml",
        "smasv_mj/_data/train/sac_env_train.toml",
        "smasv_mj/agents/pretrained/sac_env_train.pt",
        "smasv_mj/agents/pretrained/sac_env_train_traffic.pt",
    ):
        assert rel in names, rel

    # 2. a fresh venv with only the wheel; dependencies through a plain path line
    venv = tmp_path / "venv"
    _run([sys.executable, "-m", "venv", "--without-pip", str(venv)], tmp_path, env)
    py = venv / "bin" / "python"
    purelib = Path(
        subprocess.run(
            [str(py), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
            capture_output=True,
            text=True,
            check=True,
        ).stdout.strip()
    )
    deps = {sysconfig.get_paths()["purelib"], sysconfig.get_paths()["platlib"]}
    deps |= set(site.getsitepackages())
    (purelib / "zz_smasv_test_deps.pth").write_text("\n".join(sorted(deps)) + "\n")
    _run(
        [sys.executable, "-m", "pip", "--python", str(py), "install", "--no-deps", "-q"]
        + [str(wheel)],
        tmp_path,
        env,
    )

    # 3. from an empty folder
    work = tmp_path / "elsewhere"
    work.mkdir()
    r = _run([str(py), "-c", SMOKE], work, env)
    out = json.loads(r.stdout.strip().splitlines()[-1])
    assert Path(out["file"]).is_relative_to(venv), out["file"]
    assert not out["checkout"]
    for kind, path in out["data"].items():
        assert Path(path).is_relative_to(venv), (kind, path)
    from smasv_mj import ALL_TASKS

    assert [t[0] for t in out["tasks"]] == list(ALL_TASKS)
    assert all(n > 0 for _, n in out["tasks"])
    assert out["gym_obs"] > 0
    assert out["entry_points"] == ["smasv_mj.envs:register_envs"]
    shipped = out["pretrained"]
    assert shipped["gated"] and shipped["rule_17"] and shipped["ship_free"]
    assert len(out["pretrained"]["action"]) == 1 and -1.0 <= out["pretrained"]["action"][0] <= 1.0

    run_dir = work / "runs" / "smoke"
    _run(
        [str(py), "-m", "smasv_mj.train", "--total-steps", "300", "--eval-every", "0"]
        + ["--no-progress", "--torch-threads", "1", "--run-dir", str(run_dir)],
        work,
        env,
        timeout=400,
    )
    assert (run_dir / "checkpoint.pt").is_file() and (run_dir / "policy.pt").is_file()

    clip = work / "clip.gif"
    _run(
        [str(py), "-m", "smasv_mj.render", "env_train_fixed", "--policy", str(run_dir)]
        + ["--max-steps", "6", "--frame-every", "1", "--width", "160", "--height", "120"]
        + ["--out", str(clip)],
        work,
        env,
    )
    assert clip.stat().st_size > 1000

    r = _run([str(py), "-m", "smasv_mj.chart", "list"], work, env)
    listed = [ln.split()[0] for ln in r.stdout.splitlines()[1:] if ln.strip()]
    from smasv_mj.chart import list_charts

    assert listed == list_charts() and "chesapeake" in listed
