"""Fig. 5's episodes: a successful and a failed one per scene, the first of each among the seeds."""

from types import SimpleNamespace

from lerobot_focal.bench.report.render.plots import plot_attention
from lerobot_focal.bench.report.render.tables import attention_table
from lerobot_focal.bench.run import measure


def test_the_pair_is_the_first_success_and_the_first_failure(monkeypatch, tmp_path):
    rewards = {100000: 1.0, 100001: 2.0, 100002: 4.0, 100003: 4.0, 100004: 0.0}
    tried = []

    def episode(checkpoint, env_config, seed):
        tried.append(seed)
        return {
            "scene": env_config.scene,
            "depth_share": [0.4, 0.5],
            "max_reward": rewards[seed],
            "seed": seed,
        }

    monkeypatch.setattr(measure, "attention_episode", episode)
    config = SimpleNamespace(scene="normal", task="AlohaTransferCube-v0")
    pair = measure.attention_pair(tmp_path, config, range(100000, 100005))
    assert [(e["outcome"], e["seed"]) for e in pair] == [("success", 100002), ("failure", 100000)]
    assert tried == [100000, 100001, 100002]  # stops once both are found
    # Every seed fails: the failure alone (the first), after trying them all.
    rewards.update({100002: 2.0, 100003: 1.0})
    tried.clear()
    alone = measure.attention_pair(tmp_path, config, range(100000, 100005))
    assert [(e["outcome"], e["seed"]) for e in alone] == [("failure", 100000)] and len(tried) == 5
    table = attention_table([*pair, {**alone[0], "scene": "background_color"}])
    assert (
        "| normal | success (100002) | 45.0% |" in table
        and "| background_color | failure (100000) |" in table
    )
    plot_attention([*pair, {**alone[0], "scene": "background_color"}], tmp_path / "a.png")
    assert (tmp_path / "a.png").stat().st_size > 0
