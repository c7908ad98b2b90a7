"""The report's second stage: the collected results analysed (`analysis.analyse` -> `Analysis`): rates
and Wilson intervals (`rates`), per-run Fisher tests (`per_run`), protocol v2 over training seeds
(`protocol`), rollout and held-out curves (`curves`). Only computes: reads no file, formats nothing."""
