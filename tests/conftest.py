import gc
import os
import re

os.environ.setdefault("TF_CPP_MIN_LOG_LEVEL", "2")
os.environ.setdefault("TF_ENABLE_ONEDNN_OPTS", "0")
os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("MPLBACKEND", "Agg")


def pytest_ignore_collect(collection_path, config):
    """Under `-m "not slow"` (make check), a module marked slow as a whole (`pytestmark = pytest.mark.slow`,
    or a list that starts with it) is not even imported: test_conditional_generators would load TensorFlow only to
    have every test deselected."""
    if config.getoption("markexpr") != "not slow" or collection_path.suffix != ".py":
        return None
    return re.search(r"^pytestmark = \[?pytest\.mark\.slow\b", collection_path.read_text(), re.M) is not None or None


def pytest_runtest_setup(item):
    """Before each test, move every object the process holds into the garbage collector's permanent generation,
    so that a full collection walks only what the test made. statsmodels' Holm (``multipletests``) calls
    gc.collect() on every call, and a full walk of what a test process holds (pandas, scipy, numba, the collected
    tests) costs 0.2-0.5 s: without this, more than half the fast tier's CPU time. The cost: cyclic garbage an
    earlier test left uncollected is never freed (the fast tier's peak memory is unchanged, 1.5 GB)."""
    gc.freeze()


# `make test` runs the quick notebooks beside these tests, in the same checkout: a numba kernel one of the two jobs
# has compiled, the other loads from the cache. These modules compile the A2C kernel's float32 and float64
# specialisations (and those of its prior channel) that notebooks 05 and 09 run; first, they are compiled before
# notebook 05 starts (about 90 s in), not by both jobs at once.
COMPILE_FIRST = ("tests/learners/test_a2c_kernel.py", "tests/learners/test_a2c_channels.py")


def pytest_collection_modifyitems(config, items):
    """The modules of COMPILE_FIRST run first, in that order; every other test keeps its place."""
    rank = {config.rootpath / path: i for i, path in enumerate(COMPILE_FIRST)}
    items.sort(key=lambda item: rank.get(item.path, len(rank)))
