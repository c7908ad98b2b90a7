# Campaign 2, part 1: the paper's insertion rows (Tables 2, 3, 5, 6) under the seed-level test. The budget
# is the insertion pilot's by campaign 1's rule (8000 steps); 20 seeds per contender and training scene is
# what the power simulation asks for to resolve 15 points at p 0.05 with 2 checkpoints x 10 episodes per
# seed (`--plan` prints it for Holm's strictest step). Its focal_cvae is the default the learning-speed
# screen settles: start the trainings once that has landed.
base: cpu
name: insertion
description: "campaign 2, part 1: insertion, Tables 2, 3, 5, 6 at 8000 steps, 20 seeds per contender and scene"
tasks: [insertion]
contenders: [focal_cvae, act_trainable_norm, act_depth_trainable_norm, focal_cvae_paper]
reference_contenders: [focal_cvae_paper]
extra_train_scenes:
  focal_cvae: [background_color]
  act_trainable_norm: [background_color]
  act_depth_trainable_norm: [background_color]
seeds: [1000, 2000, 3000, 4000, 5000, 6000, 7000, 8000, 9000, 10000,
        11000, 12000, 13000, 14000, 15000, 16000, 17000, 18000, 19000, 20000]
steps: 8000
convergence_steps: null
eval_batch_size: 10
eval_async_envs: false
rollout_curve_steps: []
shifted_heldout_every: null
# The paper's rows, each settled on the final phase, in the normal and the background_color cell.
comparisons:
  - {row: "Table 2, insertion", policy: focal_cvae, rival: act_trainable_norm, paper: [58, 32]}
  - {row: "Table 3, insertion", policy: focal_cvae, rival: act_trainable_norm,
     train_scene: background_color, scene: background_color, paper: [40, 12]}
  - {row: "Table 5, insertion, + depth", policy: focal_cvae, rival: act_depth_trainable_norm, paper: [58, 34]}
  - {row: "Table 6, insertion, + depth", policy: focal_cvae, rival: act_depth_trainable_norm,
     train_scene: background_color, scene: background_color, paper: [40, 12]}
