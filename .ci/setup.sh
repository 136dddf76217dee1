#!/usr/bin/env bash
# Creates .venv with Python >= 3.12 and installs lerobot-ariel with the pinned dependency set
# (configs/constraints.txt). Safe to run again: it skips the install when nothing changed.
set -euo pipefail
cd "$(dirname "$0")/.."

find_python() {
  local candidates=()
  [ -n "${PYTHON:-}" ] && candidates+=("$PYTHON")
  candidates+=(python3.12 python3.13 python3)
  if command -v pyenv >/dev/null 2>&1; then
    for p in "$(pyenv root)"/versions/3.12*/bin/python "$(pyenv root)"/versions/3.13*/bin/python; do
      [ -x "$p" ] && candidates+=("$p")
    done
  fi
  for c in "${candidates[@]}"; do
    if command -v "$c" >/dev/null 2>&1 && "$c" -c 'import sys; sys.exit(sys.version_info < (3, 12))' 2>/dev/null; then
      command -v "$c"
      return 0
    fi
  done
  return 1
}

if [ ! -x .venv/bin/python ]; then
  if ! PY=$(find_python); then
    echo "error: Python >= 3.12 not found; install it (e.g. 'pyenv install 3.12') or set PYTHON=/path/to/python3.12" >&2
    exit 1
  fi
  echo "creating .venv with $PY ($("$PY" --version))"
  "$PY" -m venv .venv
fi

stamp=.venv/.ariel-install-stamp
want=$(cat pyproject.toml configs/constraints.txt | sha256sum | cut -d' ' -f1)
if [ "$(cat "$stamp" 2>/dev/null)" != "$want" ]; then
  echo "installing lerobot-ariel and its pinned dependencies into .venv (a fresh machine takes ~6 minutes)"
  # pip's and setuptools' notices (e.g. setuptools' note on every editable install) go to the log; on failure
  # its end is printed
  log=.venv/install.log
  if ! { .venv/bin/python -m pip install --quiet --upgrade pip &&
         .venv/bin/python -m pip install --quiet -c configs/constraints.txt -e ".[dev]"; } > "$log" 2>&1; then
    tail -n 40 "$log" >&2
    echo "error: the install failed (full log: $log)" >&2
    exit 1
  fi
  echo "$want" > "$stamp"
fi
