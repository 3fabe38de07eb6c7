"""Notebook 10's warm-start sources for notebook 11: written per world, read back whole, stale worlds removed."""

from types import SimpleNamespace

import numpy as np
import pytest

from helpers.artifacts import ArtifactError
from helpers.experiments.conditional import world_sources as ws


def tiny_fitted(seed):
    from helpers.tf_setup import keras

    keras.utils.set_random_seed(seed)
    model = keras.Sequential([keras.Input((3,)), keras.layers.Dense(2)])
    return SimpleNamespace(generator=model, archives=None), model


def test_a_worlds_sources_round_trip_and_other_worlds_are_removed(tmp_path):
    fitted = {role: tiny_fitted(i)[0] for i, role in enumerate(ws.ROLES)}
    maps = np.array([[["S", "F"], ["H", "G"]]] * 3)
    sets = {name: (maps[: i + 1], np.array(["bottom"] * (i + 1))) for i, name in enumerate(ws.MAP_SETS)}
    keys = dict.fromkeys(ws.ROLES, "same_build_cvae_prior_fcn") | {"generator": "cvae_prior_fcn"}
    heads = dict.fromkeys(ws.ROLES, "deterministic")
    for world in ("8x8/7", "16x16/28"):
        ws.save(tmp_path, world, fitted, keys, heads, sets)
    ws.keep_only(tmp_path, ["16x16/28"])
    assert sorted(p.name for p in (tmp_path / "models" / "harder").iterdir()) == ["16x16_28"]
    models, read_heads, read_sets = ws.load(tmp_path, "16x16/28")
    assert read_heads == heads
    for role in ws.ROLES:
        for read, written in zip(models[role].get_weights(), fitted[role].generator.get_weights(), strict=True):
            np.testing.assert_array_equal(read, written)
    for name in ws.MAP_SETS:
        np.testing.assert_array_equal(read_sets[name][0], sets[name][0])
        np.testing.assert_array_equal(read_sets[name][1], sets[name][1])


def test_a_world_notebook_10_did_not_write_is_a_one_line_error(tmp_path):
    with pytest.raises(ArtifactError, match="missing artifact") as err:
        ws.load(tmp_path, "16x16/51")
    assert "\n" not in str(err.value)
