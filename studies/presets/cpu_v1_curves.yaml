# Protocol v1's rollout curve (docs/benchmarks/cpu_v1/): LeRobot ACT's curve to 12000 steps beside
# focal_cvae's up to the 8000-step budget, the rest as the cpu preset. It rebuilds that report's pooled
# curves (studies/pooled_rollout_curves.py); it is not a campaign to run.
base: cpu
name: cpu_v1_curves
description: protocol v1's rollout curve, to rebuild its committed pooled curves
steps: 8000
rollout_curve_contender: act
rollout_curve_steps: [2000, 4000, 6000, 8000, 10000, 12000]
