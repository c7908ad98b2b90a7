#!/usr/bin/env bash
# Second README command: set everything up, lint (ruff, import contracts), then run the whole test suite,
# one test process per core.
# Stops at the first failing step.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
source "$ROOT/scripts/setup.sh"
cd "$ROOT"
ruff check src tests studies scripts dev
ruff format --check src tests studies scripts dev
lint-imports
# One test process per core (pytest-xdist); a module's tests stay in one process, so a module-scoped
# fixture (the smoke benchmark) runs once. Modules go out in the order tests/conftest.py sorts them
# (heavy ones first), not xdist's default of the most tests first.
python -m pytest -q -n auto --dist loadscope --no-loadscope-reorder --durations=15 "$@"
