"""The `aloha_rgbd` env plugin: gym-aloha's bimanual tasks with RGB-D cameras and perception-deficiency scenes.

Importing this package imports nothing and changes no environment variable; the modules that load MuJoCo
choose EGL on a headless machine first (`headless_gl`).
"""
