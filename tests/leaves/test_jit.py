"""The kernel cache is keyed by the sources of every module that compiles kernels."""

import shutil
from pathlib import Path

import numba

from helpers import jit


def test_the_kernel_cache_follows_every_kernel_module_and_no_other(tmp_path):
    copy = tmp_path / "helpers"
    shutil.copytree(jit.PACKAGE, copy, ignore=shutil.ignore_patterns("__pycache__"))
    first = jit.kernel_sources_hash(copy)
    assert first == jit.kernel_sources_hash()
    # nets.py's passes are inlined into kernels of other files: a change to it must start a new cache
    nets = copy / "learners" / "a2c" / "nets.py"
    nets.write_text(nets.read_text() + "\n# a change\n")
    second = jit.kernel_sources_hash(copy)
    assert second != first
    plots = copy / "plots" / "core.py"  # compiles nothing
    plots.write_text(plots.read_text() + "\n# a change\n")
    assert jit.kernel_sources_hash(copy) == second


def test_this_process_caches_kernels_under_the_hash_of_its_sources():
    expected = jit.PACKAGE.parent / "build" / "numba-cache" / jit.kernel_sources_hash()
    assert Path(numba.config.CACHE_DIR) == expected, "run the tests without NUMBA_CACHE_DIR set"
