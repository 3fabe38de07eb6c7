"""Artifact I/O: atomic writes, and loads that say which notebook makes a missing artifact."""
import os
import tempfile
import zipfile
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from helpers.paths import repo_path

# which notebook writes each artifact (by file name)
PRODUCERS = {
    "tasks.npz": "notebooks/01_data_collection.ipynb",
    "reward_generator.keras": "notebooks/02_reward_gan.ipynb",
    "reward_gan_history.csv": "notebooks/02_reward_gan.ipynb",
    "policy_generator.keras": "notebooks/03_policy_gan.ipynb",
    "policy_gan_history.csv": "notebooks/03_policy_gan.ipynb",
    "reward_runs.csv": "notebooks/04_reward_warm_start.ipynb",
    "a2c_runs.csv": "notebooks/05_a2c_warm_start.ipynb",
}


class ArtifactError(RuntimeError):
    """A required artifact is missing or unreadable."""


def producer_hint(path):
    name = Path(path).name
    nb = PRODUCERS.get(name)
    how = f"run {nb} (or `make reproduce`)" if nb else "run the notebook that makes it (`make reproduce`)"
    return f"{how} to create it"


def require(path):
    """The resolved path of an existing artifact, or an ArtifactError naming its notebook."""
    path = repo_path(path)
    if not path.exists():
        raise ArtifactError(f"missing artifact {path}: {producer_hint(path)}")
    return path


@contextmanager
def atomic_path(path):
    """Yield a temporary path beside ``path``; rename it to ``path`` only if the block succeeds."""
    path = repo_path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=path.suffix)
    os.close(fd)
    try:
        yield Path(tmp)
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
        raise ArtifactError(f"corrupt artifact {path} ({err}): {producer_hint(path)} again") from err
    missing = [k for k in keys if k not in out]
    if missing:
        raise ArtifactError(f"artifact {path} lacks {missing}: {producer_hint(path)} again")
    return out


def save_csv(path, frame):
    """Write a pandas DataFrame to CSV atomically."""
    with atomic_path(path) as tmp:
        frame.to_csv(tmp, index=False)
    return repo_path(path)


def load_csv(path):
    import pandas as pd

    path = require(path)
    try:
        return pd.read_csv(path)
    except (OSError, ValueError) as err:
        raise ArtifactError(f"corrupt artifact {path} ({err}): {producer_hint(path)} again") from err
