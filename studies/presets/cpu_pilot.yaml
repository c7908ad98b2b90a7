# Choosing focal_cvae's settings cheaply: the cpu preset's data and sizes, 1000 steps, variants side by
# side, judged by the held-out action error (`offline/*` stages) before any rollout. Run it in the cpu
# preset's work dir: the runs share its demonstrations, and `act` / `focal_cvae` trained here are extended
# to the cpu budget by the cpu preset (`lerobot-train --resume`, same save_freq).
base: cpu_one_seed.yaml
contenders_file: ../pilot_contenders.yaml
name: cpu_pilot
description: focal_cvae variants vs ACT at 1000 steps on the cpu preset's data, for the held-out signal
contenders:
  - act
  - focal_cvae
  - focal_cvae_dense
  - focal_cvae_all_sites
  - focal_cvae_mse
  - focal_cvae_depth_full
  - focal_cvae_group_norm
  - focal_cvae_no_norm
  - focal_cvae_dense_vae
  # Our ACT-architecture ablation (no depth, MFA or saliency) against LeRobot's ACT: what of the gap is
  # the shared implementation rather than the paper's parts.
  - baseline
eval_scenes: [normal]
extra_train_scenes: {}
steps: 1000
curve_points: 2
rollout_curve_steps: []
