"""Artifact I/O: atomic writes with ordinary file modes, and loads whose one-line errors name
the notebook that makes a missing or corrupt artifact and the command that rebuilds it."""

import fnmatch
import os
import re
import tempfile
import zipfile
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from helpers.paths import profile_of, relative, repo_path

# what each notebook writes: (folder parameter, path inside that folder; a glob pattern where the
# file names depend on the notebook's parameters)
OUTPUTS = {
    "01_data_collection.ipynb": (("data_dir", "tasks.npz"),),
    "02_reward_gan.ipynb": (
        ("data_dir", "models/reward_generator.keras"),
        ("data_dir", "models/reward_gan_history.csv"),
        ("data_dir", "models/reward_generators.csv"),
        ("results_dir", "02_reward_gan_metrics.csv"),
        ("results_dir", "02_reward_gan_seeds.csv"),
    ),
    "03_policy_gan.ipynb": (
        ("data_dir", "models/policy_generator.keras"),
        ("data_dir", "models/policy_discriminator.keras"),
        ("data_dir", "models/policy_gan_history.csv"),
        ("results_dir", "03_policy_gan_metrics.csv"),
        ("results_dir", "03_policy_gan_through_training.csv"),
    ),
    "04_reward_warm_start.ipynb": (
        ("results_dir", "reward_runs.csv"),
        ("results_dir", "reward_seed_runs.csv"),
        ("results_dir", "04_reward_effects.csv"),
    ),
    "05_a2c_warm_start.ipynb": (("results_dir", "a2c_runs.csv"), ("results_dir", "05_settings_check.csv")),
    "06_conditional_generators.ipynb": (
        ("data_dir", "models/conditional/*.keras"),
        ("data_dir", "models/conditional/in_use_*.csv"),
        ("data_dir", "models/conditional_data/tasks_*.npz"),
        ("results_dir", "06_conditional_metrics.csv"),
        ("results_dir", "06_conditional_goals.csv"),
        ("results_dir", "06_conditional_data_curve.csv"),
        ("results_dir", "06_conditional_timings.csv"),
        *(
            ("results_dir", f"06_conditional_{name}.csv")
            for name in ("comparisons", "failures", "labels", "sizing", "overlap", "confirmation")
        ),
    ),
    "07_generators_in_use.ipynb": tuple(
        ("results_dir", f"07_{name}.csv")
        for name in (
            "search_runs",
            "search_summary",
            "search_comparisons",
            "warm_runs",
            "warm_summary",
            "warm_tests",
            "goals",
            "regulariser_sweep",
            "regulariser_sweep_maps",
            "regulariser_runs",
            "regulariser_tests",
            "regulariser_map_tests",
            "regulariser_confirmation_runs",
            "regulariser_confirmation",
            "timings",
        )
    ),
    "08_sweeps.ipynb": (
        ("results_dir", "08_reward_sweep.csv"),
        ("results_dir", "08_reward_effects.csv"),
        ("results_dir", "08_a2c_sweep.csv"),
        ("results_dir", "08_a2c_effects.csv"),
        ("results_dir", "08_a2c_incidence.csv"),
    ),
    "09_warm_start_channels.ipynb": tuple(
        ("results_dir", f"09_{name}.csv")
        for name in (
            "sources",
            "weight_sweep",
            "channel_runs",
            "tests",
            "uptake",
            "kept",
            "generation",
            "confirmation_runs",
            "confirmation",
            "resampling",
            "timings",
        )
    ),
    "10_harder_world.ipynb": (
        *(
            ("results_dir", f"10_{name}.csv")
            for name in ("worlds", "metrics", "failures", "comparisons", "goals", "timings")
        ),
        *(("data_dir", f"models/harder/*/{name}") for name in ("*.keras", "sources.csv", "maps.npz")),
    ),
    "11_harder_warm_starts.ipynb": tuple(
        ("results_dir", f"11_{name}.csv")
        for name in (
            "sources",
            "beta_choice",
            "runs",
            "summary",
            "comparisons",
            "rescues",
            "stops",
            "timings",
        )
    ),
}
# which notebook writes each artifact (by file name, or by the pattern of its path in its folder)
PRODUCERS = {Path(name).name if "*" not in name else name: nb for nb, outs in OUTPUTS.items() for _, name in outs}

# what each notebook reads from its ``input_dir`` (checked before it does any work; a glob pattern
# where the names depend on the notebook's parameters: at least one file must match). A ``{name}`` in a
# pattern is that parameter's value (any value where it is not known): 07 and 09 read only the models of
# notebook 06 trained on ``conditional_size`` tasks, so a retrained data curve does not make them stale.
_CONDITIONAL_IN_USE = (
    "models/conditional/*_{conditional_size}.keras",  # generators and baselines
    "models/conditional/*_{conditional_size}_discriminator.keras",  # the cGANs' discriminators
    "models/conditional/in_use_{conditional_size}.csv",
    "models/conditional_data/tasks_{conditional_size}.npz",
)
INPUTS = {
    "02_reward_gan.ipynb": ("tasks.npz",),
    "03_policy_gan.ipynb": ("tasks.npz",),
    "04_reward_warm_start.ipynb": ("tasks.npz", "models/reward_generator.keras", "models/reward_generators.csv"),
    "05_a2c_warm_start.ipynb": ("tasks.npz", "models/policy_generator.keras"),
    "06_conditional_generators.ipynb": ("tasks.npz", "models/policy_generator.keras"),
    "07_generators_in_use.ipynb": (
        "tasks.npz",
        "models/policy_generator.keras",
        "models/policy_discriminator.keras",
        *_CONDITIONAL_IN_USE,
    ),
    "08_sweeps.ipynb": ("tasks.npz", "models/reward_generators.csv", "models/policy_generator.keras"),
    "09_warm_start_channels.ipynb": (
        "tasks.npz",
        "models/policy_generator.keras",
        "models/policy_discriminator.keras",
        *_CONDITIONAL_IN_USE,
    ),
    "11_harder_warm_starts.ipynb": tuple(
        f"models/harder/*/{name}"
        for name in ("generator.keras", "supervised.keras", "supervised_second_seed.keras", "sources.csv", "maps.npz")
    ),
}


def producer_of(path):
    """The notebook that writes ``path`` (matched by file name or by an OUTPUTS pattern), or None."""
    path = Path(path)
    if path.name in PRODUCERS:
        return PRODUCERS[path.name]
    return next(
        (nb for pattern, nb in PRODUCERS.items() if "*" in pattern and fnmatch.fnmatch(path.as_posix(), f"*{pattern}")),
        None,
    )


def digest(path):
    """sha256 of a file's bytes."""
    import hashlib

    h = hashlib.sha256()
    with open(repo_path(path), "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def input_names(notebook, values=None):
    """The names and patterns of what ``notebook`` reads (:data:`INPUTS`), each ``{parameter}`` replaced by its
    value in ``values``, or by ``*`` where ``values`` does not give it."""
    fill = lambda m: str((values or {}).get(m.group(1), "*"))  # noqa: E731
    return [re.sub(r"\{(\w+)\}", fill, name) for name in INPUTS.get(notebook, ())]


def fingerprints(notebook, values, which):
    """{repository-relative path: sha256} of the ``which`` ("inputs" or "outputs") of ``notebook``
    under its parameters ``values`` (the folders, and those the input names hold), for the files that exist."""
    files = (
        [("input_dir", name) for name in input_names(notebook, values)]
        if which == "inputs"
        else OUTPUTS.get(notebook, ())
    )
    paths = [p for key, name in files if key in values for p in _matches(values[key], name)]
    return {relative(p): digest(p) for p in paths if repo_path(p).exists()}


def _matches(folder, name):
    """The files ``name`` (a path, or a glob pattern) stands for inside ``folder``."""
    return sorted(repo_path(folder).glob(name)) if "*" in name else [Path(folder) / name]


class ArtifactError(RuntimeError):
    """A required artifact is missing or unreadable."""

    def _render_traceback_(self):  # IPython (JupyterLab, papermill) shows this one line, not a traceback
        return [f"{type(self).__name__}: {self}"]


def rebuild_command(notebook, profile):
    """The command that remakes ``notebook``'s artifacts under ``profile``."""
    if profile == "interactive":
        return (
            f"run notebooks/{notebook} by hand (it writes build/interactive/), "
            'or set input_dir = "data" to read the committed artifacts'
        )
    if profile in (None, "paper"):
        return f"make reproduce (or .venv/bin/python -m helpers.run.pipeline --profile paper --only {notebook})"
    return f".venv/bin/python -m helpers.run.pipeline --profile {profile} --only {notebook}"


def producer_hint(path):
    """'made by notebooks/X; rebuild with: <command>' for the profile whose folder holds ``path``."""
    notebook = producer_of(path)
    if notebook is None:
        return "rebuild the notebooks that make it (make reproduce)"
    return f"it is made by notebooks/{notebook}; rebuild with: {rebuild_command(notebook, profile_of(path))}"


def _first_line(err):
    text = str(err).strip().splitlines()
    return text[0] if text else type(err).__name__


def _corrupt(path, why):
    return ArtifactError(f"corrupt artifact {relative(path)} ({why}): {producer_hint(path)}")


def require(path):
    """The resolved path of an existing, readable artifact, or a one-line ArtifactError.

    Zip-based artifacts (``.npz``, ``.keras``) are checked to be whole zip archives, and a
    ``.keras`` file to hold Keras's ``config.json``: Keras itself reports a truncated file as
    "File not found".
    """
    path = repo_path(path)
    if not path.exists():
        raise ArtifactError(f"missing artifact {relative(path)}: {producer_hint(path)}")
    if path.suffix in (".npz", ".keras"):
        if not zipfile.is_zipfile(path):
            raise _corrupt(path, "not a complete zip archive")
        if path.suffix == ".keras":
            try:
                with zipfile.ZipFile(path) as archive:
                    names = set(archive.namelist())
                    bad = archive.testzip()
            except (OSError, zipfile.BadZipFile) as err:
                raise _corrupt(path, _first_line(err)) from err
            if "config.json" not in names or bad is not None:
                raise _corrupt(path, f"damaged member {bad}" if bad else "no config.json inside")
    return path


def file_mode():
    """The mode an ordinary new file gets here (0666 minus the umask, usually 0644)."""
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


def check_inputs(notebook, input_dir, skip=(), values=None):
    """Require every input of ``notebook`` under ``input_dir`` (those made by a notebook in
    ``skip`` are left out; ``values``: its parameters, see :func:`input_names`): a one-line
    ArtifactError for the first missing or corrupt one."""
    for name in input_names(notebook, values):
        if producer_of(name) in skip:
            continue
        if "*" in name and not _matches(input_dir, name):
            raise ArtifactError(
                f"missing artifacts {relative(repo_path(input_dir) / name)}: {producer_hint(Path(input_dir) / name)}"
            )
        for path in _matches(input_dir, name):
            require(path)


@contextmanager
def atomic_path(path):
    """Yield a temporary path beside ``path``; rename it to ``path`` only if the block succeeds.

    The renamed file gets the ordinary mode of a new file (:func:`file_mode`), not the
    owner-only 0600 of a temporary file.
    """
    path = repo_path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=path.suffix)
    os.close(fd)
    try:
        yield Path(tmp)
        os.chmod(tmp, file_mode())
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.remove(tmp)


def save_npz(path, **arrays):
    """Write arrays to ``path`` (.npz) atomically; object arrays are refused."""
    for key, value in arrays.items():
        if np.asarray(value).dtype == object:
            raise TypeError(f"array {key!r} has dtype object; it could not be loaded with allow_pickle=False")
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as f:
            np.savez_compressed(f, **arrays)
    return repo_path(path)


def load_npz(path, keys=()):
    """Load an .npz artifact (no pickles) into a dict; checks that ``keys`` are present."""
    path = require(path)
    try:
        with np.load(path, allow_pickle=False) as data:
            out = {k: data[k] for k in data.files}
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as err:
        raise _corrupt(path, _first_line(err)) from err
    missing = [k for k in keys if k not in out]
    if missing:
        raise ArtifactError(f"artifact {relative(path)} lacks {missing}: {producer_hint(path)}")
    return out


def save_csv(path, frame):
    """Write a pandas DataFrame to CSV atomically."""
    with atomic_path(path) as tmp:
        frame.to_csv(tmp, index=False)
    return repo_path(path)


def load_csv(path, allow_empty=False):
    """A saved table; one without rows is corrupt unless ``allow_empty`` (a table of tests that had too few maps)."""
    import pandas as pd

    path = require(path)
    try:
        frame = pd.read_csv(path)
    except (OSError, ValueError) as err:
        raise _corrupt(path, _first_line(err)) from err
    if frame.empty and not allow_empty:
        raise _corrupt(path, "no rows")
    return frame
