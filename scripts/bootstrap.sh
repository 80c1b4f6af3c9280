#!/usr/bin/env bash
# Set up sb3_mets from nothing and run a job:
#   bash scripts/bootstrap.sh train [train flags]  install, then the main job: train ets_mappo on the default
#                                                  scenario with the default config, then evaluate it
#   bash scripts/bootstrap.sh test [pytest flags]  install with the test extra, then the test suite
#   bash scripts/bootstrap.sh demo [demo flags]    install, then a planner's rollouts and a picture
#   bash scripts/bootstrap.sh install              install only
# It makes a virtualenv (.venv, or $SB3_METS_VENV), installs PyTorch (the CPU build where no NVIDIA GPU
# answers), then the package in editable mode. Running it again reuses what is there.
set -euo pipefail
cd "$(dirname "$0")/.."
job="${1:-train}"
[ $# -gt 0 ] && shift
case "$job" in train|demo|test|install) ;; *) echo "usage: bash scripts/bootstrap.sh train|test|demo|install [flags]" >&2; exit 2;; esac

venv="${SB3_METS_VENV:-.venv}"
python="${PYTHON:-python3}"
[ -x "$venv/bin/python" ] || "$python" -m venv "$venv"
py="$venv/bin/python"
pip=("$py" -m pip install --disable-pip-version-check -q)

if ! "$py" -c "import torch" >/dev/null 2>&1; then
  if command -v nvidia-smi >/dev/null 2>&1 && nvidia-smi -L >/dev/null 2>&1; then
    "${pip[@]}" "torch>=2.1"                       # a GPU: PyPI's default (CUDA) build
  else
    # No GPU: the CPU build. A local wheel of it is used where pip's find-links offer one; else
    # PyTorch's CPU index (PyPI's default Linux build bundles CUDA, several GB).
    "${pip[@]}" "torch==2.13.0+cpu" 2>/dev/null \
      || "${pip[@]}" torch --index-url https://download.pytorch.org/whl/cpu
  fi
fi

if [ "$job" = test ]; then "${pip[@]}" -e ".[tests]"; else "${pip[@]}" -e .; fi

case "$job" in
  train) exec "$py" -m sb3_mets.train --algo ets_mappo --env METS-v1 --final-eval 20 "$@" ;;
  demo) exec "$py" -m sb3_mets.demo "$@" ;;
  test) exec "$py" -m pytest -q -n 2 "$@" ;;
  install) echo "installed: $("$py" -c 'import sb3_mets; print("sb3_mets", sb3_mets.__version__)') in $venv" ;;
esac
