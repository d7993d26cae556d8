"""The argument checkers: each accepts what it should, converted, and refuses the rest with an error
that names the argument and the allowed values."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from ddpg_lib.core.validation import (
    OutOfRangeError,
    choice,
    finite_array,
    finite_vector,
    flag,
    index_array,
    integer,
    number,
    positive_int,
    strict_flag,
)


# -- positive_int -----------------------------------------------------------------------------------
@pytest.mark.parametrize("value", [1, 7, 10**12, np.int64(3), np.uint8(200)])
def test_positive_int_accepts_integers_from_one(value):
    out = positive_int("capacity", value)
    assert type(out) is int and out == value


@pytest.mark.parametrize("value", [0, -1, 2.0, 2.5, "8", None, True, np.bool_(True), np.int64(0), [3]])
def test_positive_int_refuses_the_rest_by_name(value):
    with pytest.raises(ValueError, match=r"capacity must be an integer >= 1, got"):
        positive_int("capacity", value)


# -- number -----------------------------------------------------------------------------------------
@pytest.mark.parametrize("value, expected", [(0.5, 0.5), (0, 0.0), (1, 1.0), (np.float32(0.25), 0.25),
                                             (np.float64(1.0), 1.0), (np.int64(0), 0.0)])
def test_number_accepts_numbers_in_range_as_float(value, expected):
    out = number("beta", value, ge=0.0, le=1.0)
    assert type(out) is float and out == expected


@pytest.mark.parametrize("kwargs, value, allowed", [
    (dict(ge=0.0, le=1.0), -0.1, r"a number in \[0, 1\]"), (dict(ge=0.0, le=1.0), 1.5, r"a number in \[0, 1\]"),
    (dict(gt=0.0, lt=1.0), 0.0, r"a number in \(0, 1\)"), (dict(gt=0.0, lt=1.0), 1.0, r"a number in \(0, 1\)"),
    (dict(ge=0.0), -1e-9, "a finite number >= 0"), (dict(gt=0.0), 0.0, "a finite number > 0"),
    (dict(le=5.0), 6.0, "a finite number <= 5"), (dict(lt=5.0), 5.0, "a finite number < 5"),
    (dict(ge=0.0), float("nan"), "a finite number >= 0"), (dict(ge=0.0), float("inf"), "a finite number >= 0"),
    (dict(ge=0.0, le=1.0), float("nan"), r"a number in \[0, 1\]"), ({}, float("-inf"), "a finite number"),
    (dict(ge=0.1), 0.0, "a finite number >= 0.1"), (dict(ge=6.000000001), 6.0, "a finite number >= 6.000000001"),
])
def test_number_refuses_values_out_of_range_naming_the_range(kwargs, value, allowed):
    with pytest.raises(ValueError, match=f"alpha must be {allowed}, got"):
        number("alpha", value, **kwargs)


def test_number_finite_false_allows_infinities_and_bounds_still_hold():
    assert number("reward", float("inf"), finite=False) == float("inf")
    assert number("reward", float("inf"), ge=0.0, finite=False) == float("inf")
    with pytest.raises(ValueError, match="reward must be a number >= 0"):
        number("reward", float("-inf"), ge=0.0, finite=False)


@pytest.mark.parametrize("value", ["0.5", b"1", None, True, False, np.bool_(False), [0.5], object()])
def test_number_refuses_non_numbers_with_a_type_error(value):
    with pytest.raises(TypeError, match=r"eps must be a finite number > 0, got"):
        number("eps", value, gt=0.0)


# -- flag -------------------------------------------------------------------------------------------
@pytest.mark.parametrize("value, expected", [(True, True), (False, False), (np.bool_(True), True), (1, True),
                                             (0, False), (np.float32(1.0), True), (0.0, False)])
def test_flag_accepts_booleans_and_zero_or_one(value, expected):
    out = flag("terminated", value)
    assert type(out) is bool and out is expected


@pytest.mark.parametrize("value", ["False", "True", 2, -1, 0.5, None, np.array([1]), float("nan")])
def test_flag_refuses_the_rest_by_name(value):
    with pytest.raises(TypeError, match=r"terminated must be True or False"):
        flag("terminated", value)


# -- finite_vector ----------------------------------------------------------------------------------
@pytest.mark.parametrize("value", [[1.0, 2.0, 3.0], np.arange(3), np.ones((1, 3)), (0, 1e30, -2)])
def test_finite_vector_accepts_dim_finite_entries_as_float32(value):
    out = finite_vector("obs", value, 3)
    assert out.dtype == np.float32 and out.shape == (3,)
    np.testing.assert_array_equal(out, np.asarray(value, dtype=np.float32).reshape(3))


@pytest.mark.filterwarnings("ignore:overflow encountered in cast")
@pytest.mark.parametrize("value, error, message", [
    ([1.0, 2.0], ValueError, r"obs must have 3 elements, got shape \(2,\)"),
    (np.zeros((2, 3)), ValueError, r"obs must have 3 elements, got shape \(2, 3\)"),
    (1.0, ValueError, "obs must have 3 elements"),
    ([0.0, np.nan, 0.0], ValueError, "obs must be finite"), ([0.0, 0.0, -np.inf], ValueError, "obs must be finite"),
    ([0.0, 0.0, 1e39], ValueError, "obs must be finite"),  # overflows float32
    (["a", "b", "c"], TypeError, "obs must be an array of 3 numbers"),
])
def test_finite_vector_refuses_by_name(value, error, message):
    with pytest.raises(error, match=message):
        finite_vector("obs", value, 3)


# -- finite_array -----------------------------------------------------------------------------------
def test_finite_array_flattens_to_float64():
    out = finite_array("td_errors", [[1, 2], [3, 4]])
    assert out.dtype == np.float64 and out.tolist() == [1.0, 2.0, 3.0, 4.0]
    assert finite_array("td_errors", [], size=0).shape == (0,)
    assert finite_array("values", [0.0, 2.0], size=2, ge=0.0, le=2.0).tolist() == [0.0, 2.0]


@pytest.mark.parametrize("value, kwargs, error, message", [
    ([1.0, np.nan], {}, ValueError, "every entry of td_errors must be a finite number, got nan"),
    ([np.inf], {}, ValueError, "td_errors must be a finite number, got inf"),
    ([1.0, -1.0], dict(ge=0.0), ValueError, "td_errors must be a finite number >= 0, got -1.0"),
    ([0.5, 3.5], dict(ge=0.0, le=3.0), ValueError, r"td_errors must be a number in \[0, 3\], got 3.5"),
    ([1.0], dict(size=2), ValueError, r"td_errors must have one entry per index \(2\), got shape \(1,\)"),
    (["x"], {}, TypeError, "td_errors must be an array of numbers"),
    (None, {}, TypeError, "td_errors must be an array of numbers"),
])
def test_finite_array_refuses_by_name(value, kwargs, error, message):
    with pytest.raises(error, match=message):
        finite_array("td_errors", value, **kwargs)


@settings(max_examples=200, deadline=None)
@given(hnp.arrays(np.float64, st.integers(0, 40), elements=st.floats(allow_nan=True, allow_infinity=True)),
       st.one_of(st.none(), st.floats(-10, 10)), st.one_of(st.none(), st.floats(-10, 10)))
def test_finite_array_accepts_exactly_the_finite_entries_within_bounds(x, ge, le):
    ok = np.isfinite(x) & (x >= (-np.inf if ge is None else ge)) & (x <= (np.inf if le is None else le))
    if ok.all():
        np.testing.assert_array_equal(finite_array("x", x, ge=ge, le=le), x)
    else:
        with pytest.raises(ValueError, match="every entry of x must be"):
            finite_array("x", x, ge=ge, le=le)


# -- index_array ------------------------------------------------------------------------------------
@pytest.mark.parametrize("value", [[0, 4], np.array([3], dtype=np.uint8), np.array([[1, 2]], dtype=np.int32), 2])
def test_index_array_accepts_integers_in_range_as_flat_int64(value):
    out = index_array("indices", value, 5)
    assert out.dtype == np.int64 and out.ndim == 1
    np.testing.assert_array_equal(out, np.ravel(value))


def test_index_array_accepts_an_empty_sequence_of_any_dtype():
    for empty in ([], np.zeros(0), np.zeros((0, 2), dtype=np.int32)):
        out = index_array("indices", empty, 0)
        assert out.dtype == np.int64 and out.shape == (0,)


@pytest.mark.parametrize("value", [[0.5], [1.0], [True], np.array([1], dtype=object), ["1"]])
def test_index_array_refuses_non_integers(value):
    with pytest.raises(TypeError, match="indices must be integers, got dtype"):
        index_array("indices", value, 5)


@pytest.mark.parametrize("value", [[5], [-1], [0, 1, 7], [0]])
def test_index_array_refuses_indices_out_of_range_half_open(value):
    upper = 0 if value == [0] else 5
    with pytest.raises(OutOfRangeError, match=rf"indices must lie in \[0, {upper}\), got values from"):
        index_array("indices", value, upper)


def test_out_of_range_is_an_index_error_and_a_value_error_and_names_the_bound():
    for error in (IndexError, ValueError):
        with pytest.raises(error, match=r"indices must lie in \[0, len\(buffer\)\) = \[0, 3\), got values from 0 to 3"):
            index_array("indices", [0, 3], 3, upper_name="len(buffer)")


@settings(max_examples=200, deadline=None)
@given(hnp.arrays(np.int64, st.integers(0, 40), elements=st.integers(-5, 50)), st.integers(0, 45))
def test_index_array_accepts_exactly_the_indices_in_range(idx, upper):
    if np.all((idx >= 0) & (idx < upper)):
        np.testing.assert_array_equal(index_array("i", idx, upper), idx)
    else:
        with pytest.raises(OutOfRangeError, match=r"i must lie in"):
            index_array("i", idx, upper)


# -- integer, choice, strict_flag (the config's checks) ----------------------------------------------
@pytest.mark.parametrize("value", [0, 5, 10, np.int64(7)])
def test_integer_accepts_integers_in_range(value):
    out = integer("seed", value, 0, 10)
    assert type(out) is int and out == value


@pytest.mark.parametrize("value", [-1, 11, 2.0, "3", None, True, np.bool_(False)])
def test_integer_refuses_the_rest_by_name(value):
    with pytest.raises(ValueError, match=r"seed must be an integer in \[0, 10\], got"):
        integer("seed", value, 0, 10)


def test_choice_names_the_allowed_values():
    assert choice("algo", "ddpg", ("ddpg", "ddpg_per")) == "ddpg"
    with pytest.raises(ValueError, match=r"algo must be one of \['ddpg', 'ddpg_per'\], got 'td3'"):
        choice("algo", "td3", ("ddpg", "ddpg_per"))


@pytest.mark.parametrize("value", [1, 0, np.bool_(True), "yes", None])
def test_strict_flag_takes_only_true_or_false(value):
    assert strict_flag("batch_norm", True) is True and strict_flag("batch_norm", False) is False
    with pytest.raises(TypeError, match="batch_norm must be True or False, got"):
        strict_flag("batch_norm", value)
