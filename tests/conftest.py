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
