"""CSV rows of float64 in Python's ``repr``, compiled: Ryu's shortest digits, repr's layout.

``repr(x)`` of a float is the shortest decimal ``D * 10**e`` that reads back as
``x`` (of those, the closest to ``x``), written positionally when its leading
digit's exponent ``X = e + len(D) - 1`` is in ``-4 <= X < 16`` (``0.0001``,
``123.5``, ``1.0``) and as ``d.ddde±XX`` otherwise (``1e-05``, ``2.5e+16``);
``nan``, ``inf``, ``-inf``, ``-0.0``.

The digits come from Ryu (Ulf Adams, "Ryū: fast float-to-string conversion",
PLDI 2018; the reference implementation's ``d2s.c``): with ``x = m2 * 2**e2``,
the interval of decimals that round to ``x`` is ``[4 m2 - 1 - s, 4 m2 + 2] *
2**(e2 - 2)`` (``s`` 1 but at a power of two, where the gap below is half), scaled
by ``10**-q`` through 125-bit tables of ``5**q`` and ``2**k / 5**q``
(:func:`pow5_tables`), and digits are removed while both ends differ; ties
round to even. The 128-bit products are LLVM's (:func:`mul_shift`).

:func:`csv_rows` writes whole blocks of rows (an optional integer first column,
then the floats, comma separated, one line per row) into one byte buffer:
several times faster than ``repr`` one value at a time, and than Arrow's cast
plus the fix-ups of :mod:`dmpctl.io.reprfmt` (bench/bench_outputs.py).
Checked against ``repr`` on every binary exponent, both sides of every power
of ten and random bit patterns (tests/test_io_reprfmt.py).

This module imports numba (the kernels are compiled on first use and cached on
disk): import it inside the functions that need it, never at ``import dmpctl``.
"""

from __future__ import annotations

import numba
import numba.extending
import numpy as np

#: Bits of the table entries (Ryu's ``DOUBLE_POW5_BITCOUNT``, ``..._INV_BITCOUNT``).
POW5_BITS = 125
#: Entries: ``5**i`` for ``i < 326`` (``e2 < 0``), ``2**k / 5**q`` for ``q < 342`` (``e2 >= 0``).
POW5_SIZE, POW5_INV_SIZE = 326, 342
#: Bytes a value takes at most (``-2.2250738585072014e-308``) and its comma.
VALUE_BYTES = 25
#: Bytes an int64 takes at most, and its comma.
INT_BYTES = 21


def pow5_tables() -> tuple[np.ndarray, np.ndarray]:
    """Ryu's tables as (n, 2) uint64 ``[low, high]``: ``5**i`` and ``2**k // 5**q + 1``.

    ``5**i`` is kept to its top :data:`POW5_BITS` bits; the inverse of ``5**q`` is
    ``2**(bits(5**q) - 1 + POW5_BITS) // 5**q + 1`` (exact integers here).
    """
    mask = (1 << 64) - 1
    split = np.empty((POW5_SIZE, 2), np.uint64)
    for i in range(POW5_SIZE):
        p = 5**i
        shift = p.bit_length() - POW5_BITS
        v = p >> shift if shift >= 0 else p << -shift
        split[i] = (v & mask, v >> 64)
    inv = np.empty((POW5_INV_SIZE, 2), np.uint64)
    for q in range(POW5_INV_SIZE):
        p = 5**q
        v = (1 << (p.bit_length() - 1 + POW5_BITS)) // p + 1
        inv[q] = (v & mask, v >> 64)
    return split, inv


jit = numba.njit(cache=True, nogil=True)
u64 = np.uint64
_MANTISSA = u64((1 << 52) - 1)
_POW5, _POW5_INV = pow5_tables()
_PAIRS = np.frombuffer("".join(f"{i:02d}" for i in range(100)).encode(), dtype=np.uint8)
_POW10 = np.array([10**k for k in range(20)], np.uint64)
_NAN, _INF, _ZERO = (np.frombuffer(s, np.uint8) for s in (b"nan", b"inf", b"0.0"))


@numba.extending.intrinsic
def mul_shift(typingctx, m, lo, hi, j):
    """``(m * (hi * 2**64 + lo)) >> j`` for ``m`` < 2**55 and 64 <= ``j`` < 128, in 128 bits.

    Ryu's ``mulShift64``: ``((m * lo) >> 64) + m * hi``, shifted by ``j - 64``
    (LLVM's i128 multiply: two hardware multiplications).
    """
    from llvmlite import ir

    def codegen(context, builder, signature, args):
        i128, i64 = ir.IntType(128), ir.IntType(64)
        m, lo, hi, j = args
        m = builder.zext(m, i128)
        low = builder.lshr(builder.mul(m, builder.zext(lo, i128)), ir.Constant(i128, 64))
        total = builder.add(low, builder.mul(m, builder.zext(hi, i128)))
        shift = builder.zext(builder.sub(j, ir.Constant(j.type, 64)), i128)
        return builder.trunc(builder.lshr(total, shift), i64)

    sig = numba.types.uint64(numba.types.uint64, numba.types.uint64, numba.types.uint64, j)
    return sig, codegen


@jit
def pow5_factor(value):
    count = 0
    while value > u64(0) and value % u64(5) == u64(0):
        value //= u64(5)
        count += 1
    return count


@jit
def pow5_bits(e):
    return ((e * 1217359) >> 19) + 1


@jit
def interval(bits):
    """Ryu's steps 1-3: ``(vr, vp, vm, e10, even, vm_zeros, vr_zeros)`` of a finite non-zero double.

    ``x`` and the ends of its rounding interval, times ``10**-e10``, truncated;
    whether the digits cut off ``vm`` and ``vr`` are all zeros (then ties decide).
    """
    mantissa = bits & _MANTISSA
    exponent = np.int64((bits >> u64(52)) & u64(0x7FF))
    if exponent == 0:
        e2 = 1 - 1023 - 52 - 2
        m2 = mantissa
    else:
        e2 = exponent - 1023 - 52 - 2
        m2 = mantissa | u64(1 << 52)
    even = (m2 & u64(1)) == u64(0)
    mv = u64(4) * m2
    mm_shift = u64(1) if (mantissa != u64(0) or exponent <= 1) else u64(0)
    if e2 >= 0:  # x * 2**k / 5**q
        q = ((e2 * 78913) >> 18) - (1 if e2 > 3 else 0)
        e10 = q
        shift = -e2 + q + POW5_BITS + pow5_bits(q) - 1
        lo, hi = _POW5_INV[q, 0], _POW5_INV[q, 1]
    else:  # x * 5**i / 2**k
        q = ((-e2 * 732923) >> 20) - (1 if -e2 > 1 else 0)
        e10 = q + e2
        i = -e2 - q
        shift = q - (pow5_bits(i) - POW5_BITS)
        lo, hi = _POW5[i, 0], _POW5[i, 1]
    vr = mul_shift(mv, lo, hi, shift)
    vp = mul_shift(mv + u64(2), lo, hi, shift)
    vm = mul_shift(mv - u64(1) - mm_shift, lo, hi, shift)
    vm_zeros = False
    vr_zeros = False
    if e2 >= 0 and q <= 21:
        if mv % u64(5) == u64(0):
            vr_zeros = pow5_factor(mv) >= q
        elif even:
            vm_zeros = pow5_factor(mv - u64(1) - mm_shift) >= q
        elif pow5_factor(mv + u64(2)) >= q:
            vp -= u64(1)
    elif e2 < 0 and q <= 1:
        vr_zeros = True
        if even:
            vm_zeros = mm_shift == u64(1)
        else:
            vp -= u64(1)
    elif e2 < 0 and q < 63:
        vr_zeros = (mv & ((u64(1) << u64(q)) - u64(1))) == u64(0)
    return vr, vp, vm, e10, even, vm_zeros, vr_zeros


@jit
def shortest(bits):
    """Ryu's ``d2d``: (digits, exponent) of the shortest decimal of a finite non-zero double."""
    vr, vp, vm, e10, even, vm_zeros, vr_zeros = interval(bits)
    removed = 0
    last = u64(0)
    ten = u64(10)
    if vm_zeros or vr_zeros:  # rare: trailing zeros decide the rounding
        while vp // ten > vm // ten:
            vm_zeros &= vm % ten == u64(0)
            vr_zeros &= last == u64(0)
            last = vr % ten
            vr //= ten
            vp //= ten
            vm //= ten
            removed += 1
        if vm_zeros:
            while vm % ten == u64(0):
                vr_zeros &= last == u64(0)
                last = vr % ten
                vr //= ten
                vp //= ten
                vm //= ten
                removed += 1
        if vr_zeros and last == u64(5) and vr % u64(2) == u64(0):
            last = u64(4)  # exactly half: round to even
        up = (vr == vm and (not even or not vm_zeros)) or last >= u64(5)
    else:
        up = False
        hundred = u64(100)
        if vp // hundred > vm // hundred:
            up = vr % hundred >= u64(50)
            vr //= hundred
            vp //= hundred
            vm //= hundred
            removed += 2
        while vp // ten > vm // ten:
            up = vr % ten >= u64(5)
            vr //= ten
            vp //= ten
            vm //= ten
            removed += 1
        up = up or vr == vm
    return vr + (u64(1) if up else u64(0)), e10 + removed


@jit
def put_small(buf, end, digits):
    """The digits of ``digits`` < 2**32 ending at ``buf[end - 1]``, two at a time in 32 bits."""
    d = np.uint32(digits)
    while d >= np.uint32(100):
        r = d % np.uint32(100)
        d //= np.uint32(100)
        end -= 2
        buf[end] = _PAIRS[2 * r]
        buf[end + 1] = _PAIRS[2 * r + 1]
    if d >= np.uint32(10):
        buf[end - 2] = _PAIRS[2 * d]
        buf[end - 1] = _PAIRS[2 * d + 1]
    else:
        buf[end - 1] = np.uint8(48) + np.uint8(d)


@jit
def put_eight(buf, end, low):
    """The 8 digits of ``low`` < 10**8 (zeros first) ending at ``buf[end - 1]``."""
    for _ in range(4):
        r = low % np.uint32(100)
        low //= np.uint32(100)
        end -= 2
        buf[end] = _PAIRS[2 * r]
        buf[end + 1] = _PAIRS[2 * r + 1]


@jit
def put_digits(buf, pos, digits, n):
    """The ``n`` decimal digits of ``digits`` at ``buf[pos:pos + n]`` (n its digit count)."""
    end = pos + n
    eight = u64(100_000_000)
    while digits >= eight:  # 8 digits at a time in 32 bits
        put_eight(buf, end, np.uint32(digits % eight))
        digits //= eight
        end -= 8
    put_small(buf, end, digits)


@jit
def n_digits(v):
    """Decimal digits of ``v`` (as Ryu's ``decimalLength17``: long ones first)."""
    n = 20
    while n > 1 and v < _POW10[n - 1]:
        n -= 1
    return n


@jit
def put_text(buf, pos, text):
    for c in text:
        buf[pos] = c
        pos += 1
    return pos


@jit
def put_float(buf, pos, bits):
    """``repr`` of the double of bit pattern ``bits`` at ``buf[pos:]``; the position after it."""
    magnitude = bits & ~(u64(1) << u64(63))
    if magnitude > u64(0x7FF) << u64(52):
        return put_text(buf, pos, _NAN)  # repr has no sign for a NaN
    if bits >> u64(63):
        buf[pos] = 45  # -
        pos += 1
    if magnitude == u64(0):
        return put_text(buf, pos, _ZERO)
    if magnitude == u64(0x7FF) << u64(52):
        return put_text(buf, pos, _INF)
    digits, e10 = shortest(bits)
    n = n_digits(digits)
    point = e10 + n - 1  # the leading digit's exponent
    if -4 <= point < 0:  # 0.000ddd
        buf[pos] = 48
        buf[pos + 1] = 46
        pos += 2
        for _ in range(-point - 1):
            buf[pos] = 48
            pos += 1
        put_digits(buf, pos, digits, n)
        return pos + n
    if 0 <= point < 16:  # ddd.ddd, ddd000.0
        if n > point + 1:
            put_digits(buf, pos + 1, digits, n)  # then move the integral part left
            for k in range(point + 1):
                buf[pos + k] = buf[pos + 1 + k]
            buf[pos + point + 1] = 46
            return pos + n + 1
        put_digits(buf, pos, digits, n)
        pos += n
        for _ in range(point + 1 - n):
            buf[pos] = 48
            pos += 1
        buf[pos] = 46
        buf[pos + 1] = 48
        return pos + 2
    put_digits(buf, pos + 1, digits, n)  # d.ddde±XX
    buf[pos] = buf[pos + 1]
    if n > 1:
        buf[pos + 1] = 46
        pos += n + 1
    else:
        pos += 1
    buf[pos] = 101  # e
    buf[pos + 1] = 45 if point < 0 else 43
    a = -point if point < 0 else point
    if a >= 100:
        put_digits(buf, pos + 2, u64(a), 3)
        return pos + 5
    buf[pos + 2] = _PAIRS[2 * a]  # at least two digits: e-05
    buf[pos + 3] = _PAIRS[2 * a + 1]
    return pos + 4


@jit
def put_int(buf, pos, value):
    """``str(value)`` of an int64 (``|value| < 2**63``) at ``buf[pos:]``; the position after it."""
    if value < 0:
        buf[pos] = 45
        pos += 1
        value = -value
    v = u64(value)
    n = n_digits(v)
    put_digits(buf, pos, v, n)
    return pos + n


@jit
def rows(values, first, with_first, buf):
    """Lines ``first[i],values[i, 0],...`` (no ``first`` unless ``with_first``) into buf.

    values : (n_rows, n_cols) uint64, the bit patterns of the doubles
    """
    pos = 0
    for i in range(values.shape[0]):
        if with_first:
            pos = put_int(buf, pos, first[i])
            buf[pos] = 44
            pos += 1
        for j in range(values.shape[1]):
            if j:
                buf[pos] = 44
                pos += 1
            pos = put_float(buf, pos, values[i, j])
        buf[pos] = 10
        pos += 1
    return pos


def csv_rows(values: np.ndarray, first: np.ndarray | None = None) -> bytes:
    """CSV lines of the float64 rows ``values`` (n_rows, n_cols), each value as its ``repr``.

    first : (n_rows,) int64 put first on each line (a run number), or None.
    """
    values = np.ascontiguousarray(values, dtype=np.float64)
    buf = np.empty(buffer_size(*values.shape), np.uint8)
    return buf[: csv_rows_into(buf, values, first)].tobytes()


def buffer_size(n_rows: int, n_cols: int) -> int:
    """Bytes that :func:`csv_rows_into` may write for a block of ``n_rows`` x ``n_cols``."""
    return n_rows * (n_cols * VALUE_BYTES + INT_BYTES + 1)


def csv_rows_into(buf: np.ndarray, values: np.ndarray, first: np.ndarray | None = None) -> int:
    """:func:`csv_rows` into ``buf`` (uint8, at least :func:`buffer_size`); the bytes written."""
    values = np.ascontiguousarray(values, dtype=np.float64)
    n_rows, n_cols = values.shape
    with_first = first is not None
    first = np.ascontiguousarray(np.zeros(0) if first is None else first, dtype=np.int64)
    if with_first and first.shape != (n_rows,):
        raise ValueError(f"first: {first.shape} for {n_rows} rows")
    if buf.dtype != np.uint8 or buf.size < buffer_size(n_rows, n_cols):
        raise ValueError(f"buf: {buf.size} bytes of {buf.dtype}, {n_rows} x {n_cols} values")
    return rows(values.view(np.uint64), first, with_first, buf)
