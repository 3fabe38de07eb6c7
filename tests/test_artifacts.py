import numpy as np
import pandas as pd
import pytest

from helpers import artifacts
from helpers.artifacts import ArtifactError, atomic_path, load_csv, load_npz, save_csv, save_npz


def test_npz_round_trip_without_pickles(tmp_path):
    path = tmp_path / "tasks.npz"
    save_npz(path, maps=np.full((2, 8, 8), "F"), q=np.zeros((2, 64, 4), np.float32))
    data = load_npz(path, keys=("maps", "q"))
    assert data["maps"].dtype.kind == "U" and data["q"].dtype == np.float32


def test_missing_artifact_names_the_notebook_that_makes_it(tmp_path):
    with pytest.raises(ArtifactError, match="01_data_collection.ipynb"):
        load_npz(tmp_path / "tasks.npz")
    with pytest.raises(ArtifactError, match="02_reward_gan.ipynb"):
        artifacts.require(tmp_path / "models" / "reward_generator.keras")


def test_corrupt_artifact_raises_a_clear_error(tmp_path):
    path = tmp_path / "tasks.npz"
    path.write_bytes(b"not a zip file")
    with pytest.raises(ArtifactError, match="corrupt artifact.*01_data_collection"):
        load_npz(path)


def test_missing_keys_are_reported(tmp_path):
    path = tmp_path / "tasks.npz"
    save_npz(path, maps=np.zeros(3))
    with pytest.raises(ArtifactError, match=r"lacks \['policy'\]"):
        load_npz(path, keys=("maps", "policy"))


def test_object_arrays_are_refused(tmp_path):
    with pytest.raises(TypeError, match="dtype object"):
        save_npz(tmp_path / "x.npz", bad=np.array([{"a": 1}], dtype=object))


def test_failed_write_leaves_nothing_behind_and_keeps_the_old_file(tmp_path):
    path = tmp_path / "runs.csv"
    save_csv(path, pd.DataFrame({"a": [1]}))
    with pytest.raises(RuntimeError):
        with atomic_path(path) as tmp:
            tmp.write_text("half-written")
            raise RuntimeError("crash mid-write")
    assert load_csv(path)["a"].tolist() == [1]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["runs.csv"]
