"""The held-out action error tables of results.md: ratios to ACT on the same demos, depth reliance and
runs pooled over training seeds; the rollout-curve section."""

import json
from pathlib import Path

import pytest

from lerobot_focal.bench.report.analyse.curves import analyse_rollout_curves, pooled_seeds
from lerobot_focal.bench.report.analyse.rates import phase_rate
from lerobot_focal.bench.report.collect.collected import report_curves
from lerobot_focal.bench.report.collect.included import report_curves_of
from lerobot_focal.bench.report.render.markdown import rollout_curve_section
from lerobot_focal.bench.report.render.tables import offline_table, seed_table, shift_table
from lerobot_focal.constants import TRANSFER_CUBE
from lerobot_focal.envs.phases import phase_names
from lerobot_focal.errors import UserError
from tests.bench.curve_preset import CPU  # the curve's settings these tests were written against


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
    assert rows["act"].endswith("| 0.200 | 0.100 | - | - (no depth) | - (not scored) |")
    assert rows["focal_cvae"].endswith("| 0.300 | 0.120 | 1.20x | 3.00x | - (not scored) |")
    assert rows["focal_cvae@background_color"].endswith("| 0.75x | 2.00x | - (not scored) |")  # 0.15 / 0.2
    assert rows["focal_cvae@dim"].endswith("| - | 2.00x | - (not scored) |")
    assert "vs ACT, same demos (last step)" in table.splitlines()[0]


def test_offline_table_gives_the_rgb_reliance_at_the_last_step():
    camera_blind = {**_curve([0.2, 0.1], [None, None]), "action_l1_rgb_blanked": [0.4, 0.104]}
    table = offline_table({"act": _curve([0.2, 0.1], [None, None]), "act_color_jitter": camera_blind})
    header, rule, *lines = table.splitlines()
    assert (
        header.endswith("| RGB blanked / normal (last step) |") and rule.count("---") == 1 + 2 + 3
    )  # run, two steps, three ratios
    rows = {line.split(" | ")[0].removeprefix("| "): line for line in lines}
    assert rows["act_color_jitter"].endswith("| 1.00x | - (no depth) | 1.04x |")  # 0.104 / 0.1


def test_training_seeds_are_pooled_and_compared_with_act_over_every_pairing():
    curves = {
        "act": _curve([0.2, 0.1], [None, None]),
        "act~seed2000": _curve([0.3, 0.14], [None, None]),
        "focal_cvae": _curve([0.3, 0.12], [0.5, 0.36]),
        "focal_cvae~seed2000": {"steps": [500], "action_l1": [0.25], "action_l1_depth_blanked": [0.5]},
        "focal_cvae_dense": _curve([0.3, 0.12], [0.5, 0.36]),  # one seed: not pooled
        "focal_cvae@background_color~seed2000": _curve([0.4, 0.2], [0.5, 0.3]),  # other demos: not pooled
    }
    pooled = pooled_seeds(curves)
    assert set(pooled) == {"act", "focal_cvae"}
    assert pooled["act"]["runs"] == ["act", "act~seed2000"]
    assert pooled["act"]["steps"] == [500, 1000]
    assert pooled["act"]["mean"] == pytest.approx([0.25, 0.12])
    assert pooled["act"]["min"] == [0.2, 0.1] and pooled["act"]["max"] == [0.3, 0.14]
    assert pooled["focal_cvae"]["steps"] == [500]  # only the steps every replicate has scored
    rows = {line.split(" | ")[0].removeprefix("| "): line for line in seed_table(pooled).splitlines()[2:]}
    assert rows["act (2)"] == "| act (2) | 0.250 [0.200, 0.300] | 0.120 [0.100, 0.140] |"
    # 0.275 / 0.25; pairings 0.3/0.2, 0.3/0.3, 0.25/0.2, 0.25/0.3.
    assert rows["focal_cvae / act"] == "| focal_cvae / act | 1.10x [0.83, 1.50] | - |"
    assert seed_table(pooled_seeds({"act": curves["act"], "focal_cvae": curves["focal_cvae"]})) == ""


def test_shift_table_gives_each_scene_and_its_ratio_to_the_training_scene():
    curves = {"act": _curve([0.2, 0.1], [None, None]), "focal_cvae": _curve([0.3, 0.12], [0.5, 0.36])}
    shifted = {
        "act": {
            "dim": {"steps": [1000], "action_l1": [0.2], "action_l1_depth_blanked": [None]},
            "background_color": {"steps": [1000], "action_l1": [0.3], "action_l1_depth_blanked": [None]},
        },
        "focal_cvae": {"dim": {"steps": [1000], "action_l1": [0.132], "action_l1_depth_blanked": [0.4]}},
    }
    lines = shift_table(curves, shifted).splitlines()
    assert lines[0] == "| run | step | training scene | dim | background_color |"  # SCENES' order
    assert lines[2] == "| act | 1000 | 0.100 | 0.200 (2.00x) | 0.300 (3.00x) |"
    assert lines[3] == "| focal_cvae | 1000 | 0.120 | 0.132 (1.10x) | - |"
    assert shift_table(curves, {}) == ""


def _rollout_curve(*points: tuple[int, tuple[int, ...]]) -> dict:
    return {
        TRANSFER_CUBE: [
            {
                "step": step,
                "rates": {
                    n: vars(phase_rate(k, 20)) for n, k in zip(phase_names(TRANSFER_CUBE), ks, strict=True)
                },
            }
            for step, ks in points
        ]
    }


def test_the_rollout_curve_section_tests_each_seed_against_its_rival_and_pools_the_seeds(tmp_path):
    curves = {
        "act": _rollout_curve((2000, (5, 4, 2)), (4000, (4, 0, 0))),
        "focal_cvae": _rollout_curve((2000, (14, 14, 10)), (4000, (18, 18, 17))),
        "act~seed2000": _rollout_curve((2000, (6, 2, 1)), (4000, (9, 5, 3))),
        "focal_cvae~seed2000": _rollout_curve((2000, (12, 9, 7)), (4000, (16, 15, 12))),
    }
    counts = report_curves_of({"rollout_curve_contender": "act", "rollout_curve_compared": curves})
    md = "\n".join(rollout_curve_section(analyse_rollout_curves(counts, CPU), CPU, tmp_path))
    assert "`act~seed2000` (ACT, training seed 2000) trained on the same demos" in md
    assert "Fisher p against `act~seed2000`:" in md  # the second-seed focal_cvae against the second-seed ACT
    assert "| n | Fisher p vs act~seed2000 (touched / lifted / transferred) |" in md
    assert "`focal_cvae` pooled over its 2 training seeds" in md and "against `act` pooled likewise" in md
    assert "| n | Fisher p vs act, pooled (touched / lifted / transferred) |" in md
    # 34, 33 and 29 of 40 pooled (18 + 16, 18 + 15, 17 + 12), with 95% Wilson intervals.
    assert "| 4000 | 85.0 [70.9, 92.9] | 82.5 [68.1, 91.3] | 72.5 [57.2, 83.9] | 40 |" in md
    assert (tmp_path / "rollout_curve.png").stat().st_size > 0
    assert md.count("smallest step") == 1  # the budget is ACT's (seed 1000) only

    # Only the second-seed pair (e.g. a rebuilt work dir): each is still tested against the other.
    seeds_only = {k: v for k, v in counts.items() if k.endswith("~seed2000")}
    md = "\n".join(rollout_curve_section(analyse_rollout_curves(seeds_only, CPU), CPU, tmp_path / "seeds"))
    assert "_No rollout-curve point finished._" in md and "(`act` has no curve here)" in md
    assert "Fisher p vs act~seed2000" in md and "pooled" not in md


def test_curves_of_two_reports_are_merged_but_never_replaced(tmp_path):
    first, second = tmp_path / "first.json", tmp_path / "second.json"
    act, focal = _rollout_curve((2000, (5, 4, 2))), _rollout_curve((2000, (14, 14, 10)))
    seed2 = _rollout_curve((2000, (6, 2, 1)))
    first.write_text(
        json.dumps({"preset": "cpu", "rollout_curve": act, "rollout_curve_compared": {"focal_cvae": focal}})
    )
    # A rebuilt work dir with only the second-seed pair: no curve of ACT's first seed.
    second.write_text(
        json.dumps({"preset": "cpu", "rollout_curve": {}, "rollout_curve_compared": {"act~seed2000": seed2}})
    )
    merged = {"rollout_curve_compared": {"act": act, "focal_cvae": focal, "act~seed2000": seed2}}
    assert report_curves([first, second]) == report_curves_of(merged)
    with pytest.raises(UserError, match="'act' has a rollout curve in both .*first.json and .*first.json"):
        report_curves([first, first])


def test_a_report_is_never_replaced_by_one_from_an_emptier_work_dir(tmp_path, capsys):
    """A committed report (its work dir gone) keeps its finished stages: writing it from another work dir
    that lacks them is refused before anything runs, naming them; the producing work dir and
    --overwrite-report still write."""
    from lerobot_focal.cli.bench import main

    def work_dir(name: str, stages: list[str]) -> str:
        work = tmp_path / name
        work.mkdir()
        (work / "status.json").write_text(json.dumps({s: {"status": "done", "seconds": 1.0} for s in stages}))
        return str(work)

    full = work_dir("full", ["record/transfer_cube/normal", "train/act/transfer_cube"])
    rebuilt = work_dir("rebuilt", ["record/transfer_cube/normal"])
    out = tmp_path / "report"

    def bench(work: str, *extra: str) -> None:
        main(["--preset", "cpu", "--report-only", "--work-dir", work, "--output", str(out), *extra])

    bench(full)
    written = (out / "results.json").read_bytes()
    assert set(json.loads(written)["status"]) == {"record/transfer_cube/normal", "train/act/transfer_cube"}
    bench(full)  # the same work dir only adds stages
    capsys.readouterr()
    with pytest.raises(SystemExit) as refused:
        bench(rebuilt)
    assert refused.value.code == 2
    message = capsys.readouterr().err
    assert "1 finished stage(s) that this work dir has not finished (train/act/transfer_cube)" in message
    assert "--overwrite-report" in message and "--output" in message
    assert (out / "results.json").read_bytes() == written
    bench(rebuilt, "--overwrite-report")
    assert set(json.loads((out / "results.json").read_text())["status"]) == {"record/transfer_cube/normal"}


def test_a_report_from_a_lost_work_dir_is_continued_from_a_new_one(tmp_path, capsys):
    """`--include-report`: a new work dir's stages join a committed report's in one results.json; the
    report's finished stages count as finished (not pending), its rows, curves and costs fill in what the
    new work dir lacks and are marked with where they come from; the new work dir's own results win."""
    from lerobot_focal.cli.bench import main
    from tests.scripts.test_report import write_eval_info

    def work_dir(name: str, runs: dict[str, list[float]], l1: dict[str, float], cost: dict) -> Path:
        work = tmp_path / name
        for label, rewards in runs.items():
            write_eval_info(work / "eval" / label / "AlohaTransferCube-v0" / "normal", rewards)
        stages = ["record/transfer_cube/normal"]
        stages += [
            f"{k}/{label}/transfer_cube{s}" for label in runs for k, s in (("train", ""), ("eval", "/normal"))
        ]
        (work / "status.json").write_text(
            json.dumps({s: {"status": "done", "seconds": 60.0} for s in stages})
        )
        curves = {label: _curve([v, v / 2], [None, None]) for label, v in l1.items()}
        (work / "offline.json").write_text(json.dumps({"transfer_cube": curves}))
        (work / "measurements.json").write_text(json.dumps({"cost": cost}))
        return work

    cost = {"params_m": 15.0, "gflops": 1.5, "latency_ms": 30.0, "train_step_s": 0.5}
    lost = work_dir("lost", {"act": [4, 4, 4, 0]}, {"act": 0.2, "focal_cvae": 0.3}, {"act": cost})
    new = work_dir("new", {"act_depth": [4, 0, 0, 0]}, {"act_depth": 0.25, "focal_cvae": 0.1}, {})
    # The lost work dir also held an older training of act_depth, which the new one trains again.
    write_eval_info(lost / "eval" / "act_depth" / "AlohaTransferCube-v0" / "dim", [4, 4, 4, 4])
    committed = tmp_path / "committed"

    def bench(work: Path, *extra: str) -> int:
        args = ["--preset", "cpu", "--report-only", "--work-dir", str(work), "--output", str(committed)]
        return main([*args, *extra])

    bench(lost)
    capsys.readouterr()
    with pytest.raises(SystemExit):  # without it, the committed report would lose the lost work dir's stages
        bench(new)
    assert bench(new, "--include-report", str(committed)) == 0
    results = json.loads((committed / "results.json").read_text())
    report_json = str(committed / "results.json")
    assert results["included_reports"] == [report_json]
    assert results["status"]["train/act/transfer_cube"]["from"] == report_json
    assert "from" not in results["status"]["train/act_depth/transfer_cube"]
    assert not {"train/act/transfer_cube", "train/act_depth/transfer_cube"} & set(results["pending"])
    assert "train/focal_cvae/transfer_cube" in results["pending"]
    rates = {r["policy"]: r["tasks"]["AlohaTransferCube-v0"]["transferred"] for r in results["phase_success"]}
    # act_depth's rows are the new work dir's only: none of the older training's (its dim row) mixes in.
    assert [(r["policy"], r["scene"]) for r in results["phase_success"]] == [
        ("act", "normal"),
        ("act_depth", "normal"),
    ]
    assert {p: (r["successes"], r["episodes"]) for p, r in rates.items()} == {
        "act": (3, 4),
        "act_depth": (1, 4),
    }
    offline = results["offline"][TRANSFER_CUBE]
    assert offline["act"]["action_l1"] == [0.2, 0.1] and offline["act_depth"]["action_l1"] == [0.25, 0.125]
    assert offline["focal_cvae"]["action_l1"] == [0.1, 0.05]  # the new work dir's curve, not the report's
    assert results["measurements"]["cost"]["act"] == {**cost, "measured_in": report_json}
    markdown = (committed / "results.md").read_text()
    assert f"- 2 finished stage(s) taken from `{report_json}`" in markdown
    assert f"act in `{report_json}`" in markdown
    # Including it again adds nothing twice: the marks keep the first report's path.
    assert bench(new, "--include-report", str(committed)) == 0
    assert json.loads((committed / "results.json").read_text())["phase_success"] == results["phase_success"]

    smoke = tmp_path / "smoke.json"
    smoke.write_text(json.dumps({"preset": "smoke", "status": {}}))
    with pytest.raises(SystemExit) as refused:
        bench(new, "--include-report", str(smoke))
    assert refused.value.code == 2
    assert "is a report of preset 'smoke'; expected one of 'cpu'" in capsys.readouterr().err


def _update_500_times(who: str, path: Path) -> None:
    """A child's loop of test_two_processes_...: 500 locked read-modify-writes, started with the other's."""
    import time

    from lerobot_focal.bench.run.scheduler import update_json

    (path.parent / f"ready-{who}").touch()
    while not (path.parent / "go").exists():
        time.sleep(0.001)
    for i in range(500):
        update_json(path, lambda d, i=i: d.setdefault("runs", {}).__setitem__(f"{who}-{i}", i))


def test_two_processes_updating_one_results_file_keep_every_entry(tmp_path):
    # The offline, measurement and status files are each written by every bench process that scores;
    # without the lock, a read-modify-write of one process overwrites what the other added in between
    # (unlocked, this loop kept about half of the 1000 entries).
    import multiprocessing
    import time

    target = tmp_path / "offline.json"
    # Forked: the children start at once with this process's imports (a fresh interpreter each would
    # import torch and LeRobot first); they only read and write files.
    context = multiprocessing.get_context("fork")
    procs = [context.Process(target=_update_500_times, args=(who, target)) for who in ("a", "b")]
    for proc in procs:
        proc.start()
    deadline = time.time() + 300
    while not all((tmp_path / f"ready-{who}").exists() for who in ("a", "b")) and time.time() < deadline:
        time.sleep(0.05)
    (tmp_path / "go").touch()  # both write at once
    for proc in procs:
        proc.join(timeout=300)
    assert [proc.exitcode for proc in procs] == [0, 0]
    runs = json.loads(target.read_text())["runs"]
    assert len(runs) == 1000 and runs["a-499"] == 499 and runs["b-0"] == 0
    assert not list(tmp_path.glob("*.tmp"))  # every temporary file was renamed into place


def test_the_report_gives_each_cell_over_seeds_and_the_pre_registered_comparisons(tmp_path):
    """Two seeds of focal_cvae and act_trainable_norm, each run evaluated at two checkpoints: the cells
    pool a run's checkpoints, average its seeds, and the Table 2 comparison pairs the seeds."""
    from lerobot_focal.bench.report.analyse.protocol import (
        DIRECTION_REPRODUCED,
        seed_level_test,
        stratified_test,
    )
    from lerobot_focal.cli.bench import main
    from tests.scripts.test_report import write_eval_info

    work, out = tmp_path / "work", tmp_path / "report"
    task = "AlohaTransferCube-v0"
    outcomes = {
        "focal_cvae": ([4] * 9 + [2], [4] * 8 + [1, 0]),  # (budget checkpoint, the one before it)
        "focal_cvae~seed2000": ([4] * 7 + [2] * 3, [4] * 9 + [0]),
        "act_trainable_norm": ([4] * 3 + [2] * 7, [4] * 2 + [0] * 8),
        "act_trainable_norm~seed2000": ([4] * 1 + [1] * 9, [4] * 4 + [0] * 6),
    }
    for label, (last, before) in outcomes.items():
        write_eval_info(work / "eval" / label / task / "normal", last)
        write_eval_info(work / "eval-checkpoints" / "003500" / label / task / "normal", before)
    write_eval_info(work / "eval" / "focal_cvae" / task / "dim", [0] * 10)  # a secondary cell
    write_eval_info(
        work / "eval-severity" / "0.5" / "focal_cvae" / task / "dim", [4] * 5 + [0] * 5
    )  # halfway
    assert main(["--preset", "cpu", "--report-only", "--work-dir", str(work), "--output", str(out)]) == 0
    results = json.loads((out / "results.json").read_text())
    cells = {(c["contender"], c["scene"]): c for c in results["protocol"][task]["cells"]}
    focal = cells[("focal_cvae", "normal")]["phases"]["transferred"]
    assert focal["seeds"] == [1000, 2000] and focal["episodes_per_seed"] == [20, 20]
    assert focal["per_seed_percent"] == [85.0, 80.0] and focal["percent"] == 82.5
    assert cells[("focal_cvae", "dim")]["primary"] is False
    table2 = next(e for e in results["protocol"][task]["comparisons"] if e["row"] == "Table 2, cube")
    transferred = {label: [int(r == 4) for r in last + before] for label, (last, before) in outcomes.items()}
    sides = (
        [transferred["focal_cvae"], transferred["focal_cvae~seed2000"]],
        [transferred["act_trainable_norm"], transferred["act_trainable_norm~seed2000"]],
    )
    expected = seed_level_test(*sides)  # per-seed differences 85 - 25 and 80 - 25 points
    assert table2["p"] == pytest.approx(expected.p) and table2["holm_p"] == pytest.approx(expected.p)
    assert table2["p_cmh"] == pytest.approx(stratified_test(*sides))
    assert table2["difference"][0] == pytest.approx(82.5 - 25.0) and table2["verdict"] == DIRECTION_REPRODUCED
    md = (out / "results.md").read_text()
    assert "| Table 2, cube: `focal_cvae` vs `act_trainable_norm` | transferred | 94 / 86 | 82.5 [" in md
    assert f"| interim, 2 seed(s) of the design: {DIRECTION_REPRODUCED} |" in md  # the cpu preset has 3 seeds
    assert (
        "| Table 3, cube: `focal_cvae` vs `act_trainable_norm` | transferred | 90 / 82 | - | - | - | 0 |"
        in md
    )
    assert "| focal_cvae | normal | 2 x 20 |" in md
    assert (out / f"protocol_{task}.png").stat().st_size > 0 and (
        out / f"robustness_{task}.png"
    ).stat().st_size > 0
