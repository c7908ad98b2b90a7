# aloha_rgbd preset: AlohaInsertion-v0, scene camouflage, top camera RGB-D at 480x640.
# lerobot-eval --config_path=configs/env/insertion_480x640_camouflage.yaml --policy.path=<checkpoint>   (any --env.<field>=... overrides)
env:
  type: aloha_rgbd
  task: AlohaInsertion-v0
  scene: camouflage
  cameras: [top]
  observation_height: 480
  observation_width: 640
  episode_length: 400
  depth_min_m: 0.1
  depth_max_m: 3.0
