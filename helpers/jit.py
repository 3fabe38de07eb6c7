"""numba's ``njit``, with an error that says what to do when numba is missing, and a kernel cache
that cannot go stale.

The compiled kernels (A2C, Q-learning, policy walks) are the learners; there is no silent
numpy fallback. Kernels are compiled with ``cache=True``: the first call in a fresh checkout
compiles them (about 30 s), later processes load them from the cache.

numba checks a cached function only against its own source file, but the small passes of
``helpers/learners/a2c/nets.py`` are inlined into kernels of other files, so a cache entry can
embed another file's old code (and crash). The cache therefore lives in
``build/numba-cache/<hash>``, keyed by the bytes of every module that compiles kernels: any edit
to one of them starts a new cache. ``NUMBA_CACHE_DIR`` set beforehand wins (a benchmark timing the
compilation points it at an empty folder); ``rm -rf build/numba-cache`` frees old caches.
"""

import hashlib
import os
import sys
from pathlib import Path

PACKAGE = Path(__file__).resolve().parent
MARK = b"from helpers.jit import njit"


def kernel_sources_hash(package: Path = PACKAGE) -> str:
    """12 hex digits of the SHA-256 over the path and bytes of every module of ``package`` that imports njit."""
    digest = hashlib.sha256()
    for path in sorted(package.rglob("*.py")):
        text = path.read_bytes()
        if MARK in text:
            digest.update(str(path.relative_to(package)).encode() + b"\0" + text + b"\0")
    return digest.hexdigest()[:12]


if "NUMBA_CACHE_DIR" not in os.environ:
    os.environ["NUMBA_CACHE_DIR"] = str(PACKAGE.parent / "build" / "numba-cache" / kernel_sources_hash())
    if "numba" in sys.modules:  # numba read its settings when it was imported: read them again
        sys.modules["numba"].core.config.reload_config()

try:
    from numba import njit
except ImportError as err:
    raise ImportError(
        "the learners in helpers/ need numba (pinned in requirements.txt): install it with "
        "`make venv` or `pip install -r requirements.txt`"
    ) from err

__all__ = ["njit"]
