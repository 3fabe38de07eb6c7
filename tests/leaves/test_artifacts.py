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


def test_the_same_arrays_give_the_same_bytes_whenever_they_are_written(tmp_path, monkeypatch):
    # a rebuilt artifact is compared by its sha256: no member of the archive may carry the clock
    arrays = dict(maps=np.full((2, 8, 8), "F"), q=np.arange(12.0).reshape(3, 4))
    save_npz(tmp_path / "a.npz", **arrays)
    monkeypatch.setattr("time.time", lambda: 2e9)
    save_npz(tmp_path / "b.npz", **arrays)
    assert (tmp_path / "a.npz").read_bytes() == (tmp_path / "b.npz").read_bytes()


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


def test_missing_artifact_names_the_rebuild_command_of_its_profile():
    with pytest.raises(ArtifactError) as err:
        load_npz("build/quick/data/no_such_dir/../tasks_missing.npz")
    assert "rebuild" in str(err.value)
    for path, command in [
        (
            "build/quick/data/models/reward_generator.keras",
            ".venv/bin/python -m helpers.run.pipeline --profile quick --only 02_reward_gan.ipynb",
        ),
        ("data/models/policy_generator.keras", "make reproduce"),
        ("build/scratch/data/tasks.npz", "--profile scratch --only 01_data_collection.ipynb"),
    ]:
        hint = artifacts.producer_hint(path)
        assert command in hint and "notebooks/" in hint, hint


def test_missing_artifact_error_is_one_repository_relative_line(tmp_path):
    with pytest.raises(ArtifactError) as err:
        artifacts.require("build/quick/results/never_written/a2c_runs.csv")
    message = str(err.value)
    assert message.startswith(
        "missing artifact build/quick/results/never_written/a2c_runs.csv: it is made by "
        "notebooks/05_a2c_warm_start.ipynb; rebuild with: "
    )
    assert "\n" not in message


def test_truncated_keras_file_says_corrupt(tmp_path):
    import zipfile

    good = tmp_path / "policy_generator.keras"
    with zipfile.ZipFile(good, "w") as z:
        z.writestr("config.json", "{}")
        z.writestr("model.weights.h5", b"x" * 1000)
    artifacts.require(good)
    good.write_bytes(good.read_bytes()[:200])  # cut short, as an interrupted copy would be
    with pytest.raises(ArtifactError, match=r"^corrupt artifact .*policy_generator.keras .*03_policy_gan.ipynb"):
        artifacts.require(good)


def test_keras_file_without_a_model_says_corrupt(tmp_path):
    import zipfile

    path = tmp_path / "reward_generator.keras"
    with zipfile.ZipFile(path, "w") as z:
        z.writestr("other.txt", "x")
    with pytest.raises(ArtifactError, match="corrupt artifact.*no config.json inside.*02_reward_gan"):
        artifacts.require(path)


@pytest.mark.slow  # trains and saves a Keras model
def test_corrupt_keras_is_reported_by_the_loader_too(tmp_path):
    from helpers.generators.gans import load_generator

    path = tmp_path / "policy_generator.keras"
    path.write_bytes(b"\x00" * 64)
    with pytest.raises(ArtifactError, match="corrupt"):
        load_generator(path)


def test_written_files_get_ordinary_modes(tmp_path):
    path = save_csv(tmp_path / "runs.csv", pd.DataFrame({"a": [1]}))
    assert path.stat().st_mode & 0o777 == artifacts.file_mode() == 0o666 & ~_umask()
    assert save_npz(tmp_path / "x.npz", a=np.zeros(2)).stat().st_mode & 0o777 == artifacts.file_mode()


def _umask():
    import os

    mask = os.umask(0)
    os.umask(mask)
    return mask


def test_inputs_are_checked_before_any_work(tmp_path):
    with pytest.raises(ArtifactError, match="missing artifact .*tasks.npz: it is made by notebooks/01_data_collection"):
        artifacts.check_inputs("05_a2c_warm_start.ipynb", tmp_path)
    artifacts.check_inputs(
        "05_a2c_warm_start.ipynb", tmp_path, skip=["01_data_collection.ipynb", "03_policy_gan.ipynb"]
    )
    artifacts.check_inputs("01_data_collection.ipynb", tmp_path)  # reads nothing


def test_patterned_outputs_name_their_notebook_and_are_fingerprinted(tmp_path):
    # notebook 06 writes models whose names depend on its parameters: OUTPUTS holds a pattern
    with pytest.raises(ArtifactError, match="06_conditional_generators.ipynb"):
        artifacts.require(tmp_path / "models" / "conditional" / "cvae_800.keras")
    assert artifacts.producer_of(tmp_path / "models" / "elsewhere" / "cvae_800.keras") is None
    for name in ("cvae_800.keras", "supervised_800.keras"):
        save_npz(tmp_path / "models" / "conditional" / name, x=np.arange(3))  # any bytes will do
    save_csv(tmp_path / "06_conditional_goals.csv", pd.DataFrame({"a": [1]}))
    prints = artifacts.fingerprints(
        "06_conditional_generators.ipynb", dict(data_dir=str(tmp_path), results_dir=str(tmp_path)), "outputs"
    )
    names = sorted(p.rsplit("/", 1)[-1] for p in prints)
    assert names == ["06_conditional_goals.csv", "cvae_800.keras", "supervised_800.keras"]
    assert len(set(prints.values())) == 2  # the two models hold the same bytes, the table others


def test_a_table_without_rows_is_corrupt_unless_its_reader_allows_it(tmp_path):
    import pandas as pd

    from helpers.artifacts import ArtifactError, load_csv, save_csv

    path = save_csv(tmp_path / "results" / "09_generation.csv", pd.DataFrame(columns=["test", "p"]))
    with pytest.raises(ArtifactError, match="no rows"):
        load_csv(path)
    assert load_csv(path, allow_empty=True).columns.tolist() == ["test", "p"]


def test_inputs_named_by_a_parameter_are_only_those_of_its_value(tmp_path):
    # 07 and 09 read notebook 06's models of conditional_size tasks: a model of another size is not an input
    assert "models/conditional/*_*.keras" in artifacts.input_names("09_warm_start_channels.ipynb")
    for name in ("cvae_prior_fcn_12800.keras", "cgan_det_12800_discriminator.keras", "cvae_prior_fcn_51200.keras"):
        save_npz(tmp_path / "models" / "conditional" / name, x=np.arange(3))  # any bytes will do
    for name in ("tasks_12800.npz", "tasks_51200.npz"):
        save_npz(tmp_path / "models" / "conditional_data" / name, x=np.arange(3))
    prints = artifacts.fingerprints(
        "09_warm_start_channels.ipynb", dict(input_dir=str(tmp_path), conditional_size=12800), "inputs"
    )
    names = sorted(p.rsplit("/", 1)[-1] for p in prints)
    assert names == ["cgan_det_12800_discriminator.keras", "cvae_prior_fcn_12800.keras", "tasks_12800.npz"]
    with pytest.raises(
        ArtifactError, match=r"missing artifacts .*/models/conditional/\*_3200\.keras: it is made by notebooks/06"
    ):
        artifacts.check_inputs(
            "09_warm_start_channels.ipynb",
            tmp_path,
            skip=["01_data_collection.ipynb", "03_policy_gan.ipynb"],
            values=dict(conditional_size=3200),
        )
