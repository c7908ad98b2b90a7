#!/usr/bin/env bash
# Record scripted RGB-D ALOHA demonstrations, then train on them with LeRobot.
#
# 1. 50 transfer-cube episodes, top camera, RGB + depth at 120x160, two recording processes.
#    Killed at any moment, the same command continues after the last complete episode.
# 2. focal_cvae trains on the RGB-D dataset as it is.
# 3. LeRobot's ACT cannot read the 1-channel depth stream: train it on an RGB-only copy made with
#    LeRobot's own dataset tool (the recording is left untouched).
#
# Usage: examples/record_sim.sh [DATA_DIR]   (default: data)
set -euo pipefail

DATA_DIR="${1:-data}"
TASK=transfer_cube
SCENE=normal
NAME="aloha_${TASK}_${SCENE}"
ROOT="${DATA_DIR}/${NAME}"

lerobot-focal-record-sim --task "${TASK}" --scene "${SCENE}" --num-episodes 50 \
    --cameras top --height 120 --width 160 --root "${ROOT}" --num-workers 2 --seed 0
# To publish it as well: add --repo-id USER/NAME --push-to-hub (uses LeRobotDataset.push_to_hub).

lerobot-train --dataset.repo_id="local/${NAME}" --dataset.root="${ROOT}" \
    --policy.type=focal_cvae --policy.push_to_hub=false --policy.device=cpu \
    --output_dir="outputs/train/focal_cvae_${NAME}" --steps=5000 --batch_size=8 --wandb.enable=false

lerobot-edit-dataset --repo_id="local/${NAME}" --root="${ROOT}" \
    --new_repo_id="local/${NAME}_rgb" --new_root="${ROOT}_rgb" \
    --operation.type=remove_feature --operation.feature_names="['observation.images.top_depth']"

lerobot-train --dataset.repo_id="local/${NAME}_rgb" --dataset.root="${ROOT}_rgb" \
    --policy.type=act --policy.pretrained_backbone_weights=null --policy.push_to_hub=false \
    --policy.device=cpu --output_dir="outputs/train/act_${NAME}_rgb" --steps=5000 --batch_size=8 \
    --wandb.enable=false
