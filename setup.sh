#!/usr/bin/env bash
# One-step set-up on a fresh machine: a project venv in .venv with the CPU build of torch
# (from disk) installed *before* the project, so pip never pulls a multi-GB CUDA build.
#   ./setup.sh        -> runtime install        ./setup.sh test  -> with test extras
#   ./setup.sh explorer -> with the browser explorer (src/explore.py)
set -euo pipefail
cd "$(dirname "$0")"
extras=""
[ "${1:-}" = "test" ] && extras="[test]"
[ "${1:-}" = "explorer" ] && extras="[explorer]"
[ -x .venv/bin/python ] || python3 -m venv .venv
.venv/bin/python -m pip install --quiet --upgrade pip
.venv/bin/python -m pip install --quiet torch==2.13.0
.venv/bin/python -m pip install --quiet -e ".${extras}"
