"""The held-out action error table of results.md: ratios to ACT on the same demos and depth reliance."""

from lerobot_focal.bench.results import offline_table


def _curve(l1: list[float], blanked: list[float | None]) -> dict:
    return {"steps": [500, 1000], "action_l1": l1, "action_l1_depth_blanked": blanked}


def test_offline_table_compares_each_run_with_act_on_the_same_demos():
    table = offline_table(
        {
            "act": _curve([0.2, 0.1], [None, None]),
            "focal_cvae": _curve([0.3, 0.12], [0.5, 0.36]),
            "act@background_color": _curve([0.4, 0.2], [None, None]),
            "focal_cvae@background_color": _curve([0.3, 0.15], [0.4, 0.3]),
            "focal_cvae@dim": _curve([0.3, 0.15], [0.4, 0.3]),  # no ACT trained on dim demos
        }
    )
    rows = {line.split(" | ")[0].removeprefix("| "): line for line in table.splitlines()[2:]}
    assert rows["act"].endswith("| 0.200 | 0.100 | - | - (no depth) |")
    assert rows["focal_cvae"].endswith("| 0.300 | 0.120 | 1.20x | 3.00x |")
    assert rows["focal_cvae@background_color"].endswith("| 0.75x | 2.00x |")  # 0.15 / 0.2, 0.3 / 0.15
    assert rows["focal_cvae@dim"].endswith("| - | 2.00x |")
    assert "vs ACT, same demos (last step)" in table.splitlines()[0]
