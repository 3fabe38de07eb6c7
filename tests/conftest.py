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
