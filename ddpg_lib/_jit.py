"""Optional numba compilation.

The data-structure kernels in this package are written as the plain loops a textbook would show.
With numba installed they are compiled to machine code (``njit``); without it the very same Python
functions run unchanged, only slower. Either way the code you read is the code that runs.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

try:  # pragma: no cover - exercised implicitly by whichever branch is installed
    from numba import njit as _numba_njit

    HAVE_NUMBA = True
except ImportError:  # pragma: no cover
    _numba_njit = None
    HAVE_NUMBA = False


def jit(func: Callable[..., Any]) -> Callable[..., Any]:
    """Compile ``func`` with ``numba.njit(cache=True)`` when numba is available, else return it as is.

    The undecorated Python function stays reachable as ``func.py_func`` in both cases, so tests can
    check the interpreted and the compiled paths against each other.
    """
    if _numba_njit is None:
        func.py_func = func  # type: ignore[attr-defined]
        return func
    return _numba_njit(cache=True, nogil=True)(func)
