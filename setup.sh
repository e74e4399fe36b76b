#!/usr/bin/env bash
# One-step set-up on a fresh machine: a project venv in .venv with the CPU build of torch
# (from disk) installed *before* the project, so pip never pulls a multi-GB CUDA build.
#   ./setup.sh        -> runtime install        ./setup.sh test  -> with test extras
#   ./setup.sh explorer -> with the browser explorer (src/explore.py)
# `test` also installs Debian's chromium (the browser tests drive it; never a browser
# download) when it is missing and this runs as root with apt-get; otherwise it says the one
# command that does it, and those tests skip. SPEC2SHAPE_REQUIRE_CHROMIUM=1 (CI) makes a
# failed install an error.
set -euo pipefail
cd "$(dirname "$0")"
extras=""
[ "${1:-}" = "test" ] && extras="[test]"
[ "${1:-}" = "explorer" ] && extras="[explorer]"

install_chromium() {
  if command -v chromium >/dev/null 2>&1 || command -v chromium-browser >/dev/null 2>&1; then
    return 0
  fi
  if [ "$(id -u)" = "0" ] && command -v apt-get >/dev/null 2>&1; then
    echo "setup.sh: installing Debian's chromium for the browser tests (tests/test_explorer.py)"
    if apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null; then
      return 0
    fi
    echo "setup.sh: apt-get could not install chromium; the browser tests will skip" >&2
  else
    echo "setup.sh: no chromium on PATH; the browser tests will skip. Enable them with:" \
      "sudo apt-get install -y chromium" >&2
  fi
  [ "${SPEC2SHAPE_REQUIRE_CHROMIUM:-0}" != "1" ]
}

[ "${1:-}" = "test" ] && install_chromium
[ -x .venv/bin/python ] || python3 -m venv .venv
.venv/bin/python -m pip install --quiet --upgrade pip
.venv/bin/python -m pip install --quiet torch==2.13.0
.venv/bin/python -m pip install --quiet -e ".${extras}"
