"""Python's ``repr`` of many floats at once, through Arrow's C++ formatter.

``repr(x)`` of a float is the shortest decimal string that reads back as ``x``
(the closest to ``x`` of those), written positionally for ``1e-4 <= |x| < 1e16``
(``0.0001``, ``123.5``, ``1.0``) and in scientific notation with at least two
exponent digits otherwise (``1e-05``, ``2.5e+16``). Arrow's cast of float64 to
string (double-conversion's shortest mode) gives the same digits, and switches
notation elsewhere. Measured against ``repr`` over every binary exponent
(tests/test_io_reprfmt.py), the two differ only in:

==========================  =========================  ====================
``|x|``                     Arrow                      ``repr``
==========================  =========================  ====================
integral, ``< 1e10``        ``100``, ``-0``            ``100.0``, ``-0.0``
``[1e-6, 1e-4)``            ``0.0000123``              ``1.23e-05``
``[1e-9, 1e-6)``            ``1.5e-7``                 ``1.5e-07``
``[1e10, 1e16)``            ``1.25e+10``               ``12500000000.0``
==========================  =========================  ====================

so :func:`repr_strings` takes Arrow's strings and fixes those classes: the first
three with vectorized string operations, the last (rare in trajectories) with
``repr`` itself. The class of ``x`` is decided by comparing ``|x|`` with the
floats ``1e-9``, ``1e-6``, ``1e-4``, ``1e10``, ``1e16``: each is the double nearest
its power of ten, whose shortest string is that power, so a double below one of
them has a shortest string below that power too, and the notation ``repr``
picks by its decimal exponent matches the comparison.
"""

from __future__ import annotations

import numpy as np

# Arrow's positional small values as repr writes them:
# 0.0000ddd -> d.dde-05 and 0.00000ddd -> d.dde-06 (one digit: de-05, de-06)
_SMALL = (
    (r"^(-?)0\.0000([1-9])$", r"\1\2e-05"),
    (r"^(-?)0\.0000([1-9])([0-9]+)$", r"\1\2.\3e-05"),
    (r"^(-?)0\.00000([1-9])$", r"\1\2e-06"),
    (r"^(-?)0\.00000([1-9])([0-9]+)$", r"\1\2.\3e-06"),
)


def repr_strings(x: np.ndarray):
    """``[repr(v) for v in x]`` as an Arrow string array, for a 1-D float64 ``x``."""
    import pyarrow as pa
    import pyarrow.compute as pc

    x = np.ascontiguousarray(x, dtype=np.float64)
    out = pc.cast(pa.array(x), pa.string())
    ax = np.abs(x)
    with np.errstate(invalid="ignore"):
        # Arrow's notation is repr's for 1e-4 <= |x| < 1e10, |x| < 1e-9, |x| >= 1e16
        special = ((ax >= 1e-9) & (ax < 1e-4)) | ((ax >= 1e10) & (ax < 1e16)) | (x == np.trunc(x))
        special &= ax < 1e16
    if not special.any():
        return out
    # fix the few special values apart, then put them back in one pass
    mask = pa.array(special)
    sub, v = pc.filter(out, mask), x[special]
    av = np.abs(v)
    with np.errstate(invalid="ignore"):
        integral = (av < 1e10) & (v == np.trunc(v))
    sub = _fix(sub, integral, lambda s: pc.binary_join_element_wise(s, ".0", ""))
    sub = _fix(sub, (av >= 1e-9) & (av < 1e-6), lambda s: pc.replace_substring(s, "e-", "e-0"))
    sub = _fix(sub, (av >= 1e-6) & (av < 1e-4), _scientific)
    large = (av >= 1e10) & (av < 1e16)
    if large.any():
        values = pa.array([repr(f) for f in v[large].tolist()], pa.string())
        sub = pc.replace_with_mask(sub, pa.array(large), values)
    # one gather from [out, sub] (a third of replace_with_mask's cost, measured)
    index = np.arange(x.size)
    index[special] = x.size + np.arange(v.size)
    return pc.take(pa.concat_arrays([out, sub]), pa.array(index))


def _fix(strings, mask: np.ndarray, how):
    """``strings`` with the entries of ``mask`` replaced by ``how`` of them."""
    import pyarrow as pa
    import pyarrow.compute as pc

    if not mask.any():
        return strings
    m = pa.array(mask)
    return pc.replace_with_mask(strings, m, how(pc.filter(strings, m)))


def _scientific(strings):
    """Arrow's ``0.0000ddd`` / ``0.00000ddd`` as ``repr``'s ``d.dde-05`` / ``d.dde-06``."""
    import pyarrow.compute as pc

    for pattern, replacement in _SMALL:
        strings = pc.replace_substring_regex(strings, pattern, replacement)
    return strings


def csv_block(columns, prefix=None) -> str:
    """Rows of CSV text: the string arrays ``columns`` joined by commas, one line per row.

    ``prefix``: a string array put first on each line (the run), or None. The
    values are written as they are (no quoting: numbers, ``true``, ``false``), by
    Arrow's CSV writer (faster than ``binary_join_element_wise``, measured).
    """
    import pyarrow as pa
    import pyarrow.csv as pcsv

    cols = list(columns) if prefix is None else [prefix, *columns]
    n = len(cols[0])
    if n == 0:
        return ""
    table = pa.table({f"c{k}": c for k, c in enumerate(cols)})
    sink = pa.BufferOutputStream()
    options = pcsv.WriteOptions(include_header=False, batch_size=n, quoting_style="none")
    pcsv.write_csv(table, sink, options)
    return sink.getvalue().to_pybytes().decode("ascii")
