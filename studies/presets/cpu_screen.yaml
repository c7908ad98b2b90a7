# The learning-speed screen: the cpu preset's demos and sizes, rows of focal_cvae's parts and candidate
# fixes against ACT with the trainable trunk norm, 4 training seeds each (8-10 for the finalists: pass
# `--seeds`), 2000 steps, every run rolled out in 20 normal episodes at 1000 and 2000 steps and scored on
# the held-out demos at both. Run it in a work dir of its own; its recording is the cpu preset's (the same
# seeds, so the same fingerprint). The rows beyond ACT and focal_cvae are pilot contenders.
base: cpu_one_seed.yaml
contenders_file: ../pilot_contenders.yaml
name: cpu_screen
description: "learning-speed screen: focal_cvae's parts and fixes vs ACT, 4-8 seeds, 2000 steps"
contenders:
  - act_trainable_norm
  - focal_cvae
  - focal_cvae_fixes
  - baseline
  - baseline_act_like
  - baseline_depth
  - focal_cvae_dense
  - focal_cvae_depth_gate
  - focal_cvae_modality_embed
  - focal_cvae_gate_embed
  - focal_cvae_gate_embed_valid_depth
  - focal_cvae_act_like
  - focal_cvae_equal_encoder
  - focal_cvae_saliency_scs
eval_scenes: [normal]
extra_train_scenes: {}
seeds: [1000, 2000, 3000, 4000, 5000, 6000, 7000, 8000, 9000, 10000]
steps: 2000
curve_points: 2
eval_checkpoints: 2
eval_episodes: 20
eval_batch_size: 10
eval_async_envs: false
rollout_curve_steps: []
shifted_heldout_every: null
robustness_severities: []
attention_scenes: [normal]
