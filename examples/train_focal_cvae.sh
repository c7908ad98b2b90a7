#!/usr/bin/env bash
# Train Focal-CVAE on scripted RGB-D demonstrations with LeRobot's own training script, then evaluate it.
#
#   examples/train_focal_cvae.sh                 # CPU preset: 120x160, records 50 demos first if needed
#   PRESET=paper examples/train_focal_cvae.sh    # paper scale (480x640, chunk 100), for a GPU
set -euo pipefail
cd "$(dirname "$0")/.."
PRESET=${PRESET:-cpu}
SIZE=$([[ $PRESET == paper ]] && echo 480x640 || echo 120x160)
H=${SIZE%x*}; W=${SIZE#*x}
DATA=data/aloha_transfer_cube_normal_${SIZE}

# 1. Demonstrations (resumable; a LeRobotDataset v3 with RGB video and a native depth stream).
lerobot-focal-record-sim --task transfer_cube --scene normal --num-episodes 50 \
  --cameras top --height "$H" --width "$W" --root "$DATA" --num-workers 2

# 2. lerobot-train with the plugin's policy type and a preset (any --policy.<field> overrides it).
lerobot-train --config_path="configs/policy/focal_cvae_${PRESET}.yaml" \
  --dataset.repo_id="local/$(basename "$DATA")" --dataset.root="$DATA" \
  --output_dir="outputs/train/focal_cvae_${PRESET}" --wandb.enable=false
#   Add --policy.push_to_hub=true --policy.repo_id=<user>/focal_cvae_transfer_cube to upload the
#   checkpoint (config.json, model.safetensors, processors, a model card naming focal_cvae) to the Hub.

# 3. lerobot-eval on the RGB-D env in a perception-deficiency scene.
lerobot-eval --policy.path="outputs/train/focal_cvae_${PRESET}/checkpoints/last/pretrained_model" \
  --config_path="configs/env/transfer_cube_${SIZE}_background_color.yaml" \
  --eval.n_episodes=20 --eval.batch_size=1 --output_dir="outputs/eval/focal_cvae_${PRESET}_background_color"
