"""The quick start: data found from any folder, outputs under renders/, --help without torch."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from smasv_mj import resources

ROOT = Path(__file__).resolve().parents[1]


def _run(args, cwd, **kw):
    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl"), **kw.pop("env", {})}
    return subprocess.run(
        args, cwd=cwd, env=env, capture_output=True, text=True, timeout=kw.pop("timeout", 300)
    )


def test_every_data_kind_resolves_to_the_repository_folders_in_a_checkout():
    assert resources.checkout_root() == ROOT
    for kind, folder in resources.DATA_KINDS.items():
        assert resources.data_dir(kind) == ROOT / folder
    assert resources.data_file("mjcf", "smasv", "smasv.xml").is_file()
    with pytest.raises(ValueError, match="unknown data kind"):
        resources.data_dir("weights")


def test_setup_py_ships_the_same_folders_resources_reads():
    text = (ROOT / "setup.py").read_text()
    for kind, folder in resources.DATA_KINDS.items():
        assert f'"{kind}": "{folder}"' in text


def test_the_enc_is_in_the_repository_with_its_notice():
    enc = ROOT / "charts" / "enc" / "US4MD81M"
    for name in ("US4MD81M.000", "US4MD81M.001", "US4MD81M.002", "US4MD81M.003", "US4MD81A.TXT"):
        assert (enc / name).is_file(), name
    notice = (enc / "README.md").read_text()
    for phrase in ("NOT FOR NAVIGATION", "NOT an official NOAA chart", "Office of Coast Survey"):
        assert phrase in notice
    from smasv_mj.chart.areas import CHARTS_DIR, read_area

    assert read_area(CHARTS_DIR / "chesapeake.toml")["path"] == "enc/US4MD81M/US4MD81M.000"


def test_no_file_in_the_repository_reads_beside_it():
    tracked = subprocess.run(
        ["git", "ls-files"], cwd=ROOT, capture_output=True, text=True, check=True
    ).stdout.split()
    hits = []
    for rel in tracked:
        if rel.endswith((".py", ".toml", ".sh", ".cfg")) and rel != "tests/test_quickstart.py":
            text = (ROOT / rel).read_text(errors="replace")
            if re.search(r"\.\./shared|parent\s*/\s*\"shared\"", text):
                hits.append(rel)
    assert hits == []


def test_a_users_area_file_reads_its_chart_from_its_own_folder(tmp_path):
    """A relative ``path`` is read from the area file's folder, not the repository."""
    from smasv_mj import chart

    src = ROOT / "charts" / "enc" / "US4MD81M"
    mine = tmp_path / "my_charts"
    (mine / "cells").mkdir(parents=True)
    for f in src.glob("US4MD81M.00*"):
        (mine / "cells" / f.name).symlink_to(f)
    text = (ROOT / "charts" / "chesapeake.toml").read_text()
    text = text.replace('"enc/US4MD81M/US4MD81M.000"', '"cells/US4MD81M.000"')
    (mine / "bay.toml").write_text(text)
    c = chart.load(mine / "bay.toml", cache=False)
    assert c.name == "bay" and c.georef is not None and c.grid.any()


def test_chart_list_prints_the_grid_size_from_any_folder(tmp_path):
    from smasv_mj.chart import list_charts

    r = _run([sys.executable, "-m", "smasv_mj.chart", "list"], tmp_path)
    assert r.returncode == 0, r.stderr
    lines = {ln.split()[0]: ln for ln in r.stdout.splitlines()[1:]}
    assert sorted(lines) == list_charts()
    assert re.search(r"\s371 x 519\s+50 m\s", lines["env_train"])
    for ln in lines.values():
        assert re.search(r"\s\d+ x \d+\s+\d+ m\s", ln), ln


def test_chart_show_writes_under_renders_or_out(tmp_path):
    r = _run([sys.executable, "-m", "smasv_mj.chart", "show", "env_train", "--dpi", "30"], tmp_path)
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "renders" / "env_train.png").stat().st_size > 1000
    assert not (tmp_path / "env_train.png").exists()
    out = tmp_path / "elsewhere" / "x.png"
    r = _run(
        [sys.executable, "-m", "smasv_mj.chart", "show", "env_train", "--out", str(out)], tmp_path
    )
    assert r.returncode == 0, r.stderr
    assert out.stat().st_size > 1000


def test_the_algorithm_names_need_no_torch_and_match_the_algorithms():
    from smasv_mj import agents

    assert agents.ALGO_NAMES == tuple(agents.ALGOS)


@pytest.mark.parametrize("module", ["smasv_mj.bench", "smasv_mj.train", "smasv_mj.agents.export"])
def test_help_does_not_import_torch(module, tmp_path):
    code = (
        "import runpy, sys\n"
        f"sys.argv = [{module!r}, '--help']\n"
        "try:\n"
        f"    runpy.run_module({module!r}, run_name='__main__', alter_sys=True)\n"
        "except SystemExit as e:\n"
        "    assert e.code in (0, None), e.code\n"
        "print('torch' in sys.modules, 'mujoco' in sys.modules)\n"
    )
    r = _run([sys.executable, "-c", code], tmp_path)
    assert r.returncode == 0, r.stderr[-2000:]
    assert "usage:" in r.stdout
    assert r.stdout.strip().splitlines()[-1] == "False False"
