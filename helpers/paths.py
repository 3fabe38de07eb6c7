"""Paths relative to the repository root, so notebooks run from any working directory."""
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def repo_path(path):
    """``path`` if absolute, else the same path under the repository root."""
    path = Path(path)
    return path if path.is_absolute() else ROOT / path
