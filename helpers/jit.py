"""numba's ``njit``, with an error that says what to do when numba is missing.

The compiled kernels (A2C, Q-learning, policy walks) are the learners; there is no silent
numpy fallback. Kernels are compiled with ``cache=True``: the first call in a fresh checkout
compiles them (seconds), later processes load them from ``__pycache__``.
"""

try:
    from numba import njit
except ImportError as err:
    raise ImportError(
        "the learners in helpers/ need numba (pinned in requirements.txt): install it with "
        "`make venv` or `pip install -r requirements.txt`"
    ) from err

__all__ = ["njit"]
