"""numba compilation of the package's loops.

The data-structure kernels in this package are written as the plain loops a textbook would show,
and numba (a dependency) compiles them to machine code (``njit``): the code you read is the code
that runs. The undecorated Python function stays reachable as ``py_func``, so tests can check the
interpreted and the compiled paths against each other.

numba is imported by the first :func:`jit`, not by this module: :func:`jit_on_first_call` lets a
module that only checks arguments (``ddpg_lib.core.validation``, which every config check uses) load
without it, so that the CLI's ``--help`` and its argument errors answer quickly.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Any


def jit(func: Callable[..., Any]) -> Callable[..., Any]:
    """``func`` compiled with ``numba.njit(cache=True, nogil=True)``; ``func`` itself is its ``py_func``."""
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
