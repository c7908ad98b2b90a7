"""The budget rule on the rollout curve, its Fisher tests and pooling, and the cell-by-cell Fisher
comparison of results.md."""

import math
from dataclasses import replace

import pytest

from lerobot_focal.bench.presets import SMOKE
from lerobot_focal.bench.report.analyse.curves import (
    choose_budget,
    curve_rates,
    curve_rival,
    curve_tests,
    pool_replicates,
)
from lerobot_focal.bench.report.analyse.per_run import compare_cells, compare_with_rivals, rival_pairings
from lerobot_focal.bench.report.analyse.rates import fisher_p, phase_rate
from lerobot_focal.bench.report.render.tables import rollout_curve_table, run_comparisons_table
from lerobot_focal.constants import TRANSFER_CUBE
from lerobot_focal.envs.phases import phase_names
from tests.bench.curve_preset import CPU  # the curve's settings these tests were written against

CUBE = TRANSFER_CUBE


def _rates(*successes: int, episodes: int = 20) -> dict:
    return {name: vars(phase_rate(k, episodes)) for name, k in zip(phase_names(CUBE), successes, strict=True)}


def _counts(*successes: int, episodes: int = 20) -> dict:
    return {
        name: {"successes": k, "episodes": episodes}
        for name, k in zip(phase_names(CUBE), successes, strict=True)
    }


def _fisher_two_sided(a: int, n1: int, b: int, n2: int) -> float:
    """Reference: sum of the hypergeometric probabilities no larger than the observed table's."""
    total, successes = n1 + n2, a + b

    def prob(k: int) -> float:
        return math.comb(n1, k) * math.comb(n2, successes - k) / math.comb(total, successes)

    observed = prob(a)
    ks = range(max(0, successes - n2), min(n1, successes) + 1)
    return sum(prob(k) for k in ks if prob(k) <= observed * (1 + 1e-7))


@pytest.mark.parametrize("a,b", [(15, 5), (3, 0), (10, 10), (0, 6)])
def test_fisher_p_matches_the_hypergeometric_sum(a, b):
    p = fisher_p(vars(phase_rate(a, 20)), vars(phase_rate(b, 30)))
    assert p == pytest.approx(_fisher_two_sided(a, 20, b, 30), rel=1e-9)


def test_budget_is_the_first_step_reaching_the_target_else_the_best():
    points = [
        {"step": 2000, "rates": _rates(8, 2, 1)},
        {"step": 4000, "rates": _rates(15, 9, 10)},  # 10 of 20 = 50%: reaches it
        {"step": 6000, "rates": _rates(18, 14, 14)},
    ]
    assert choose_budget(points, CUBE, 0.5)["step"] == 4000
    assert choose_budget(points, CUBE, 0.5)["reached"] is True
    # 70% is reached only at 6000; 80% never: the best step, the earlier of equals.
    assert choose_budget(points, CUBE, 0.7)["step"] == 6000
    points.append({"step": 8000, "rates": _rates(18, 14, 14)})
    best = choose_budget(points, CUBE, 0.8)
    assert (best["step"], best["reached"], best["rate"]["successes"]) == (6000, False, 14)
    with pytest.raises(ValueError, match="No rollout-curve point"):
        choose_budget([], CUBE, 0.5)


def test_curve_steps_are_checkpoint_steps_and_the_curve_run_trains_to_the_last():
    assert all(step % (CPU.steps // CPU.curve_points) == 0 for step in CPU.rollout_curve_steps)
    with pytest.raises(ValueError, match="multiples of steps // curve_points = 500"):
        replace(CPU, rollout_curve_steps=(2000, 2250))
    with pytest.raises(ValueError, match="positive multiples"):
        replace(SMOKE, rollout_curve_steps=(0, 2))
    runs = {r.label: r for r in CPU.runs()}
    # ACT on normal demos trains on to the curve's last step; every other run stops at the budget.
    assert CPU.train_steps(runs["act"]) == max(CPU.rollout_curve_steps) > CPU.steps
    assert {CPU.train_steps(runs[label]) for label in runs if label != "act"} == {CPU.steps}
    no_curve = replace(CPU, rollout_curve_steps=())  # e.g. the gpu presets: ACT stops at the budget too
    assert no_curve.train_steps(runs["act"]) == CPU.steps


def test_a_compared_contender_is_rolled_out_at_the_curve_steps_up_to_the_budget():
    runs = {r.label: r for r in CPU.runs()}
    assert CPU.curve_steps(runs["act"]) == (2000, 4000, 6000, 8000, 10_000, 12_000)
    assert CPU.curve_steps(runs["focal_cvae"]) == (2000, 4000, 6000, 8000)  # it stops at the budget
    assert CPU.train_steps(runs["focal_cvae"]) == CPU.steps
    assert CPU.curve_steps(runs["focal_cvae@background_color"]) == ()  # the curve is of normal demos
    assert CPU.curve_steps(runs["act_depth"]) == ()
    assert replace(CPU, rollout_curve_compared=()).curve_steps(runs["focal_cvae"]) == ()
    # The curves are drawn from the first seed: the other seeds of both curve policies train to the
    # budget and are rolled out there only.
    two_seeds = replace(CPU, seeds=(1000, 2000))
    seeds = {r.label: r for r in two_seeds.runs(contenders=("act", "focal_cvae"))}
    assert two_seeds.curve_steps(seeds["act"]) == CPU.rollout_curve_steps
    assert two_seeds.curve_steps(seeds["focal_cvae"]) == (2000, 4000, 6000, 8000)
    for label in ("act~seed2000", "focal_cvae~seed2000"):
        assert two_seeds.curve_steps(seeds[label]) == () and two_seeds.train_steps(seeds[label]) == CPU.steps


def test_focal_cvae_is_compared_with_rivals_trained_on_the_same_demos():
    def row(policy, scene, *successes):
        return {
            "policy": policy,
            "scene": scene,
            "tasks": {CUBE: _rates(*successes), "AlohaInsertion-v0": None},
        }

    rows = [
        row("act", "normal", 10, 4, 2),
        row("act", "dim", 6, 1, 0),
        row("act_depth", "normal", 12, 6, 3),
        row("focal_cvae", "normal", 18, 14, 12),
        row("focal_cvae", "dim", 7, 2, 1),
        row("act@background_color", "background_color", 9, 3, 1),
        row("focal_cvae@background_color", "background_color", 10, 4, 2),
        row("focal_cvae@dim", "dim", 1, 1, 1),  # no ACT trained on dim demos: no cell
    ]
    cells = compare_cells(rows, "focal_cvae", ("act", "act_depth"))
    keys = [(c["contender"], c["rival"], c["scene"]) for c in cells]
    assert keys == [
        ("focal_cvae", "act", "normal"),
        ("focal_cvae", "act_depth", "normal"),
        ("focal_cvae", "act", "dim"),
        ("focal_cvae@background_color", "act@background_color", "background_color"),
    ]
    normal = cells[0]["phases"]
    assert normal["transferred"]["p"] == pytest.approx(_fisher_two_sided(12, 20, 2, 20), rel=1e-9)
    assert (normal["transferred"]["contender"], normal["transferred"]["rival"]) == (60.0, 10.0)

    table = run_comparisons_table(cells).splitlines()
    assert table[2].endswith(
        "| 20 / 20 | touched: focal_cvae better; lifted: focal_cvae better; transferred: focal_cvae better |"
    )
    assert table[4].endswith("| no phase differs (data cannot tell) |")  # dim: 1 vs 0 of 20
    assert "transferred 60 vs 10 (p=0.0022)" in table[2] and "(p=1)" in table[4]
    tiny = {**cells[0], "phases": {"transferred": {**normal["transferred"], "p": 7.8e-13}}}
    assert "transferred 60 vs 10 (p<0.001)" in run_comparisons_table([tiny])  # not "p=0.00"

    # Every contender is compared with the rivals it names: the colour-jitter run with the ACT trained
    # with the same augmentation, then plain ACT; the plain rows as before.
    rows += [row("act_color_jitter", "dim", 8, 2, 1), row("focal_cvae_color_jitter", "dim", 15, 12, 9)]
    # The equal-trunk rivals first, then LeRobot's ACT and ACT + depth as shipped (absent here: no cells).
    assert rival_pairings()["focal_cvae"] == (
        "act_trainable_norm",
        "act_depth_trainable_norm",
        "act",
        "act_depth",
    )
    keys = [(c["contender"], c["rival"], c["scene"]) for c in compare_with_rivals(rows)]
    assert keys[:4] == [(c["contender"], c["rival"], c["scene"]) for c in cells]
    assert keys[4:] == [
        ("focal_cvae_color_jitter", "act_color_jitter", "dim"),
        ("focal_cvae_color_jitter", "act", "dim"),
    ]
    jitter = run_comparisons_table(compare_with_rivals(rows)[4:]).splitlines()
    assert jitter[2].endswith("transferred: focal_cvae_color_jitter better |")  # 9 vs 1 of 20


def test_a_compared_curve_gives_fisher_p_against_the_curve_contender_at_each_step():
    act = {CUBE: [{"step": 2000, "rates": _rates(5, 3, 2)}, {"step": 4000, "rates": _rates(4, 0, 0)}]}
    focal = {
        CUBE: [
            {"step": 2000, "rates": _rates(5, 3, 2)},
            {"step": 4000, "rates": _rates(20, 18, 17)},
            {"step": 6000, "rates": _rates(20, 18, 18)},  # no ACT point at this step
        ]
    }
    tests = curve_tests(focal, act)
    header, rule, *rows = rollout_curve_table(focal, CPU, tests=tests).strip().splitlines()
    assert header.endswith("| n | Fisher p vs act (touched / lifted / transferred) |")
    assert rule.count("---") == 1 + 3 + 1 + 1
    assert rows[0].endswith("| 20 | 1 / 1 / 1 |")  # identical counts
    expected = " / ".join(f"{_fisher_two_sided(a, 20, b, 20):.2g}" for a, b in ((20, 4), (18, 0), (17, 0)))
    assert rows[1].endswith(f"| 20 | {expected} |") and rows[2].endswith("| 20 | - |")
    assert "smallest step" not in rollout_curve_table(focal, CPU)  # the budget line is the contender's
    target = {CUBE: choose_budget(act[CUBE], CUBE, CPU.rollout_curve_target)}
    assert "no step up to 4000 reaches 50% transferred; the best is **2000** (10%)" in rollout_curve_table(
        act, CPU, target_step=target
    )


def test_curves_of_other_seeds_are_tested_against_the_same_seed_rival_and_pooled_over_seeds():
    def curve(*points):
        return {CUBE: [{"step": step, "counts": _counts(*successes)} for step, successes in points]}

    curves = {
        "act": curve((2000, (5, 3, 2)), (4000, (4, 0, 0))),
        "focal_cvae": curve((2000, (14, 14, 10)), (4000, (18, 18, 17))),
        "act~seed2000": curve((2000, (6, 2, 1)), (4000, (9, 5, 3))),
        "focal_cvae~seed2000": curve((2000, (12, 9, 7))),  # its 4000 checkpoint not rolled out yet
        "act@background_color": curve((2000, (1, 1, 1))),  # other demos: no seed of `act`
    }
    assert curve_rival("focal_cvae~seed2000", curves, CPU) == "act~seed2000"
    assert curve_rival("focal_cvae~seed2000", {"act": curves["act"]}, CPU) == "act"  # no second-seed ACT yet
    assert curve_rival("focal_cvae", curves, CPU) == "act"
    assert curve_rival("act~seed2000", curves, CPU) == "act"  # seed against seed: the spread of one policy

    pooled = curve_rates(pool_replicates(curves))
    assert set(pooled) == {"act", "focal_cvae"}
    assert [p["step"] for p in pooled["act"][CUBE]] == [2000, 4000]
    assert [p["step"] for p in pooled["focal_cvae"][CUBE]] == [2000]  # only where every seed has a point
    rate = pooled["focal_cvae"][CUBE][0]["rates"]["transferred"]
    assert (rate["successes"], rate["episodes"], pooled["focal_cvae"][CUBE][0]["seeds"]) == (17, 40, 2)
    assert rate["percent"] == pytest.approx(42.5)
    assert pool_replicates({"act": curves["act"], "focal_cvae": curves["focal_cvae"]}) == {}

    tests = curve_tests(pooled["focal_cvae"], pooled["act"])
    table = rollout_curve_table(pooled["focal_cvae"], CPU, tests=tests, against_label="act, pooled")
    header, _, row = table.strip().splitlines()
    assert header.endswith("| n | Fisher p vs act, pooled (touched / lifted / transferred) |")
    expected = " / ".join(
        f"{_fisher_two_sided(a, 40, b, 40):.2g}"
        for a, b in ((14 + 12, 5 + 6), (14 + 9, 3 + 2), (10 + 7, 2 + 1))
    )
    assert row == f"| 2000 | {' | '.join(row.split(' | ')[1:4])} | 40 | {expected} |"
