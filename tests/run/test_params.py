"""Parameter checks: one-line errors that name the parameter, its value and what is allowed,
raised by the notebooks themselves before any work (in a real kernel) and by the pipeline."""

import subprocess
import sys

import papermill
import pytest

from helpers.paths import ROOT
from helpers.run import params
from helpers.run.execute import ensure_kernel
from helpers.run.params import ParameterError
from helpers.run.stages import parameters_cell


def defaults(notebook):
    return parameters_cell(ROOT / "notebooks" / notebook)


@pytest.mark.parametrize(
    "notebook, name, value, allowed",
    [
        ("01_data_collection.ipynb", "tasks_per_edge", 0, "a whole number >= 1"),
        ("04_reward_warm_start.ipynb", "n_episodes", -3, "a whole number >= 1"),
        ("02_reward_gan.ipynb", "learning_rate", -1e-4, "a number > 0"),
        ("05_a2c_warm_start.ipynb", "momentum", 1.0, "a number in [0, 1)"),
    ],
)
def test_negative_or_zero_values_are_refused(notebook, name, value, allowed):
    with pytest.raises(ParameterError) as err:
        params.check(notebook, {**defaults(notebook), name: value})
    assert str(err.value) == f"{name} = {value!r} is not allowed in {notebook}: {name} must be {allowed}"


@pytest.mark.parametrize(
    "name, value", [("n_maps", "100"), ("n_maps", 2.5), ("nesterov", 1), ("workers", True), ("input_dir", 3)]
)
def test_wrong_types_are_refused(name, value):
    with pytest.raises(ParameterError, match=f"^{name} = .* is not allowed in 05_a2c_warm_start.ipynb: {name} must be"):
        params.check("05_a2c_warm_start.ipynb", {**defaults("05_a2c_warm_start.ipynb"), name: value})


def test_unknown_setting_names_list_the_allowed_ones():
    with pytest.raises(ParameterError) as err:
        params.check("05_a2c_warm_start.ipynb", {"settings_names": ["dissertation", "plain_sgd_smapled"]})
    message = str(err.value)
    assert "settings_names = ['dissertation', 'plain_sgd_smapled'] is not allowed" in message
    assert "'plain_sgd_sampled'" in message and "\n" not in message


@pytest.mark.slow  # a subprocess
def test_checking_values_that_name_no_choices_does_not_import_tensorflow():
    # the pipeline checks every injected value before it runs a stage; a rule whose choices live in a
    # module that imports TensorFlow (a names list) pays that import (about 8 s) only when it is used.
    # Notebook 06's protocol imports its generators only where it builds, trains or samples them, so its
    # family names (and the fast tests of its comparisons) come without TensorFlow too
    code = (
        "import sys; from helpers.run import params; "
        "params.check('04_reward_warm_start.ipynb', {'n_episodes': 5}); "
        "params.check('06_conditional_generators.ipynb', {'fcn_families': ['cvae']}); "
        "print('tensorflow' in sys.modules)"
    )
    result = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True)
    assert result.stdout.strip() == "False"


def test_relations_between_parameters_are_checked():
    with pytest.raises(ParameterError, match="warm_start = 300, n_episodes = 200 is not allowed.*must not exceed"):
        params.check("05_a2c_warm_start.ipynb", {"warm_start": 300, "n_episodes": 200})
    with pytest.raises(ParameterError, match="example_repeat must be None or smaller than n_repeats"):
        params.check("04_reward_warm_start.ipynb", {"example_repeat": 6, "n_repeats": 6})


def test_unknown_names_are_errors():
    with pytest.raises(ParameterError, match="has no parameter 'n_episode'"):
        params.check("04_reward_warm_start.ipynb", {"n_episode": 3})


def test_validate_reads_a_notebook_namespace():
    namespace = defaults("03_policy_gan.ipynb")
    params.validate("03_policy_gan", namespace)
    with pytest.raises(ParameterError, match="figure_iterations = \\[0, -5\\]"):
        params.validate("03_policy_gan", {**namespace, "figure_iterations": [0, -5]})


@pytest.mark.parametrize(
    "notebook, name, value",
    [
        ("01_data_collection.ipynb", "tasks_per_edge", -1),
        ("02_reward_gan.ipynb", "iterations", 0),
        ("03_policy_gan.ipynb", "batch_size", "30"),
        ("04_reward_warm_start.ipynb", "n_repeats", 0),
        ("05_a2c_warm_start.ipynb", "settings_names", ["dissertaton"]),
    ],
)
@pytest.mark.slow  # papermill
def test_each_notebook_stops_at_its_top_with_a_one_line_error(tmp_path, notebook, name, value):
    # bypasses the pipeline's own check: papermill alone, as a user might call it
    out = tmp_path / notebook
    with pytest.raises(papermill.PapermillExecutionError) as err:
        papermill.execute_notebook(
            str(ROOT / "notebooks" / notebook),
            str(out),
            parameters={name: value},
            kernel_name=ensure_kernel(),
            cwd=str(ROOT / "notebooks"),
            progress_bar=False,
        )
    assert err.value.ename == "ParameterError"
    assert (
        err.value.evalue.startswith(f"{name} = {value!r} is not allowed in {notebook}") and "\n" not in err.value.evalue
    )
    assert err.value.cell_index == 2, "the check is the first cell after the parameters (and papermill's injected cell)"
    assert not (tmp_path / "build").exists()


def test_notebook_05_defaults_rebuild_every_named_setting_unchanged():
    from dataclasses import replace

    from helpers.experiments.a2c import protocol as ax

    own = defaults("05_a2c_warm_start.ipynb")
    base = {
        k: own[k]
        for k in (
            "n_episodes",
            "warm_start",
            "eps_start",
            "lr",
            "momentum",
            "nesterov",
            "gamma",
            "buffer_size",
            "batch_size",
            "max_train_steps",
            "max_eval_steps",
        )
    }
    built = ax.named_settings(list(ax.SETTINGS), **base)
    for name, setting in ax.SETTINGS.items():
        assert built[name] == replace(setting, n_episodes=own["n_episodes"], warm_start=own["warm_start"])
    assert built["plain_sgd_sampled"].momentum == 0.0 and built["plain_sgd_sampled"].greedy == "sample"
    assert ax.named_settings(["plain_sgd_sampled"], **{**base, "lr": 0.05})["plain_sgd_sampled"].lr == 0.05
    with pytest.raises(ValueError, match="unknown A2C settings"):
        ax.named_settings(["dissertaton"], **base)


@pytest.mark.slow  # imports TensorFlow (helpers.generators.gans)
@pytest.mark.parametrize("notebook", ["02_reward_gan.ipynb", "03_policy_gan.ipynb"])
def test_gan_notebook_defaults_are_the_named_settings(notebook):
    from helpers.generators import gans

    own = defaults(notebook)
    training = {k: own[k] for k in ("iterations", "learning_rate", "beta_1", "beta_2", "batch_size")}
    if notebook.startswith("02"):
        assert gans.with_settings(gans.REWARD_SETTINGS, **training) == gans.REWARD_SETTINGS
        assert (
            gans.with_settings(gans.REWARD_WORKING, instance_noise=own["instance_noise"], **training)
            == gans.REWARD_WORKING
        )
    else:
        assert gans.with_settings(gans.POLICY_SETTINGS, **training) == gans.POLICY_SETTINGS


@pytest.mark.slow  # imports TensorFlow (helpers.generators.gans)
def test_gan_settings_are_frozen_and_every_field_is_described():
    import dataclasses

    from helpers.generators import gans

    with pytest.raises(dataclasses.FrozenInstanceError):
        gans.REWARD_SETTINGS.iterations = 1
    described = gans.field_descriptions(gans.GANSettings)
    assert list(described) == [f.name for f in dataclasses.fields(gans.GANSettings)]
    assert all(text and "\n" not in text for text in described.values())


def test_a_misspelled_injected_parameter_is_refused_with_the_closest_name():
    from helpers.run.params import validate

    namespace = {
        **parameters_cell(ROOT / "notebooks" / "04_reward_warm_start.ipynb"),
        "In": ["", "# Parameters: the dissertation's values\nseed = 2018\n", "# Parameters\nn_episode = 30\n"],
    }
    with pytest.raises(ParameterError, match=r"has no parameter 'n_episode' \(did you mean 'n_episodes'\?\)"):
        validate("04_reward_warm_start.ipynb", namespace)
    namespace["In"] = namespace["In"][:2]  # the notebook's own parameters cell declares only known names
    validate("04_reward_warm_start.ipynb", namespace)


@pytest.mark.slow  # papermill
def test_papermill_shows_a_misspelled_parameter_as_one_line(tmp_path):
    """Plain papermill (not the pipeline) only warns about an unknown name; the validate cell stops it."""
    import nbformat
    import papermill

    source = nbformat.read(str(ROOT / "notebooks" / "04_reward_warm_start.ipynb"), as_version=4)
    short = nbformat.v4.new_notebook(metadata=source.metadata)
    short.cells = [c for c in source.cells if c.cell_type == "code"][:2]  # parameters, then validate
    path = tmp_path / "04_reward_warm_start.ipynb"
    nbformat.write(short, str(path))
    with pytest.raises(papermill.PapermillExecutionError) as err:
        papermill.execute_notebook(
            str(path),
            str(tmp_path / "out.ipynb"),
            parameters={"n_episode": 30},
            cwd=str(ROOT),
            progress_bar=False,
            log_output=False,
        )
    assert err.value.ename == "ParameterError" and "did you mean 'n_episodes'" in err.value.evalue
    failed = nbformat.read(str(tmp_path / "out.ipynb"), as_version=4)
    errors = [o for c in failed.cells for o in c.get("outputs", []) if o.get("output_type") == "error"]
    assert len(errors) == 1 and len(errors[0]["traceback"]) == 1, errors[0]["traceback"]


@pytest.mark.parametrize("value", ["16x8/3", "16x16", "8x8/60", 16, "1x1/0"])
def test_a_world_that_world_parse_refuses_is_one_line(value):
    notebook = "06_conditional_generators.ipynb"
    params.check(notebook, {**defaults(notebook), "world": "16x16/51"})
    with pytest.raises(ParameterError) as err:
        params.check(notebook, {**defaults(notebook), "world": value})
    assert str(err.value).startswith(f"world = {value!r} is not allowed in {notebook}: world must be a world")
    assert "\n" not in str(err.value)
