#!/usr/bin/env bash
# One entry point for the repo's contract (README):
#   bash scripts/dev.sh test    set up and run the test suite
#   bash scripts/dev.sh train   set up and run the main job (SAC on the training sea)
#   bash scripts/dev.sh setup   set up only (always runs the whole set-up)
# Set-up is idempotent: a .venv beside this script, torch's CPU wheel first (a bare torch
# requirement would pull a multi-GB CUDA build), then the package with its test extras.
# test and train skip it when nothing it depends on changed: a stamp in the venv records the
# hash of pyproject.toml and setup.py and the Python version of the last complete set-up.
set -euo pipefail
cd "$(dirname "$0")/.."
VENV=${SMASV_VENV:-.venv}
PY=${PYTHON:-python3}

STAMP="$VENV/.smasv-setup-stamp"

stamp() {
  { cat pyproject.toml setup.py; "$VENV/bin/python" -c 'import sys; print(sys.version)'; } \
    | sha256sum | cut -d' ' -f1
}

setup_if_changed() {
  if [ -x "$VENV/bin/python" ] && [ -f "$STAMP" ] && [ "$(cat "$STAMP")" = "$(stamp)" ]; then
    return 0
  fi
  setup
}

setup() {
  rm -f "$STAMP"
  if [ ! -x "$VENV/bin/python" ]; then
    "$PY" -m venv "$VENV"
  fi
  "$VENV/bin/python" -m pip install -q --upgrade pip >/dev/null
  if ! "$VENV/bin/python" -c "import torch" 2>/dev/null; then
    "$VENV/bin/python" -m pip install -q "torch==2.13.0" \
      || "$VENV/bin/python" -m pip install -q torch --index-url https://download.pytorch.org/whl/cpu
  fi
  "$VENV/bin/python" -m pip install -q -e ".[test]"
  # Headless rendering: EGL through Mesa works out of the box here; OSMesa is the fallback
  # and needs libosmesa6. Install it where we can (root + apt); never skip silently.
  if ! ldconfig -p 2>/dev/null | grep -q libOSMesa; then
    if command -v apt-get >/dev/null && [ "$(id -u)" = 0 ]; then
      (apt-get install -y -q libosmesa6 >/dev/null 2>&1 \
        || (apt-get update -q >/dev/null 2>&1 && apt-get install -y -q libosmesa6 >/dev/null 2>&1)) \
        || echo "dev.sh: warning: could not install libosmesa6; rendering will use EGL only" >&2
    else
      echo "dev.sh: note: libosmesa6 not installed (no root/apt); rendering will use EGL only" >&2
    fi
  fi
  stamp >"$STAMP"
}

cmd=${1:-test}
shift || true
case "$cmd" in
  setup) setup ;;
  test)
    setup_if_changed
    export MUJOCO_GL=${MUJOCO_GL:-egl}
    # pytest exits 5 when it collects nothing: set -e makes that (and any failure) fail CI.
    "$VENV/bin/python" -m pytest -q "$@"
    ;;
  train)
    setup_if_changed
    export MUJOCO_GL=${MUJOCO_GL:-egl}
    # The default run: the paper's SAC on the training sea (the CLI picks up
    # train/sac_env_train.toml); flags override it (--total-steps N, --resume RUN_DIR, ...).
    "$VENV/bin/python" -m smasv_mj.train "$@"
    ;;
  *) echo "usage: $0 {setup|test|train} [args...]" >&2; exit 2 ;;
esac
