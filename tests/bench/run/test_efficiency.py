"""FLOP counting of the cost table: grid_sample, which torch's counter skips, is counted by our formula."""

import pytest
import torch
import torch.nn.functional as F  # noqa: N812 (torch's convention)
from torch.utils.flop_counter import FlopCounterMode

from lerobot_focal.bench.run.cost import EXTRA_FLOP_FORMULAS, inference_cost, synthetic_batch
from lerobot_focal.policy.modeling_focal_cvae import FocalCVAEPolicy
from tests.policy.tiny import make_config


def _efficiency_main():
    """studies/efficiency.py's main(), for argument errors checked in this process."""
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[3] / "studies" / "efficiency.py"
    spec = importlib.util.spec_from_file_location("efficiency_study", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.main


def _flops(fn, mapping=None) -> int:
    counter = FlopCounterMode(display=False, custom_mapping=mapping)
    with counter, torch.no_grad():
        fn()
    return counter.get_total_flops()


def test_grid_sample_is_counted_per_point_and_channel():
    features, grid = torch.randn(2, 8, 5, 6), torch.rand(2, 3, 4, 2) * 2 - 1
    sample = lambda: F.grid_sample(features, grid, align_corners=False)  # noqa: E731
    assert _flops(sample) == 0  # torch's counter alone misses it
    assert _flops(sample, EXTRA_FLOP_FORMULAS) == 2 * 3 * 4 * (7 * 8 + 10)


def test_focal_cvae_cost_includes_its_sampling():
    torch.manual_seed(0)
    policy = FocalCVAEPolicy(make_config()).eval()
    batch = synthetic_batch(policy.config, 1, with_action=False)
    without = _flops(lambda: policy.predict_action_chunk(batch))
    with_sampling = _flops(lambda: policy.predict_action_chunk(batch), EXTRA_FLOP_FORMULAS)
    assert with_sampling > without > 0
    assert inference_cost(policy, repeats=1)["gflops"] * 1e9 == with_sampling


@pytest.mark.slow
def test_efficiency_script_measures_every_size_in_one_run(tmp_path):
    import json
    import subprocess
    import sys
    from pathlib import Path

    script = Path(__file__).resolve().parents[3] / "studies" / "efficiency.py"
    out = tmp_path / "cost.json"
    cmd = [sys.executable, str(script), "--preset", "smoke", "--sizes", "48x64", "64x96", "--cameras", "1"]
    cmd += ["--repeats", "2", "--train-step", "--dtype", "bf16", "--threads", "1", "--json", str(out)]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    results = json.loads(out.read_text())
    assert list(results) == ["48x64/1_cameras", "64x96/1_cameras"]
    for rows in results.values():
        assert list(rows) == ["ACT (RGB)", "ACT + depth", "focal_cvae"]
        assert all(r["gflops"] > 0 and r["latency_ms"] > 0 and r["train_step_s"] > 0 for r in rows.values())
        assert all(r["train_step_s_bf16"] > 0 for r in rows.values())  # beside fp32, in the same run
        assert rows["ACT + depth"]["gflops"] > rows["ACT (RGB)"]["gflops"]  # a second ResNet pass
    # More pixels, more convolution FLOPs, for every contender.
    small, large = results.values()
    assert all(large[name]["gflops"] > small[name]["gflops"] for name in small)
    assert "train step vs ACT + depth" in proc.stdout and "64x96" in proc.stdout
    assert "bf16 vs fp32" in proc.stdout
    with pytest.raises(SystemExit, match="HEIGHTxWIDTH"):
        _efficiency_main()(["--sizes", "120by160"])


@pytest.mark.slow
def test_efficiency_script_measures_trained_checkpoints_side_by_side(tmp_path, capsys):
    """`--checkpoints NAME=PATH`: saved policies loaded as lerobot-eval loads them, measured in one run,
    with ratios against `--reference`; an RGB-D checkpoint costs more than the same model without depth."""
    import json
    import subprocess
    import sys
    from pathlib import Path

    from lerobot_focal.policy.processor_focal_cvae import make_focal_cvae_pre_post_processors

    paths = {}
    for name, depth in (("rgbd", True), ("rgb", False)):
        config = make_config(depth=depth)
        paths[name] = tmp_path / name / "pretrained_model"
        FocalCVAEPolicy(config).save_pretrained(paths[name])
        for processor in make_focal_cvae_pre_post_processors(config, dataset_stats=None):
            processor.save_pretrained(paths[name])
    script = Path(__file__).resolve().parents[3] / "studies" / "efficiency.py"
    out = tmp_path / "cost.json"
    cmd = [sys.executable, str(script), "--checkpoints", *(f"{n}={p}" for n, p in paths.items())]
    cmd += ["--reference", "rgb", "--repeats", "1", "--train-step", "--threads", "1", "--json", str(out)]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    rows = json.loads(out.read_text())["checkpoints"]
    assert list(rows) == ["rgbd", "rgb"]
    assert all(r["latency_ms"] > 0 and r["train_step_s"] > 0 for r in rows.values())
    assert (
        rows["rgbd"]["gflops"] > rows["rgb"]["gflops"] and rows["rgbd"]["params_m"] > rows["rgb"]["params_m"]
    )
    assert "latency vs rgb" in proc.stdout and "| rgb | " in proc.stdout
    main = _efficiency_main()
    with pytest.raises(SystemExit) as bad:
        main(["--checkpoints", f"x={tmp_path}"])
    assert "NAME=PATH items" in str(bad.value.code) + capsys.readouterr().err
    with pytest.raises(SystemExit) as wrong:
        main([*cmd[2:4], "--reference", "act"])
    assert "--reference must be one of the checkpoint names ['rgbd']" in str(wrong.value.code) + (
        capsys.readouterr().err
    )


def test_train_step_times_interleaves_precisions_and_refuses_unknown_ones():
    from lerobot_focal.bench.run.cost import train_step_times

    policy = FocalCVAEPolicy(make_config())
    times = train_step_times(policy, 2, dtypes=("fp32", "bf16", "bf16+fused"), repeats=1)
    assert set(times) == {"fp32", "bf16", "bf16+fused"} and all(t > 0 for t in times.values())
    with pytest.raises(ValueError, match="fp16"):
        train_step_times(policy, 2, dtypes=("fp16",))
