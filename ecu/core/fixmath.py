"""Fixed-point arithmetic primitives for the ECU core: the one place for saturation,
rounding, wrapping, multiplication, division and square root (like a CMSIS header).

Conventions (see docs/firmware.md):
- Python ints stand for machine words; a helper applied at every store is the register.
- Formats: ``Qm.n`` is a signed word of ``1 + m + n`` bits (TI notation, sign not counted),
  so Q15 = Q0.15 = int16, Q31 = int32, Q4.11 = int16 accelerometer counts.
- Rounding: round half up, ``(x + 2**(n-1)) >> n``; ``>>`` on a negative value floors, as an
  arithmetic shift on an MCU does. Truncation is ``x >> n`` and is named as such.
- Saturation is counted: every saturating helper takes an optional :class:`SatCounter` and
  bumps it when it clips. Wrapping helpers (``wrap_*``) are for counters and hashes only.
"""

from __future__ import annotations

Q15_MAX = 0x7FFF
Q15_MIN = -0x8000
Q31_MAX = 0x7FFFFFFF
Q31_MIN = -0x80000000
S64_MAX = 0x7FFFFFFFFFFFFFFF
S64_MIN = -0x8000000000000000
U8_MAX = 0xFF
U16_MAX = 0xFFFF
U32_MAX = 0xFFFFFFFF

#: Iterations of the shift-subtract divider (one per quotient bit): fixed, data independent.
UDIV_ITERATIONS = 32
#: Iterations of the bitwise integer square root of a 64-bit value (one per result bit).
ISQRT_ITERATIONS = 32


class SatCounter:
    """Sticky saturation counter, itself saturating at ``limit`` (default 255, the
    DAMPER_STATUS SATURATION_COUNT field): it never wraps back to a small number.

    ``count_u16`` holds the count; ``clear()`` is the only way down.
    """

    __slots__ = ("count_u16", "limit")

    def __init__(self, limit: int = U8_MAX) -> None:
        if not 1 <= limit <= U16_MAX:
            raise ValueError(f"SatCounter limit must be in 1..{U16_MAX}, got {limit}")
        self.limit = limit
        self.count_u16 = 0

    def hit(self) -> None:
        """Record one saturation event (saturating increment)."""
        if self.count_u16 < self.limit:
            self.count_u16 += 1

    def clear(self) -> None:
        self.count_u16 = 0

    @property
    def count(self) -> int:
        return self.count_u16

    def __repr__(self) -> str:
        return f"SatCounter(count={self.count_u16}, limit={self.limit})"


def ssat(x: int, bits: int, counter: SatCounter | None = None) -> int:
    """Signed saturation to a ``bits``-bit two's-complement word (ARM ``SSAT``).

    Scaling and overflow: returns ``x`` unchanged when ``-2**(bits-1) <= x < 2**(bits-1)``,
    else the nearest bound; each clip bumps ``counter``. Never wraps.
    """
    if bits < 1 or bits > 64:
        raise ValueError(f"ssat width must be 1..64 bits, got {bits}")
    hi = (1 << (bits - 1)) - 1
    lo = -(1 << (bits - 1))
    if x > hi:
        if counter is not None:
            counter.hit()
        return hi
    if x < lo:
        if counter is not None:
            counter.hit()
        return lo
    return x


def usat(x: int, bits: int, counter: SatCounter | None = None) -> int:
    """Unsigned saturation to ``0 .. 2**bits - 1`` (ARM ``USAT``).

    Scaling and overflow: negative values give 0, large values the maximum; clips counted.
    """
    if bits < 1 or bits > 64:
        raise ValueError(f"usat width must be 1..64 bits, got {bits}")
    hi = (1 << bits) - 1
    if x > hi:
        if counter is not None:
            counter.hit()
        return hi
    if x < 0:
        if counter is not None:
            counter.hit()
        return 0
    return x


def sat_q15(x: int, counter: SatCounter | None = None) -> int:
    """Saturate to Q15 / int16 (-32768 .. 32767). Scaling and overflow: clips, counted."""
    return ssat(x, 16, counter)


def sat_q31(x: int, counter: SatCounter | None = None) -> int:
    """Saturate to Q31 / int32. Scaling and overflow: clips, counted."""
    return ssat(x, 32, counter)


def sat_s16(x: int, counter: SatCounter | None = None) -> int:
    """Saturate to int16 (same word as Q15, for integer quantities)."""
    return ssat(x, 16, counter)


def sat_s32(x: int, counter: SatCounter | None = None) -> int:
    """Saturate to int32 (same word as Q31, for integer quantities)."""
    return ssat(x, 32, counter)


def sat_s64(x: int, counter: SatCounter | None = None) -> int:
    """Saturate to int64: the accumulator register. Scaling and overflow: clips, counted."""
    return ssat(x, 64, counter)


def sat_u8(x: int, counter: SatCounter | None = None) -> int:
    """Saturate to 0..255 (e.g. a CAN byte field)."""
    return usat(x, 8, counter)


def sat_u16(x: int, counter: SatCounter | None = None) -> int:
    """Saturate to 0..65535."""
    return usat(x, 16, counter)


def wrap_s32(x: int) -> int:
    """Two's-complement wrap to int32 (what a C ``int32_t`` add does on overflow).

    Scaling and overflow: modular, never saturates; use only where wrapping is intended.
    """
    return ((x + 0x80000000) & U32_MAX) - 0x80000000


def wrap_s16(x: int) -> int:
    """Two's-complement wrap to int16."""
    return ((x + 0x8000) & U16_MAX) - 0x8000


def wrap_u16(x: int) -> int:
    """Modulo-65536 wrap (e.g. SAMPLE_TICK)."""
    return x & U16_MAX


def wrap_u8(x: int) -> int:
    """Modulo-256 wrap (e.g. E2E data IDs, CRC bytes)."""
    return x & U8_MAX


def hp1_cascade(st: list[int], n: int, x: int, k: int, half: int,
                counter: SatCounter | None = None) -> int:
    """``n`` cascaded first-order high-passes ``y = y - (y >> k) + x - x_prev`` (rounded
    shift, ``half = 2**(k-1)``), int32.

    ``st`` = [x_prev, y0 .. y(n-1)]: a stage's previous input is the previous stage's
    previous (stored) output, so n + 1 words hold the cascade. Scaling: unit gain above the
    corner, <= 2 per stage on steps; stores saturate to int32 (counted).
    """
    xp = st[0]
    st[0] = x
    i = 1
    while i <= n:
        y_old = st[i]
        y = y_old - ((y_old + half) >> k) + x - xp
        if y > Q31_MAX or y < Q31_MIN:
            y = sat_q31(y, counter)
        st[i] = y
        xp = y_old
        x = y
        i += 1
    return x


def rshift_round(x: int, n: int) -> int:
    """Arithmetic right shift by ``n`` with round half up: ``(x + 2**(n-1)) >> n``.

    Equals ``floor(x / 2**n + 1/2)`` for every integer ``x`` (negative too: -3 >> 1 rounds to
    -1, -1 >> 1 rounds to 0). ``n == 0`` returns ``x``.

    Scaling and overflow: the result magnitude is at most ``|x| / 2**n + 1``; no saturation
    here, store it through a ``sat_*`` helper.
    """
    if n < 0 or n > 63:
        raise ValueError(f"rshift_round shift must be 0..63, got {n}")
    if n == 0:
        return x
    return (x + (1 << (n - 1))) >> n


def lshift_sat(x: int, n: int, bits: int, counter: SatCounter | None = None) -> int:
    """Left shift by ``n`` saturated to ``bits`` (ARM ``QADD``-style scaling up).

    Scaling and overflow: exact when the result fits, else clipped and counted.
    """
    if n < 0 or n > 63:
        raise ValueError(f"lshift_sat shift must be 0..63, got {n}")
    return ssat(x << n, bits, counter)


def add_sat(a: int, b: int, bits: int, counter: SatCounter | None = None) -> int:
    """Saturating add in a ``bits``-wide word (ARM ``QADD``/``QADD16``)."""
    return ssat(a + b, bits, counter)


def sub_sat(a: int, b: int, bits: int, counter: SatCounter | None = None) -> int:
    """Saturating subtract in a ``bits``-wide word (ARM ``QSUB``)."""
    return ssat(a - b, bits, counter)


def abs_sat(x: int, bits: int, counter: SatCounter | None = None) -> int:
    """Saturating absolute value: ``|min|`` clips to ``max`` (ARM ``arm_abs_q15`` style)."""
    return ssat(-x if x < 0 else x, bits, counter)


def mul_q15(a_q15: int, b_q15: int, counter: SatCounter | None = None) -> int:
    """Q15 x Q15 -> Q15 with rounding: ``sat_q15((a*b + 2**14) >> 15)``.

    The Q30 product is exact in 32 bits; the only overflowing case is -1 x -1, which
    saturates to 32767 (counted).
    """
    return ssat((a_q15 * b_q15 + (1 << 14)) >> 15, 16, counter)


def mul_q31(a_q31: int, b_q31: int, counter: SatCounter | None = None) -> int:
    """Q31 x Q31 -> Q31 with rounding: ``sat_q31((a*b + 2**30) >> 31)``.

    The Q62 product is exact in 64 bits; only -1 x -1 overflows and saturates (counted).
    """
    return ssat((a_q31 * b_q31 + (1 << 30)) >> 31, 32, counter)


def mul_shift(a: int, b: int, shift: int, bits: int, counter: SatCounter | None = None) -> int:
    """General fixed-point multiply: ``ssat(rshift_round(a * b, shift), bits)``.

    For mixed formats: Qa.x * Qb.y -> result with ``x + y - shift`` fraction bits.
    Scaling and overflow: the product must fit int64 (operands of at most 32 bits each);
    the result is rounded half up, then saturated to ``bits`` (counted).
    """
    return ssat(rshift_round(a * b, shift), bits, counter)


def mul_s64_sat(a_s64: int, b_s64: int, counter: SatCounter | None = None) -> int:
    """64 x 64 -> 64-bit multiply, saturating: ``ssat(a * b, 64)``.

    Scaling and overflow: the exact product where it fits int64, else the bound with its
    sign (counted). On an MCU: the bit lengths of ``|a|`` and ``|b|`` (two CLZ) decide all
    but the borderline case, which a 64 x 64 -> 128 multiply (or ``|a| > MAX / |b|``)
    settles; c/shockbench_fixmath.h ``sb_mul_s64_sat``.
    """
    return ssat(a_s64 * b_s64, 64, counter)


def mac_s64(acc_s64: int, a: int, b: int, counter: SatCounter | None = None) -> int:
    """Multiply-accumulate into a 64-bit accumulator, saturating (``__SMLALD`` + check).

    Scaling and overflow: ``acc + a*b`` clipped to int64 (counted). A full-scale Q31 x Q31
    product is 2**62, so only a few fit: scale 32-bit operands down before long sums.
    """
    return ssat(acc_s64 + a * b, 64, counter)


def clz32(x: int) -> int:
    """Count leading zeros of an unsigned 32-bit value (ARM ``CLZ``); ``clz32(0) == 32``."""
    if x < 0 or x > U32_MAX:
        raise ValueError(f"clz32 needs a value in 0..2**32-1, got {x}")
    n = 0
    probe = 1 << 31
    # Bounded: at most 32 iterations, as the hardware instruction is one cycle.
    while n < 32 and not (x & probe):
        n += 1
        probe >>= 1
    return n


def udiv_frac(num_u32: int, den_u32: int, frac_bits: int) -> int:
    """Unsigned restoring division, ``floor(num * 2**frac_bits / den)``, by shift-subtract.

    Exactly ``UDIV_ITERATIONS`` (32) iterations of compare/subtract/shift whatever the data:
    off the per-sample path (window ends), as the cost is ~100 cycles on a Cortex-M0.
    ``num_u32`` and ``den_u32`` are unsigned 32-bit, ``den_u32 > 0``, ``0 <= frac_bits <= 31``.

    Scaling and overflow: the quotient is held in 32 bits; if the true quotient needs more,
    the result is ``U32_MAX`` (saturated). Division by zero raises ``ValueError`` (a caller
    bug, never a data event: guard the denominator).
    """
    if den_u32 <= 0 or den_u32 > U32_MAX:
        raise ValueError(f"udiv_frac denominator must be 1..2**32-1, got {den_u32}")
    if num_u32 < 0 or num_u32 > U32_MAX:
        raise ValueError(f"udiv_frac numerator must be 0..2**32-1, got {num_u32}")
    if frac_bits < 0 or frac_bits > 31:
        raise ValueError(f"udiv_frac frac_bits must be 0..31, got {frac_bits}")
    dividend = num_u32 << frac_bits  # up to 63 bits
    # Quotient bits above bit 31 mean overflow: test once instead of running 64 iterations.
    if (dividend >> 32) >= den_u32:
        return U32_MAX
    rem = dividend >> 32
    quo = 0
    i = 0
    while i < UDIV_ITERATIONS:
        bit = (dividend >> (31 - i)) & 1
        rem = (rem << 1) | bit
        quo <<= 1
        if rem >= den_u32:
            rem -= den_u32
            quo |= 1
        i += 1
    return quo


def div_sat(
    num: int, den: int, frac_bits: int, bits: int, counter: SatCounter | None = None
) -> int:
    """Signed ``num / den`` with ``frac_bits`` fraction bits, rounded half away from zero,
    saturated to ``bits``: the normalised-division helper for window-end ratios.

    Operands are signed 32-bit; ``den != 0``. Built on :func:`udiv_frac` (32 iterations, plus
    one for the rounding bit).

    Scaling and overflow: the magnitude ``|num| * 2**frac_bits / |den|`` is computed with one
    extra bit and rounded; results beyond ``bits`` clip (counted). ``den == 0`` clips to the
    bound with the sign of ``num`` (0/0 gives 0), counted, so a bad window never crashes.
    """
    if not -(1 << 31) <= num <= Q31_MAX or not -(1 << 31) <= den <= Q31_MAX:
        raise ValueError(f"div_sat operands must be int32, got {num}, {den}")
    if frac_bits < 0 or frac_bits > 30:
        raise ValueError(f"div_sat frac_bits must be 0..30, got {frac_bits}")
    if bits < 2 or bits > 32:
        raise ValueError(f"div_sat result width must be 2..32 bits, got {bits}")
    if den == 0:
        if num == 0:
            return 0
        if counter is not None:
            counter.hit()
        return ssat(S64_MAX if num > 0 else S64_MIN, bits)
    neg = (num < 0) != (den < 0)
    n_abs = -num if num < 0 else num
    d_abs = -den if den < 0 else den
    q2 = udiv_frac(n_abs, d_abs, frac_bits + 1)  # one extra bit for rounding
    if q2 == U32_MAX:
        if counter is not None:
            counter.hit()
        return ssat(-S64_MAX if neg else S64_MAX, bits)
    mag = (q2 + 1) >> 1
    return ssat(-mag if neg else mag, bits, counter)


def isqrt_u64(x: int) -> int:
    """Integer square root ``floor(sqrt(x))`` of an unsigned 64-bit value (for rms).

    Bitwise method, exactly ``ISQRT_ITERATIONS`` (32) iterations, result fits u32.
    Scaling and overflow: exact floor for every ``0 <= x < 2**64``; a negative or wider
    input raises ``ValueError`` (caller bug: a sum of squares is never negative).
    """
    if x < 0 or x > (1 << 64) - 1:
        raise ValueError(f"isqrt_u64 needs a value in 0..2**64-1, got {x}")
    res = 0
    bit = 1 << 62
    rem = x
    i = 0
    while i < ISQRT_ITERATIONS:
        trial = res + bit
        res >>= 1
        if rem >= trial:
            rem -= trial
            res += bit
        bit >>= 2
        i += 1
    return res


def isqrt_round_u64(x: int) -> int:
    """``sqrt(x)`` rounded to nearest (ties cannot occur for integers): floor root plus one
    when ``x - r*r > r``. Scaling and overflow: as :func:`isqrt_u64`; result <= 2**32."""
    r = isqrt_u64(x)
    return r + 1 if x - r * r > r else r


def check_width(value: int, bits: int, signed: bool = True, name: str = "value") -> int:
    """Store guard: return ``value`` if it fits the declared word, else raise ``OverflowError``.

    The firmware analogue of a debug-build assert at a store; used by ``ecu.core.debug``.
    """
    if signed:
        lo = -(1 << (bits - 1))
        hi = (1 << (bits - 1)) - 1
    else:
        lo = 0
        hi = (1 << bits) - 1
    if value < lo or value > hi:
        kind = "s" if signed else "u"
        raise OverflowError(f"{name}={value} does not fit {kind}{bits} [{lo}, {hi}]")
    return value
