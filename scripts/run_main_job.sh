#!/usr/bin/env bash
# First README command: set everything up, then run the main job end to end on the embedded default -
# the smoke benchmark (scripted demos -> lerobot-train -> lerobot-eval on aloha_rgbd -> tables and plots).
# Nothing is downloaded. Extra arguments go to lerobot-focal-bench (e.g. --preset cpu).
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
source "$ROOT/scripts/setup.sh"
cd "$ROOT"
if [ "$#" -eq 0 ]; then set -- --preset smoke; fi
lerobot-focal-bench "$@"
