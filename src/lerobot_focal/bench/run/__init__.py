"""The benchmark's run side: what produces a work dir (recordings, dataset views, trainings, evaluations,
held-out scoring, cost and attention measurements), staged by `run.scheduler`."""
