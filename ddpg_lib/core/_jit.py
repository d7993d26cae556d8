"""Optional numba compilation.

The data-structure kernels in this package are written as the plain loops a textbook would show.
With numba installed they are compiled to machine code (``njit``); without it the very same Python
functions run unchanged, only slower. Either way the code you read is the code that runs.

numba is imported by the first :func:`jit`, not by this module: :func:`jit_on_first_call` lets a
module that only checks arguments (``ddpg_lib.core.validation``, which every config check uses) load
without it, so that the CLI's ``--help`` and its argument errors answer quickly.
"""

from __future__ import annotations

import functools
import importlib.util
from collections.abc import Callable
from typing import Any

HAVE_NUMBA = importlib.util.find_spec("numba") is not None


def jit(func: Callable[..., Any]) -> Callable[..., Any]:
    """Compile ``func`` with ``numba.njit(cache=True)`` when numba is available, else return it as is.

    The undecorated Python function stays reachable as ``func.py_func`` in both cases, so tests can
    check the interpreted and the compiled paths against each other.
    """
    if not HAVE_NUMBA:
        func.py_func = func  # type: ignore[attr-defined]
        return func
    from numba import njit

    return njit(cache=True, nogil=True)(func)


def jit_on_first_call(func: Callable[..., Any]) -> Callable[..., Any]:
    """:func:`jit` deferred to the first call, for a module-level kernel that Python code calls.

    The first call compiles ``func`` (importing numba) and rebinds the module's global of the same
    name to the compiled function, so every later call, looked up through that global, goes to it
    directly. Only for kernels that no other compiled kernel calls (numba resolves those at compile
    time); the Python function stays reachable as ``py_func``.
    """

    @functools.wraps(func)
    def first_call(*args: Any) -> Any:
        compiled = jit(func)
        func.__globals__[func.__name__] = compiled
        return compiled(*args)

    first_call.py_func = func  # type: ignore[attr-defined]
    return first_call
