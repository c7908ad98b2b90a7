#!/usr/bin/env bash
# Evaluate one trained policy on every aloha_rgbd scene of one or both tasks, then tabulate the paper's
# phase success rates (Tables 2-6 layout) with lerobot-focal-report.
#
#   examples/eval_aloha_rgbd.sh outputs/train/focal_cvae/checkpoints/last/pretrained_model focal_cvae
#   examples/eval_aloha_rgbd.sh <checkpoint> act --env.episode_length=100   # extra args go to lerobot-eval
#
# Environment variables (all optional):
#   TASKS="transfer_cube insertion"   presets to use (configs/env/<task>_<SIZE>_<scene>.yaml)
#   SCENES="normal dim overexposed shadow background_color camouflage depth_noise"
#   SIZE=120x160                      image size the policy was trained at (120x160 or 480x640)
#   N_EPISODES=50 BATCH_SIZE=2        episodes per scene; BATCH_SIZE > 1 runs async vector envs
#   OUT=outputs/eval_aloha_rgbd       results go to $OUT/<name>/<task id>/<scene>/eval_info.json
# Headless machines: the env picks MUJOCO_GL=egl when MUJOCO_GL is unset and there is no display.
set -euo pipefail

if [[ $# -lt 2 ]]; then
  echo "usage: $0 <pretrained_model dir> <name for the report> [extra lerobot-eval args]" >&2
  exit 2
fi
POLICY_PATH=$1
NAME=$2
shift 2
TASKS=${TASKS:-"transfer_cube insertion"}
SCENES=${SCENES:-"normal dim overexposed shadow background_color camouflage depth_noise"}
SIZE=${SIZE:-120x160}
N_EPISODES=${N_EPISODES:-50}
BATCH_SIZE=${BATCH_SIZE:-2}
OUT=${OUT:-outputs/eval_aloha_rgbd}
CONFIGS="$(cd "$(dirname "$0")/.." && pwd)/configs/env"

# Short task name -> gym-aloha task id, from the package's one table (lerobot_focal.constants.TASK_IDS).
task_id_of() {
  python - "$1" <<'PY'
import sys

from lerobot_focal.constants import TASK_IDS

if sys.argv[1] not in TASK_IDS:
    sys.exit(f"unknown task {sys.argv[1]!r}; valid: {', '.join(TASK_IDS)}")
print(TASK_IDS[sys.argv[1]])
PY
}

for task in $TASKS; do
  task_id=$(task_id_of "$task") || exit 2
  for scene in $SCENES; do
    preset="$CONFIGS/${task}_${SIZE}_${scene}.yaml"
    [[ -f $preset ]] || { echo "no preset $preset" >&2; exit 2; }
    run_dir="$OUT/$NAME/$task_id/$scene"
    if [[ -f $run_dir/eval_info.json ]]; then
      echo "== $NAME on $task_id / $scene: already evaluated in $run_dir (move it away to re-run)"
      continue
    fi
    [[ -e $run_dir ]] && { echo "$run_dir exists without eval_info.json; move it away first" >&2; exit 2; }
    echo "== $NAME on $task_id / $scene -> $run_dir"
    lerobot-eval \
      --config_path="$preset" \
      --policy.path="$POLICY_PATH" \
      --eval.n_episodes="$N_EPISODES" \
      --eval.batch_size="$BATCH_SIZE" \
      --eval.use_async_envs=$([[ $BATCH_SIZE -gt 1 ]] && echo true || echo false) \
      --output_dir="$run_dir" \
      "$@"
  done
done

lerobot-focal-report "$OUT" --markdown "$OUT/report.md" --json "$OUT/report.json"
cat "$OUT/report.md"
