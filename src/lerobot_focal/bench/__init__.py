"""`lerobot-focal-bench`: Focal-CVAE against LeRobot's ACT on the same demonstrations (paper Tables 2-7,
Fig. 5), through LeRobot's own `lerobot-train` and `lerobot-eval`."""
