"""A run's identity (`RunId`): its one string form, read back, and the label helpers built on it."""

import pytest

from lerobot_focal.bench.presets import (
    DEFAULT_SEED,
    SMOKE,
    Run,
    RunId,
    contender_of,
    same_demos_label,
    seed_of,
    train_scene_of,
)

# Every shape of label, with the identity it names.
LABELS = {
    "focal_cvae": RunId("focal_cvae"),
    "focal_cvae@background_color": RunId("focal_cvae", "background_color"),
    "focal_cvae~seed2000": RunId("focal_cvae", seed=2000),
    "focal_cvae@background_color~seed2000": RunId("focal_cvae", "background_color", 2000),
    "act_depth_trainable_norm@dim~seed0": RunId("act_depth_trainable_norm", "dim", 0),
}


@pytest.mark.parametrize(("label", "run_id"), list(LABELS.items()))
def test_a_label_is_read_back_as_the_identity_it_was_written_from(label, run_id):
    assert run_id.label == label
    assert RunId.parse(label) == run_id
    assert RunId.parse(run_id.label) == run_id
    assert (contender_of(label), train_scene_of(label), seed_of(label)) == (
        run_id.contender,
        run_id.train_scene,
        run_id.seed,
    )


def test_the_default_seed_and_the_normal_scene_are_not_written():
    assert RunId("act", "normal", DEFAULT_SEED).label == "act"
    assert RunId.parse("act") == RunId("act", "normal", DEFAULT_SEED)


def test_a_run_takes_its_label_from_its_identity():
    for run in SMOKE.runs():
        assert run.id == RunId(run.contender, run.train_scene, run.seed)
        assert run.label == run.id.label and RunId.parse(run.label) == run.id
    run = Run("transfer_cube", "background_color", "focal_cvae", ("background_color",), 2000)
    assert run.label == "focal_cvae@background_color~seed2000"


def test_the_seedless_identity_and_the_same_demos_label():
    assert RunId.parse("focal_cvae@dim~seed3000").without_seed().label == "focal_cvae@dim"
    assert RunId.parse("act").without_seed() == RunId("act")
    assert same_demos_label("act", "focal_cvae@dim~seed2000") == "act@dim~seed2000"
    assert same_demos_label("act", "focal_cvae") == "act"


@pytest.mark.parametrize(
    "label",
    [
        "",
        "@dim",
        "act@",
        "~seed2000",
        "act~seed",
        "act~seedx",
        "act~seed-5",
        "act~seed2000~seed3000",
        "act@dim@shadow",
        "act~seed2000@dim",
        "act@normal",  # the normal scene is never written
        "act~seed1000",  # nor the default seed
    ],
)
def test_a_malformed_label_is_refused(label):
    with pytest.raises(ValueError, match=r"A run label must be `contender\[@train_scene\]\[~seed<N>\]`"):
        RunId.parse(label)
    with pytest.raises(ValueError, match="A run label must be"):
        contender_of(label)


def test_a_non_canonical_label_names_its_canonical_form():
    with pytest.raises(ValueError, match="Its canonical form is 'act'"):
        RunId.parse("act@normal~seed1000")


@pytest.mark.parametrize(
    ("fields", "match"),
    [
        ({"contender": ""}, "`contender` must be a non-empty name"),
        ({"contender": "a@b"}, "`contender` must be a non-empty name without '@'"),
        ({"contender": "act", "train_scene": "dim~seed2"}, "`train_scene` must be .*Got 'dim~seed2'"),
        ({"contender": "act", "seed": -1}, "`seed` must be a non-negative int. Got -1"),
        ({"contender": "act", "seed": "2000"}, "`seed` must be a non-negative int. Got '2000'"),
    ],
)
def test_an_identity_that_no_label_could_name_is_refused(fields, match):
    with pytest.raises(ValueError, match=match):
        RunId(**fields)
