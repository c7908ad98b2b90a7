# The ablation rows of Tables 5-6 on CPU: the cpu preset's budget, RGB ablations included.
base: cpu_one_seed.yaml
name: cpu_ablation
description: the ablation rows of Tables 5-6 at the cpu preset's budget, one seed
contenders: [baseline, baseline_mfa, baseline_sat, baseline_depth, focal_cvae]
eval_scenes: [normal, background_color]
extra_train_scenes:
  baseline: [background_color]
  baseline_mfa: [background_color]
  baseline_sat: [background_color]
  baseline_depth: [background_color]
  focal_cvae: [background_color]
rollout_curve_steps: []
