# Campaign 1's insertion pilot, no verdict: whether insertion is learnable at the cpu preset's size and
# budget, and what campaign 2 (insertion, Tables 2-3 and 5-6) would cost. ACT with the trainable trunk
# norm and focal_cvae, one seed each, trained to 12000 steps on 50 insertion demos and rolled out in 20
# normal episodes at 4000, 8000 and 12000 steps (the rollout curves); the primary cell at 12000 is the
# curves' last point, the same rollouts, run once.
base: cpu_one_seed.yaml
name: insertion_pilot
description: "campaign 1's insertion pilot: ACT (trainable norm) and focal_cvae, one seed, to 12000 steps"
tasks: [insertion]
contenders: [act_trainable_norm, focal_cvae]
eval_scenes: [normal]
extra_train_scenes: {}
steps: 12000
curve_points: 12
eval_episodes: 20
rollout_curve_steps: [4000, 8000, 12000]
shifted_heldout_every: null
robustness_severities: []
attention_scenes: [normal]
