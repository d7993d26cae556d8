"""Argument checks for the public API, in one place.

Each checker takes the argument's name and its value, and either returns the value in the form the
caller computes with (``int``, ``float``, ``bool``, a 1-D numpy array) or raises an error whose
message names the argument, says what it accepts and shows what it got:

* ``TypeError`` for the wrong kind of value (a string where a number belongs);
* ``ValueError`` for the right kind with a wrong value (a negative ``eps``, a NaN reward);
* :class:`OutOfRangeError` for an index outside its range: an ``IndexError`` that is also a
  ``ValueError``, so either ``except`` catches it.

The replay buffer calls these once per environment step (``add``, ``sample``,
``update_priorities``), so every checker accepts the common case with its cheapest test first and
works out what exactly is wrong only on the way to an error. The array passes are compiled with
numba (:mod:`ddpg_lib.core._jit`) on their first call, so that the scalar checks of a config load
without numba; a numpy ``isfinite(...).all()`` costs more for the short arrays of a single step.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from ddpg_lib.core._jit import jit_on_first_call


class OutOfRangeError(IndexError, ValueError):
    """An index outside the valid range (an ``IndexError`` that is also a ``ValueError``)."""


_INT64 = np.dtype(np.int64)


def positive_int(name: str, value: Any) -> int:
    """``value`` as an ``int`` if it is an integer ``>= 1``, else ``ValueError``.

    Python and numpy integers pass; ``bool``, floats (also ``2.0``) and strings do not.
    """
    if type(value) is int and value >= 1:  # the common case, first
        return value
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)) or value < 1:
        raise ValueError(f"{name} must be an integer >= 1, got {value!r}")
    return int(value)


def number(name: str, value: Any, *, ge: float | None = None, gt: float | None = None,
           le: float | None = None, lt: float | None = None, finite: bool = True) -> float:
    """``value`` as a ``float`` if it is a real number within the bounds, else raise.

    ``ge``, ``gt``, ``le``, ``lt`` are the bounds ``>=``, ``>``, ``<=``, ``<`` (unset: none);
    ``finite`` refuses NaN and infinities. A value that is not a number (a ``bool``, a string,
    ``None``) is a ``TypeError``; a number outside the bounds, or NaN, is a ``ValueError``.
    """
    x = value if type(value) is float else _to_float(name, value, ge, gt, le, lt, finite)
    if ((ge is None or x >= ge) and (gt is None or x > gt) and (le is None or x <= le)
            and (lt is None or x < lt) and (not finite or math.isfinite(x))):
        return x
    raise ValueError(f"{name} must be {_describe_number(ge, gt, le, lt, finite)}, got {value!r}")


def _to_float(name: str, value: Any, ge: float | None, gt: float | None, le: float | None,
              lt: float | None, finite: bool) -> float:
    """``float(value)`` for anything numeric but a ``bool`` or a string, else the ``TypeError`` of :func:`number`."""
    if not isinstance(value, (bool, np.bool_, str, bytes)):
        try:
            return float(value)
        except (TypeError, ValueError):
            pass
    raise TypeError(f"{name} must be {_describe_number(ge, gt, le, lt, finite)}, got {value!r}")


def _describe_number(ge: float | None, gt: float | None, le: float | None, lt: float | None,
                     finite: bool) -> str:
    """The allowed values in words: ``a number in [0, 1]``, ``a finite number > 0``, ..."""
    low = f"[{_short(ge)}" if ge is not None else f"({_short(gt)}" if gt is not None else None
    high = f"{_short(le)}]" if le is not None else f"{_short(lt)})" if lt is not None else None
    if low is not None and high is not None:
        return f"a number in {low}, {high}"
    kind = "a finite number" if finite else "a number"
    if low is not None:
        return f"{kind} {'>=' if ge is not None else '>'} {low[1:]}"
    if high is not None:
        return f"{kind} {'<=' if le is not None else '<'} {high[:-1]}"
    return kind


def _short(x: float) -> str:
    """``x`` as briefly as it reads back exactly: ``0`` for 0.0, but all the digits of 6.000000001."""
    return f"{x:g}" if float(f"{x:g}") == x else repr(float(x))


def flag(name: str, value: Any) -> bool:
    """``value`` as a ``bool`` if it is ``True`` or ``False`` (numpy's too, or a number equal to 0 or
    1, as a float32 ``terminated`` array holds them), else ``TypeError``."""
    if value is True or value is False:
        return value
    if isinstance(value, (np.bool_, numbers.Real)) and value in (0, 1):
        return bool(value)
    raise TypeError(f"{name} must be True or False (or 0 / 1), got {value!r}")


def finite_vector(name: str, value: ArrayLike, dim: int) -> np.ndarray:
    """``value`` as a float32 array of shape ``(dim,)`` if it has ``dim`` finite entries, else
    ``ValueError``. Any shape with ``dim`` entries passes (a ``(1, dim)`` row, say)."""
    try:
        arr = np.asarray(value, dtype=np.float32)
    except (TypeError, ValueError):
        raise TypeError(f"{name} must be an array of {dim} numbers, got {value!r}") from None
    if arr.shape != (dim,):
        if arr.size != dim:
            raise ValueError(f"{name} must have {dim} elements, got shape {arr.shape}")
        arr = arr.reshape(dim)
    if not _all_within(arr, -np.inf, np.inf):
        raise ValueError(f"{name} must be finite, got {arr}")
    return arr


def finite_array(name: str, value: ArrayLike, *, size: int | None = None, ge: float | None = None,
                 le: float | None = None) -> np.ndarray:
    """``value`` flattened to a 1-D float64 array if all its entries are finite and within
    ``[ge, le]`` (unset: unbounded), and, with ``size`` given, if it has ``size`` entries.

    A value that does not convert to floats is a ``TypeError``, any other failure a ``ValueError``.
    """
    arr = _float64_array(name, value, size)
    low = -np.inf if ge is None else ge
    high = np.inf if le is None else le
    if not _all_within(arr, low, high):
        bad = arr[~(np.isfinite(arr) & (arr >= low) & (arr <= high))][0]
        raise ValueError(f"every entry of {name} must be {_describe_number(ge, None, le, None, True)}, "
                         f"got {bad}")
    return arr


def index_array(name: str, value: ArrayLike, upper: int, upper_name: str | None = None) -> np.ndarray:
    """``value`` flattened to a 1-D int64 array if all its entries are integers in ``[0, upper)``
    (half-open), else ``TypeError`` (not integers; ``bool`` is not) or :class:`OutOfRangeError`.

    An empty sequence of any dtype passes, as an empty int64 array. ``upper_name`` says in the
    message what ``upper`` is (``"len(buffer)"``, say).
    """
    idx = _int64_array(name, value)
    if not _all_in_range(idx, upper):
        bound = f"[0, {upper})" if upper_name is None else f"[0, {upper_name}) = [0, {upper})"
        raise OutOfRangeError(f"{name} must lie in {bound}, got values from {idx.min()} to {idx.max()}")
    return idx


def indexed_values(indices: ArrayLike, values: ArrayLike, upper: int, *,
                   names: tuple[str, str] = ("indices", "values"), upper_name: str | None = None,
                   ge: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """:func:`index_array` of ``indices`` and :func:`finite_array` of ``values`` (one per index,
    ``>= ge`` if given), checked together in one compiled pass: the arguments of
    ``SumTree.update`` and ``ReplayBuffer.update_priorities``. The errors are those of the two
    checkers, with the names in ``names``.
    """
    idx, vals = indexed_arrays(indices, values, names)
    if not _all_in_range_and_finite(idx, upper, vals, -np.inf if ge is None else ge):
        index_array(names[0], idx, upper, upper_name)  # raises if an index is out of range,
        finite_array(names[1], vals, ge=ge)  # else this raises for the value at fault
    return idx, vals


def indexed_arrays(indices: ArrayLike, values: ArrayLike,
                   names: tuple[str, str] = ("indices", "values")) -> tuple[np.ndarray, np.ndarray]:
    """The conversions of :func:`indexed_values` without its pass over the entries: ``indices`` as a
    1-D int64 array (``TypeError`` unless integers) and ``values`` as a 1-D float64 array with one
    entry per index (``TypeError`` / ``ValueError`` otherwise).

    For a compiled kernel that checks the entries in the pass it makes over them anyway, and calls
    :func:`indexed_values` for the error when one is bad (``PrioritizedReplayBuffer.update_priorities``).
    """
    idx = _int64_array(names[0], indices)
    return idx, _float64_array(names[1], values, idx.size)


def _int64_array(name: str, value: ArrayLike) -> np.ndarray:
    """``value`` as a 1-D int64 array if its dtype is an integer one (or it is empty), else ``TypeError``."""
    idx = np.asarray(value)
    if idx.dtype.kind not in "iu":
        if idx.size:
            raise TypeError(f"{name} must be integers, got dtype {idx.dtype}")
        return np.zeros(0, dtype=np.int64)
    if idx.ndim != 1:  # each test is cheaper than the reshape or cast it saves
        idx = idx.reshape(-1)
    return idx if idx.dtype is _INT64 else idx.astype(np.int64)


def _float64_array(name: str, value: ArrayLike, size: int | None) -> np.ndarray:
    """``value`` as a 1-D float64 array (of ``size`` entries if given), else ``TypeError`` / ``ValueError``."""
    try:
        arr = np.asarray(value if value is not None else "", dtype=np.float64)  # None is not NaN
    except (TypeError, ValueError):
        raise TypeError(f"{name} must be an array of numbers, got {value!r}") from None
    if arr.ndim != 1:
        arr = arr.reshape(-1)
    if size is not None and arr.size != size:
        raise ValueError(f"{name} must have one entry per index ({size}), got shape {np.shape(value)}")
    return arr


@jit_on_first_call
def _all_within(x: np.ndarray, low: float, high: float) -> bool:
    """Whether every entry of the 1-D array ``x`` is finite and in ``[low, high]``."""
    for k in range(x.shape[0]):
        if not (np.isfinite(x[k]) and low <= x[k] <= high):
            return False
    return True


@jit_on_first_call
def _all_in_range(idx: np.ndarray, upper: int) -> bool:
    """Whether every entry of the 1-D integer array ``idx`` lies in ``[0, upper)``."""
    for k in range(idx.shape[0]):
        if idx[k] < 0 or idx[k] >= upper:
            return False
    return True


@jit_on_first_call
def _all_in_range_and_finite(idx: np.ndarray, upper: int, x: np.ndarray, low: float) -> bool:
    """Whether every ``idx[k]`` lies in ``[0, upper)`` and every ``x[k]`` is finite and ``>= low``
    (``idx`` and ``x`` of one length)."""
    for k in range(idx.shape[0]):
        if idx[k] < 0 or idx[k] >= upper or not (np.isfinite(x[k]) and x[k] >= low):
            return False
    return True


def integer(name: str, value: Any, low: int, high: int) -> int:
    """``value`` as an ``int`` if it is an integer in ``[low, high]`` (``bool`` refused), else ``ValueError``."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)) or not low <= value <= high:
        raise ValueError(f"{name} must be an integer in [{low}, {high}], got {value!r}")
    return int(value)


def choice(name: str, value: Any, allowed: tuple[str, ...] | list[str]) -> str:
    """``value`` if it is one of ``allowed``, else ``ValueError`` listing them."""
    if value not in allowed:
        raise ValueError(f"{name} must be one of {list(allowed)}, got {value!r}")
    return value


def strict_flag(name: str, value: Any) -> bool:
    """``value`` if it is exactly ``True`` or ``False`` (a config switch: no 0 / 1), else ``TypeError``."""
    if not isinstance(value, bool):
        raise TypeError(f"{name} must be True or False, got {value!r}")
    return value


_FLOAT32 = np.dtype(np.float32)


def batch_fields(batch: Any) -> None:
    """Raise an error naming the field unless every field of ``batch`` (a ``Batch``, whose dataclass fields
    this walks) is a numpy array: those of ``batch.MATRICES`` of shape ``(B, n)``, the others ``(B,)``, with
    one ``B >= 1`` throughout and ``next_obs`` of the shape of ``obs``; ``indices`` integers, the others
    float32 (what the networks compute in); a field whose default is None (``discount``) may be None.
    Nothing is broadcast: a ``(1,)`` reward on an 8-row batch is an error, not 8 equal rewards."""
    rows = None
    for field in dataclasses.fields(batch):
        name, value = field.name, getattr(batch, field.name)
        if value is None and field.default is None:
            continue
        if type(value) is not np.ndarray:
            raise TypeError(f"batch.{name} must be a numpy array, got {type(value).__name__}")
        ndim = 2 if name in batch.MATRICES else 1
        if rows is None:
            rows = value.shape[0] if value.ndim == ndim else None
        if value.ndim != ndim or value.shape[0] != rows:
            b = "B" if rows is None else rows
            raise ValueError(f"batch.{name} must have shape {f'({b}, n)' if ndim == 2 else f'({b},)'}, one row "
                             f"per transition; got {value.shape}")
        integers = name == "indices"
        if (value.dtype.kind not in "iu") if integers else (value.dtype != _FLOAT32):
            kind = "integers" if integers else "float32"
            raise TypeError(f"batch.{name} must be {kind}, got dtype {value.dtype}")
    if not rows:
        raise ValueError("a batch must hold at least one transition, got 0")
    if batch.next_obs.shape != batch.obs.shape:
        raise ValueError(f"batch.next_obs must have the shape of batch.obs, {batch.obs.shape}; "
                         f"got {batch.next_obs.shape}")


def seed_value(name: str, value: Any) -> Any:
    """``value`` if numpy's ``default_rng`` takes it as a seed: None, an integer >= 0 (``bool`` is not), a
    ``SeedSequence``, a ``BitGenerator`` or a ``Generator``; else ``TypeError`` / ``ValueError``."""
    if value is None or isinstance(value, (np.random.SeedSequence, np.random.BitGenerator, np.random.Generator)):
        return value
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        raise TypeError(f"{name} must be None, an integer >= 0 or a numpy SeedSequence, got {value!r}")
    if value < 0:
        raise ValueError(f"{name} must be an integer >= 0, got {value}")
    return value
