# The cpu preset's size with one training seed, every run rolled out at its budget checkpoint alone, and no
# reference row and no pre-registered comparison: the base of the studies of this folder, which are not
# campaigns.
base: cpu
name: cpu_one_seed
description: the cpu preset with one training seed and no pre-registered comparison
convergence_steps: null
seeds: [1000]
eval_checkpoints: 1
reference_contenders: []
comparisons: []
