#!/usr/bin/env bash
# Second README command: set everything up, lint (ruff, import contracts), then run the whole test suite.
# Stops at the first failing step.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
source "$ROOT/scripts/setup.sh"
cd "$ROOT"
ruff check src tests benchmarks scripts
ruff format --check src tests benchmarks scripts
lint-imports
python -m pytest -q --durations=15 "$@"
