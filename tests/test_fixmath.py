"""Each "Scaling and overflow" promise of ecu.core.fixmath against exact references
(fractions.Fraction, math.isqrt, numpy int64 arithmetic)."""

from __future__ import annotations

import math
import random
from fractions import Fraction

import numpy as np
import pytest

from ecu.core import fixmath as fx


def _round_half_up(q: Fraction) -> int:
    return math.floor(q + Fraction(1, 2))


def test_ssat_full_scale_saturates_not_wraps_and_counts() -> None:
    c = fx.SatCounter()
    assert fx.sat_q15(32767, c) == 32767
    assert fx.sat_q15(-32768, c) == -32768
    assert c.count == 0
    assert fx.sat_q15(32768, c) == 32767  # wrap would give -32768
    assert fx.sat_q15(-32769, c) == -32768  # wrap would give 32767
    assert fx.sat_q31(1 << 31, c) == (1 << 31) - 1
    assert fx.sat_q31(-(1 << 31) - 5, c) == -(1 << 31)
    assert fx.sat_s64(1 << 70, c) == (1 << 63) - 1
    assert c.count == 5
    assert fx.usat(-1, 8, c) == 0 and fx.usat(256, 8, c) == 255
    assert c.count == 7


@pytest.mark.parametrize("bits", [1, 2, 8, 12, 16, 24, 32, 48, 64])
def test_ssat_matches_numpy_clip(bits: int) -> None:
    rng = random.Random(bits)
    lo, hi = -(1 << (bits - 1)), (1 << (bits - 1)) - 1
    xs = [rng.randint(-(1 << (bits + 2)), 1 << (bits + 2)) for _ in range(500)] + [lo, hi]
    for x in xs:
        assert fx.ssat(x, bits) == min(max(x, lo), hi)


def test_sat_counter_is_sticky_and_saturates() -> None:
    c = fx.SatCounter(limit=3)
    for _ in range(10):
        fx.sat_q15(1 << 20, c)
    assert c.count == 3  # saturates, never wraps to a small count
    fx.sat_q15(0, c)
    assert c.count == 3  # sticky: an in-range value does not reset it
    c.clear()
    assert c.count == 0
    with pytest.raises(ValueError):
        fx.SatCounter(limit=0)


def test_wrap_matches_numpy_two_complement() -> None:
    rng = np.random.default_rng(1)
    xs = rng.integers(-(1 << 40), 1 << 40, size=2000, dtype=np.int64)
    for x in xs:
        assert fx.wrap_s32(int(x)) == int(np.int64(x).astype(np.int32))
        assert fx.wrap_s16(int(x)) == int(np.int64(x).astype(np.int16))
    assert fx.wrap_s32(1 << 31) == -(1 << 31)
    assert fx.wrap_u16(65536 + 7) == 7 and fx.wrap_u8(-1) == 255



def test_rshift_round_is_round_half_up_for_negatives() -> None:
    rng = random.Random(2)
    for _ in range(5000):
        x = rng.randint(-(1 << 40), 1 << 40)
        n = rng.randint(0, 20)
        assert fx.rshift_round(x, n) == _round_half_up(Fraction(x, 1 << n))
    # the ties: half goes up (towards +inf), for both signs
    assert fx.rshift_round(1, 1) == 1
    assert fx.rshift_round(-1, 1) == 0
    assert fx.rshift_round(-3, 1) == -1
    assert fx.rshift_round(3, 1) == 2
    with pytest.raises(ValueError):
        fx.rshift_round(1, -1)


def test_mul_q15_rounding_and_saturation() -> None:
    rng = random.Random(3)
    for _ in range(5000):
        a, b = rng.randint(-32768, 32767), rng.randint(-32768, 32767)
        exact = _round_half_up(Fraction(a * b, 1 << 15))
        assert fx.mul_q15(a, b) == min(exact, 32767)
    c = fx.SatCounter()
    assert fx.mul_q15(-32768, -32768, c) == 32767  # -1 x -1: the one overflow, saturated
    assert c.count == 1
    assert fx.mul_q15(16384, 16384) == 8192  # 0.5 * 0.5 = 0.25
    # vs float reference: within 0.5 LSB
    for _ in range(1000):
        a, b = rng.randint(-32767, 32767), rng.randint(-32767, 32767)
        ref = (a / 32768.0) * (b / 32768.0) * 32768.0
        assert abs(fx.mul_q15(a, b) - ref) <= 0.5


def test_mul_q31_rounding_and_saturation() -> None:
    rng = random.Random(4)
    for _ in range(5000):
        a, b = rng.randint(-(1 << 31), (1 << 31) - 1), rng.randint(-(1 << 31), (1 << 31) - 1)
        exact = _round_half_up(Fraction(a * b, 1 << 31))
        assert fx.mul_q31(a, b) == min(exact, (1 << 31) - 1)
    c = fx.SatCounter()
    assert fx.mul_q31(-(1 << 31), -(1 << 31), c) == (1 << 31) - 1
    assert c.count == 1


def test_mul_shift_mixed_format() -> None:
    # Q4.11 accel (1 g = 2048) times Q1.14 gain 1.5 (24576) -> Q4.11 with shift 14
    assert fx.mul_shift(2048, 24576, 14, 16) == 3072
    c = fx.SatCounter()
    assert fx.mul_shift(32767, 32767, 14, 16, c) == 32767 and c.count == 1


def test_add_sub_abs_sat() -> None:
    c = fx.SatCounter()
    assert fx.add_sat(32767, 1, 16, c) == 32767
    assert fx.sub_sat(-32768, 1, 16, c) == -32768
    assert fx.abs_sat(-32768, 16, c) == 32767
    assert fx.lshift_sat(20000, 1, 16, c) == 32767
    assert c.count == 4
    assert fx.lshift_sat(-3, 2, 16) == -12


def test_clz32() -> None:
    assert fx.clz32(0) == 32
    for k in range(32):
        assert fx.clz32(1 << k) == 31 - k
        assert fx.clz32((1 << (k + 1)) - 1) == 31 - k


def test_udiv_frac_exact_floor_and_overflow_saturates() -> None:
    rng = random.Random(5)
    for _ in range(3000):
        n = rng.getrandbits(32)
        d = rng.getrandbits(rng.randint(1, 32)) or 1
        f = rng.randint(0, 31)
        q = (n << f) // d  # exact reference (Python ints, non-negative)
        assert fx.udiv_frac(n, d, f) == (q if q <= fx.U32_MAX else fx.U32_MAX)
    assert fx.udiv_frac(fx.U32_MAX, 1, 31) == fx.U32_MAX
    with pytest.raises(ValueError):
        fx.udiv_frac(1, 0, 0)


def test_div_sat_rounds_half_away_from_zero_and_saturates() -> None:
    rng = random.Random(6)
    for _ in range(3000):
        n = rng.randint(-(1 << 20), 1 << 20)
        d = rng.randint(-(1 << 20), 1 << 20) or 1
        f = rng.randint(0, 15)
        q = Fraction(n * (1 << f), d)
        mag = math.floor(abs(q) + Fraction(1, 2))
        exact = -mag if q < 0 else mag
        assert fx.div_sat(n, d, f, 32) == max(min(exact, (1 << 31) - 1), -(1 << 31))
    c = fx.SatCounter()
    assert fx.div_sat(2, 1, 15, 16, c) == 32767  # 2.0 does not fit Q15
    assert fx.div_sat(-2, 1, 15, 16, c) == -32768
    assert fx.div_sat(5, 0, 15, 16, c) == 32767  # guarded divide by zero
    assert fx.div_sat(0, 0, 15, 16, c) == 0
    assert c.count == 3
    assert fx.div_sat(1, 3, 15, 16) == 10923  # round(32768/3)


def test_isqrt_exact_against_math_isqrt() -> None:
    rng = random.Random(7)
    xs = [rng.getrandbits(rng.randint(1, 64)) for _ in range(5000)]
    xs += [0, 1, 2, 3, 4, (1 << 64) - 1, (1 << 62), (1 << 32) - 1]
    for x in xs:
        assert fx.isqrt_u64(x) == math.isqrt(x)
        r = fx.isqrt_round_u64(x)
        assert abs(Fraction(r) - Fraction(math.isqrt(x * 4) + 1, 2)) <= 1  # near sqrt
        assert abs(r * r - x) <= abs((r - 1) ** 2 - x) and abs(r * r - x) <= abs((r + 1) ** 2 - x)
    with pytest.raises(ValueError):
        fx.isqrt_u64(-1)


def test_check_width() -> None:
    assert fx.check_width(32767, 16) == 32767
    with pytest.raises(OverflowError, match="y1_q31"):
        fx.check_width(1 << 31, 32, name="y1_q31")
    with pytest.raises(OverflowError):
        fx.check_width(-1, 8, signed=False)
