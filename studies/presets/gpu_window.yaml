# One GPU window of 15 minutes of device time in all (one H100 or H200, 16 CPU cores, start-up included),
# run by dev/gpu_window/gpu_window.sh in calls of at most 8 minutes: data on the cores, both contenders
# trained side by side on the one GPU, then 50 evaluation episodes per scene in async envs. The cpu
# preset's demos, image size and model, so its rows compare with the cpu preset's; only the batch, the
# steps and the evaluation grow. The rates its plan assumes, and their basis, are in
# dev/gpu_window/gpu_window_rates.toml.
base: cpu_one_seed.yaml
name: gpu_window
description: ACT vs focal_cvae at the cpu preset's sizes in one 15-minute window of one GPU and 16 cores
contenders: [act, focal_cvae]
eval_scenes: [normal, background_color]
extra_train_scenes: {}
# Sized by the window's plan (gpu_window.sh --dry-run) to fit its 15 minutes; a multiple of curve_points,
# so checkpoints fall every 400 steps.
steps: 2400
curve_points: 6
batch_size: 32
num_workers: 6
device: cuda
record_workers: 14
eval_episodes: 50
# 5 rounds of 10 worker processes per scene and contender, both contenders side by side on the 16 cores.
eval_batch_size: 10
eval_async_envs: true
rollout_curve_steps: []
# No held-out recording of the other scenes: its recording and scoring do not fit the window.
shifted_heldout_every: null
