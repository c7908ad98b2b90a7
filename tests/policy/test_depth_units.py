"""Depth in the unit the dataset records it: metres converted to mm with their statistics, and a warning
when a stream's frames would all be imputed as holes (metres read as mm, a camera that sees nothing)."""

import logging

import numpy as np
import pytest
import torch

from lerobot_focal.policy.processor_focal_cvae import make_focal_cvae_pre_post_processors
from tests.policy.tiny import STATE_DIM, make_config, make_features

HW = (48, 64)
DEPTH = "observation.images.top_depth"


def _pre(unit: str, mean: float, std: float):
    config = make_config(depth_unit=unit)
    config.input_features = make_features(hw=HW)
    stats = {
        k: {
            "mean": torch.full((ft.shape[0], 1, 1) if len(ft.shape) == 3 else ft.shape, 0.5),
            "std": torch.full((ft.shape[0], 1, 1) if len(ft.shape) == 3 else ft.shape, 0.25),
        }
        for k, ft in config.input_features.items()
    }
    stats[DEPTH] = {
        "mean": torch.full((1, 1, 1), mean),
        "std": torch.full((1, 1, 1), std),
        "count": np.array([10]),
    }
    stats["action"] = {"mean": torch.zeros(STATE_DIM), "std": torch.ones(STATE_DIM)}
    return make_focal_cvae_pre_post_processors(config, stats)[0]


def _obs(depth):
    return {
        "observation.images.top": np.zeros((3, *HW), np.uint8),
        DEPTH: depth,
        "observation.state": np.zeros(STATE_DIM),
        "observation.velocity": np.zeros(STATE_DIM),
    }


def test_metres_and_millimetres_give_the_same_normalised_depth():
    in_mm = _pre("mm", 900.0, 100.0)(_obs(np.full((1, *HW), 1100, np.uint16)))[DEPTH]
    in_m = _pre("m", 0.9, 0.1)(_obs(np.full((1, *HW), 1.1, np.float32)))[DEPTH]
    torch.testing.assert_close(in_m, in_mm)
    torch.testing.assert_close(in_mm, torch.full_like(in_mm, 2.0))  # (1100 - 900) / 100
    # A hole in metres (0.0) is a hole in mm: imputed with the mean, normalised to 0.
    holes = _pre("m", 0.9, 0.1)(_obs(np.zeros((1, *HW), np.float32)))[DEPTH]
    assert torch.equal(holes, torch.zeros_like(holes))


def test_depth_in_metres_read_as_mm_warns_once_with_the_fix(caplog):
    pre = _pre("mm", 0.9, 0.1)  # a dataset recorded in metres, trained without saying so
    with caplog.at_level(logging.WARNING, logger="lerobot_focal"):
        out = pre(_obs(np.full((1, *HW), 0.8, np.float32)))
        pre(_obs(np.full((1, *HW), 0.8, np.float32)))
    warnings = [r.getMessage() for r in caplog.records if "metres" in r.getMessage()]
    assert len(warnings) == 1 and "looks like depth in metres" in warnings[0]
    assert "--policy.depth_unit=m" in warnings[0] and DEPTH in warnings[0]
    assert torch.equal(out[DEPTH], torch.zeros_like(out[DEPTH]))  # all imputed: what the warning is about


def test_an_all_holes_frame_warns(caplog):
    pre = _pre("mm", 900.0, 100.0)

    def ours():
        return [r.getMessage() for r in caplog.records if "depth reading" in r.getMessage()]

    with caplog.at_level(logging.WARNING, logger="lerobot_focal"):
        pre(_obs(np.full((1, *HW), 1000, np.uint16)))  # a good frame first: no warning
        assert ours() == []
        pre(_obs(np.zeros((1, *HW), np.uint16)))
    (message,) = ours()
    assert "0.0% of a frame is a valid depth reading" in message


def test_an_unknown_depth_unit_is_refused_with_the_choices():
    with pytest.raises(ValueError, match=r"`depth_unit` must be one of \['mm', 'm'\].*Got 'cm'"):
        make_config(depth_unit="cm")


def test_training_statistics_in_metres_read_as_mm_are_refused():
    config = make_config(depth_unit="mm")
    config.input_features = make_features(hw=HW)
    stats = {
        DEPTH: {
            "mean": torch.full((1, 1, 1), 0.9),
            "std": torch.full((1, 1, 1), 0.1),
            "max": torch.full((1, 1, 1), 1.4),
        }
    }
    with pytest.raises(ValueError, match=r"largest depth reading is 1\.4.*--policy\.depth_unit=m"):
        make_focal_cvae_pre_post_processors(config, stats)
    # The same statistics declared in metres: 1400 mm, accepted.
    config = make_config(depth_unit="m")
    config.input_features = make_features(hw=HW)
    make_focal_cvae_pre_post_processors(config, stats)
