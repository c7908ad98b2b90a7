"""results.json has one layout whatever the number of tasks (held-out curves keyed by gym id, as the
protocol), and a report continued from it reads its curves back; a report of the older layout is refused."""

import json

import pytest

from lerobot_focal.bench.presets import get_preset
from lerobot_focal.bench.report.collect.collected import collect
from lerobot_focal.bench.report.collect.included import SCHEMA_VERSION
from lerobot_focal.bench.report.write import write_report
from lerobot_focal.constants import INSERTION, TRANSFER_CUBE
from lerobot_focal.errors import UserError
from tests.scripts.test_report import write_eval_info


def _curve(l1: list[float], blanked: list[float | None]) -> dict:
    return {"steps": [1, 2], "action_l1": l1, "action_l1_depth_blanked": blanked}


OFFLINE = {
    "transfer_cube": {
        "act": _curve([0.3, 0.2], [None, None]),
        "act~seed2000": _curve([0.4, 0.1], [None, None]),
    },
    "insertion": {"focal_cvae": _curve([0.5, 0.4], [0.6, 0.5])},
}
SHIFT = {"insertion": {"focal_cvae": {"dim": {"steps": [2], "action_l1": [0.45]}}}}


@pytest.mark.parametrize("preset_name", ["cpu", "gpu"])
def test_held_out_curves_are_keyed_by_gym_id_for_one_task_or_two(tmp_path, preset_name):
    preset = get_preset(preset_name)
    work, out = tmp_path / "work", tmp_path / "report"
    for gym_id in (TRANSFER_CUBE, INSERTION):
        write_eval_info(work / "eval" / "act" / gym_id / "normal", [4, 2, 1, 0])
    offline = {task: OFFLINE[task] for task in preset.tasks}
    shift = {task: SHIFT[task] for task in preset.tasks if task in SHIFT}
    (work / "offline.json").write_text(json.dumps(offline))
    (work / "offline_shift.json").write_text(json.dumps(shift))
    write_report(preset, work, out, command="test")
    results = json.loads((out / "results.json").read_text())

    assert results["schema_version"] == SCHEMA_VERSION == 2
    gym_ids = {"transfer_cube": TRANSFER_CUBE, "insertion": INSERTION}
    assert results["offline"] == {gym_ids[task]: curves for task, curves in offline.items()}
    assert results["offline_shift"] == {gym_ids[task]: curves for task, curves in shift.items()}
    pooled = results["offline_seeds"][TRANSFER_CUBE]["act"]  # act's two training seeds
    assert pooled["runs"] == ["act", "act~seed2000"] and pooled["mean"] == pytest.approx([0.35, 0.15])
    assert set(results["offline_seeds"]) == set(results["offline"])
    assert set(results["protocol"]) == set(results["offline"])  # the protocol is keyed by gym id too
    md = (out / "results.md").read_text()
    if len(preset.tasks) > 1:
        assert "### transfer_cube" in md and "### insertion" in md  # one held-out section per task

    # A report continued from this one gets the same curves back, by short task name.
    again = collect(preset, tmp_path / "empty", included=[{**results, "path": "r"}])
    assert again.offline == offline and again.offline_shift == shift


def test_a_report_of_the_older_layout_is_refused(tmp_path):
    # Without "schema_version" 2 (held-out curves unwrapped, no episode records): it cannot be continued.
    older = {"path": "r", "preset": "cpu", "offline": {"act": _curve([0.3, 0.2], [None, None])}}
    with pytest.raises(UserError, match="holds no episode records"):
        collect(get_preset("cpu"), tmp_path / "empty", included=[older])
    with pytest.raises(UserError, match="holds no episode records"):
        collect(get_preset("cpu"), tmp_path / "empty", included=[{**older, "episodes": {}}])
