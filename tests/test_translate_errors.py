"""Outside the subset, the translator refuses with an error that names the function, the line and the construct.

One case per class of refusal. Each offending line is marked ``# <-`` in the source below; the error must give
that file line, the function's qualified name and an excerpt of the construct, and say why.
"""

from __future__ import annotations

import inspect
import math

import numba
import numpy as np
import pytest

from gripforce.codegen.translate import TranslateError, translate

F, I = numba.float64, numba.int64
A = numba.types.Array(numba.float64, 1, "C")
A2 = numba.types.Array(numba.float64, 2, "C")
A_STRIDED = numba.types.Array(numba.float64, 1, "A")
A32 = numba.types.Array(numba.float32, 1, "C")
_LIST = [1.0, 2.0]
_MIXED = (1, 2.5)
_FLOATS = (1.0, 2.0)
_BIG = 2**70


def plain_helper(x):
    return x


@numba.njit
def _writes(a):
    a[0] = 1.0
    return a[1]


@numba.njit
def _recursive(n):  # <-
    return 1 if n <= 0 else n * _recursive(n - 1)


@numba.njit
def _pair(x):
    return x, x


# --- statements ------------------------------------------------------------------------------------------
def s_with(x):
    with open("f"):  # <-
        pass
    return x


def s_try(x):
    try:  # <-
        x = 1.0 / x
    except ZeroDivisionError:
        x = 0.0
    return x


def s_raise(x):
    if x < 0.0:
        raise ValueError("negative")  # <-
    return x


def s_assert(x):
    assert x > 0.0  # <-
    return x


def s_del(x):
    y = x
    del y  # <-
    return x


def s_global(x):
    global _LIST  # <-
    return x


def s_import(x):
    import math as m  # <-

    return m.sqrt(x)


def s_nested_def(x):
    def inner(y):  # <-
        return y

    return x


def s_for_iterable(a):
    acc = 0.0
    for v in a:  # <-
        acc += v
    return acc


def s_for_else(x):
    for _ in range(3):  # <-
        x += 1.0
    else:
        x = 0.0
    return x


def s_while_else(x):
    while x > 1.0:  # <-
        x = x / 2.0
    else:
        x = 0.0
    return x


def s_range_step(x, n):
    for i in range(0, 10, n):  # <-
        x += i
    return x


def s_range_zero_step(x):
    for i in range(0, 10, 0):  # <-
        x += i
    return x


def s_useless_expr(x):
    x + 1.0  # <-
    return x


def s_math_statement(x):
    math.sqrt(x)  # <-
    return x


def s_tuple_shape(x):
    a, b = x, x, x  # <-
    return a + b


def s_nested_tuple_target(x):
    (a, b), c = _pair(x), x  # <-
    return a + b + c


# --- expressions -----------------------------------------------------------------------------------------
def e_lambda(x):
    f = lambda y: y  # noqa: E731  # <-
    return f(x)


def e_list(x):
    v = [x, x]  # <-
    return v[0]


def e_dict(x):
    d = {"a": x}  # <-
    return d["a"]


def e_comprehension(x):
    return sum([x * i for i in range(3)])  # <-


def e_fstring(x):
    s = f"{x}"  # <-
    return s


def e_string(x):
    s = "text"  # <-
    return s


def e_slice(a):
    b = a[1:3]  # <-
    return b[0]


def e_is(x):
    return x is None  # <-


def e_in(x, n):
    return n in (1, 2)  # <-


def e_walrus(x):
    if (y := x * 2.0) > 1.0:  # <-
        return y
    return x


def e_and_value(x, y):
    return x and y  # <-


def e_method(x):
    return x.conjugate()  # <-


def e_numpy_array(x):
    v = np.empty(3)  # <-
    return v[0]


def e_plain_python_call(x):
    return plain_helper(x)  # <-


def e_builtin_keyword(x):
    return max(x, 1.0, key=abs)  # <-


def e_range_value(n):
    r = range(n)  # <-
    return r[0]


def e_min_one_arg(x):
    return min(x)  # <-


def e_unknown_name(x):
    return x + undefined_name  # noqa: F821  # <-


def e_big_literal(x):
    return x + 1180591620717411303424  # <-


def e_big_global(x):
    return x + _BIG  # <-


def e_list_global(x):
    return x + _LIST[0]  # <-


def e_mixed_tuple_global(x):
    return x + _MIXED[0]  # <-


def e_const_zero_div(n):
    return n // 0  # <-


def e_shift_count(n):
    return n << 64  # <-


def e_impure_in_expression(a):
    return a[0] + _writes(a)  # <-


def e_negative_pointer_index(a):
    return a[-1]  # <-


def e_pointer_shape(a):
    return a.shape[0]  # <-


def e_pointer_len(a):
    return len(a)  # <-


def e_float_index(a, x):
    return a[x]  # <-


# --- types and names -------------------------------------------------------------------------------------
def t_mixed_variable(x):
    k = 0
    k = x  # <-
    return k


def t_int_division_assign(n):
    m = n
    m /= 2  # <-
    return m


def t_array_variable(a):
    b = a  # <-
    return b[0]


def t_rebind_array_param(a):  # <-
    a = 1.0
    return a


def t_tuple_to_name(x):
    t = _pair(x)  # <-
    return t[0]


def t_self_defined(x):
    y = y + x  # noqa: F821, F841  # <-
    return x


def t_return_none_sometimes(x):  # <-
    if x > 0.0:
        return x
    return None


def t_no_return_on_some_paths(x):  # <-
    if x > 0.0:
        return x


def t_2d_param(a):  # <-
    return a[0, 0]


def t_strided_param(a):  # <-
    return a[0]


def t_float32_param(a):  # <-
    return a[0]


def t_complex_param(z):  # <-
    return z


def t_recursion(n):
    return _recursive(n)


def t_assign_constant(x):
    _FLOATS[0] = x  # <-
    return x


CASES = [
    (s_with, (F,), "with open", "a with statement is not in the subset"),
    (s_try, (F,), "try", "try/except"),
    (s_raise, (F,), "raise ValueError", "C has no exceptions"),
    (s_assert, (F,), "assert x > 0.0", "C has no exceptions"),
    (s_del, (F,), "del y", "del is not in the subset"),
    (s_global, (F,), "global _LIST", "global is not in the subset"),
    (s_import, (F,), "import math as m", "import is not in the subset"),
    (s_nested_def, (F,), "def inner(y)", "a nested function"),
    (s_for_iterable, (A,), "for v in a", r"only `for name in range\(start, stop\[, step\]\)`"),
    (s_for_else, (F,), "for ... else", "for ... else is not in the subset"),
    (s_while_else, (F,), "while ... else", "while ... else is not in the subset"),
    (s_range_step, (F, I), "range(0, 10, n)", "non-zero integer constant"),
    (s_range_zero_step, (F,), "range(0, 10, 0)", "non-zero integer constant"),
    (s_useless_expr, (F,), "x + 1.0", "without effect"),
    (s_math_statement, (F,), "math.sqrt(x)", "has no effect"),
    (s_tuple_shape, (F,), "x, x, x", "assigns 3 values to 2 targets"),
    (s_nested_tuple_target, (F,), "(a, b), c", "nested tuple targets"),
    (e_lambda, (F,), "lambda y: y", "a lambda is not in the subset"),
    (e_list, (F,), "[x, x]", "a list is not in the subset"),
    (e_dict, (F,), '{"a": x}', "a dict is not in the subset"),
    (e_comprehension, (F,), "[x * i for i in range(3)]", "a list comprehension"),
    (e_fstring, (F,), 'f"{x}"', "an f-string"),
    (e_string, (F,), '"text"', "str constants are not in the subset"),
    (e_slice, (A,), "a[1:3]", "slices are not in the subset"),
    (e_is, (F,), "x is None", "comparison `is` is not in the subset"),
    (e_in, (F, I), "n in (1, 2)", "comparison `in` is not in the subset"),
    (e_walrus, (F,), "y := x * 2.0", r"an assignment expression \(:=\)"),
    (e_and_value, (F, F), "x and y", "Python returns one of the operands"),
    (e_method, (F,), "x.conjugate", "attribute 'conjugate' of float64 is not in the subset"),
    (e_numpy_array, (F,), "np.empty(3)", "calls empty, which is not in the subset"),
    (e_plain_python_call, (F,), "plain_helper(x)", "a plain Python function; numba calls only njit functions"),
    (e_builtin_keyword, (F,), "max(x, 1.0, key=abs)", "keyword arguments are only accepted by njit functions"),
    (e_range_value, (I,), "range(n)", "only accepted as the iterable of a for loop"),
    (e_min_one_arg, (F,), "min(x)", "at least two numbers"),
    (e_unknown_name, (F,), "undefined_name", "name 'undefined_name' is not defined"),
    (e_big_literal, (F,), "1180591620717411303424", "outside the int64 range"),
    (e_big_global, (F,), "_BIG", "outside the int64 range"),
    (e_list_global, (F,), "_LIST", "is a list, not a number"),
    (e_mixed_tuple_global, (F,), "_MIXED", "not a non-empty 1-D tuple or array of floats or of integers"),
    (e_const_zero_div, (I,), "n // 0", "divides by the constant zero .numba raises ZeroDivisionError"),
    (e_shift_count, (I,), "n << 64", "shift count 64 is outside 0..63"),
    (e_impure_in_expression, (A,), "a[0] + _writes(a)", "writes to its array or record arguments"),
    (e_negative_pointer_index, (A,), "-1", "whose length C does not know"),
    (e_pointer_shape, (A,), "a.shape", "the length of an array parameter is not known in C"),
    (e_pointer_len, (A,), "len(a)", r"len\(\) is known in C only for record sub-arrays"),
    (e_float_index, (A, F), "x", "an index must be an integer, not float64"),
    (t_mixed_variable, (F,), "k = x", "assigns float64 to 'k', which holds int64 elsewhere"),
    (t_int_division_assign, (I,), "m /= 2", "assigns float64 to 'm', which holds int64 elsewhere"),
    (t_array_variable, (A,), "a", "arrays and records are only parameters"),
    (t_rebind_array_param, (A,), "def t_rebind_array_param(...)", "rebinds the array or record parameter 'a'"),
    (t_tuple_to_name, (F,), "_pair(x)", r"assigns a tuple to one name; unpack it"),
    (t_self_defined, (F,), "y", "variable 'y' is read before it is assigned"),
    (t_return_none_sometimes, (F,), "def t_return_none_sometimes(...)", "returns a value on some paths and None"),
    (t_no_return_on_some_paths, (F,), "def t_no_return_on_some_paths(...)", "may end without a return"),
    (t_2d_param, (A2,), "def t_2d_param(...)", "parameter 'a' has type array\\(float64, 2d, C\\)"),
    (t_strided_param, (A_STRIDED,), "def t_strided_param(...)", "1-D C-contiguous arrays"),
    (t_float32_param, (A32,), "def t_float32_param(...)", "parameter 'a' has type array\\(float32"),
    (t_complex_param, (numba.complex128,), "def t_complex_param(...)", "parameter 'z' has type complex128"),
    (_recursive, (I,), "def _recursive(...)", "is recursive; recursion is not in the subset"),
    (t_assign_constant, (F,), "_FLOATS[0]", "assigns to a module-level constant"),
]


def _marked_line(fn) -> int:
    lines, start = inspect.getsourcelines(getattr(fn, "py_func", fn))
    return start + next(i for i, line in enumerate(lines) if "# <-" in line)


@pytest.mark.parametrize(("fn", "sig", "construct", "reason"), CASES, ids=[c[0].__name__ for c in CASES])
def test_refused_with_function_line_and_construct(fn, sig, construct, reason):
    entry = t_recursion if fn is _recursive else fn
    with pytest.raises(TranslateError, match=reason) as info:
        translate(entry, [sig] if entry is not t_recursion else [(I,)])
    err = info.value
    py = getattr(fn, "py_func", fn)
    assert err.function == f"{py.__module__}.{py.__qualname__}"
    assert err.line == _marked_line(fn)
    assert construct in err.construct, err.construct
    assert err.function in str(err) and f"line {err.line}" in str(err)


@numba.njit(fastmath=True)
def _fast(x):  # <-
    return x * 2.0 + 1.0


def test_fastmath_is_refused():
    with pytest.raises(TranslateError, match="compiled with fastmath") as info:
        translate(_fast, [(F,)])
    assert info.value.line == _marked_line(_fast) and info.value.function.endswith("._fast")


def test_record_field_of_unsupported_type():
    dt = np.dtype([("x", "f8"), ("n", "i4")], align=True)

    def f(r):  # <-
        return r.x

    with pytest.raises(TranslateError, match="record field 'n' has type int32"):
        translate(f, [(numba.typeof(np.zeros(1, dt)[0]),)])


def test_unknown_record_field():
    dt = np.dtype([("x", "f8")])

    def f(r):
        return r.y  # <-

    with pytest.raises(TranslateError, match=r"the record has no field 'y' \(fields: x\)") as info:
        translate(f, [(numba.typeof(np.zeros(1, dt)[0]),)])
    assert info.value.line == _marked_line(f)


def test_whole_subarray_assignment():
    dt = np.dtype([("v", "f8", (3,))])

    def f(r, x):
        r.v = x  # <-
        return x

    with pytest.raises(TranslateError, match="assigns to a whole sub-array or record"):
        translate(f, [(numba.typeof(np.zeros(1, dt)[0]), F)])


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"precision": "half"}, "precision 'half' is not one of double, float"),
    ({"prefix": "9x"}, "prefix '9x' is not the start of a C identifier"),
    ({"prefix": "a-b"}, "prefix 'a-b' is not the start of a C identifier"),
])
def test_bad_options(kwargs, match):
    with pytest.raises(TranslateError, match=match):
        translate(s_with, [(F,)], **kwargs)


def test_signatures_are_required_where_they_are_not_known():
    with pytest.raises(TranslateError, match="plain Python function: pass its argument types"):
        translate(plain_helper)

    @numba.njit
    def twice(x):
        return x

    twice(1.0)
    twice(1)
    with pytest.raises(TranslateError, match="has 2 compiled signatures"):
        translate(twice)
    with pytest.raises(TranslateError, match="1 signatures for 2 functions"):
        translate([twice, twice], [(F,)])
    with pytest.raises(TranslateError, match="must be a tuple of numba types"):
        translate(twice, ["float64(float64)"])
    with pytest.raises(TranslateError, match="has 1 parameters, the signature 2"):
        translate(twice, [(F, F)])
