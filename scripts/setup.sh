#!/usr/bin/env bash
# Create ./.venv on Python >= 3.12 with this project installed (editable, with test extras).
# Idempotent: re-running is a no-op unless pyproject.toml changed. Sourced by the other scripts.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
VENV="$ROOT/.venv"
STAMP="$VENV/.lerobot_focal_installed"

python_ok() { "$1" -c 'import sys; sys.exit(0 if sys.version_info >= (3, 12) else 1)' >/dev/null 2>&1; }

find_python() {
  local cand v
  # A python3.12 on PATH first (a user's machine); then pyenv's 3.12.x (installed but not on PATH
  # here, where a bare `python3.12` is a pyenv shim that refuses to run); then anything >= 3.12.
  for cand in python3.12; do
    if command -v "$cand" >/dev/null 2>&1 && python_ok "$cand"; then command -v "$cand"; return 0; fi
  done
  if command -v pyenv >/dev/null 2>&1; then
    for v in $(pyenv versions --bare 2>/dev/null | grep -E '^3\.(1[2-9])(\.[0-9]+)?$' | sort -V); do
      cand="$(pyenv root)/versions/$v/bin/python3"
      if [ -x "$cand" ] && python_ok "$cand"; then echo "$cand"; return 0; fi
    done
  fi
  for cand in python3.13 python3 python; do
    if command -v "$cand" >/dev/null 2>&1 && python_ok "$cand"; then command -v "$cand"; return 0; fi
  done
  return 1
}

if [ ! -x "$VENV/bin/python" ] || ! python_ok "$VENV/bin/python"; then
  PY="$(find_python)" || { echo "setup: no Python >= 3.12 found (tried python3.12, pyenv, python3.13, python3)." >&2; exit 1; }
  echo "setup: creating $VENV with $PY ($("$PY" --version))"
  rm -rf "$VENV"
  "$PY" -m venv "$VENV"
fi

want="$(sha256sum "$ROOT/pyproject.toml" | cut -d' ' -f1)"
if [ ! -f "$STAMP" ] || [ "$(cat "$STAMP")" != "$want" ]; then
  echo "setup: installing lerobot-focal and its dependencies into $VENV (first time: a few minutes, ~6 GB)"
  "$VENV/bin/python" -m pip install --quiet --upgrade pip
  "$VENV/bin/python" -m pip install --quiet -e "$ROOT[test]"
  echo "$want" > "$STAMP"
fi

# Headless MuJoCo: EGL unless the user chose a backend or has a display.
if [ -z "${MUJOCO_GL:-}" ] && [ -z "${DISPLAY:-}" ]; then export MUJOCO_GL=egl; fi
export PATH="$VENV/bin:$PATH"
