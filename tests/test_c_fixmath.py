"""c/shockbench_fixmath.h against ecu/core/fixmath.py: the same results and the same
saturation counts, bit for bit, on edge and random operands, compiled with the machine's C
compiler under -fsanitize=undefined (no signed overflow, no bad shift on the way)."""

from __future__ import annotations

import random
from pathlib import Path

from ecu.calibration_c import multiple_test_constants
from ecu.core import fixmath as fm
from tests.c_build import build_driver, needs_cc, run_driver

pytestmark = needs_cc

DRIVER = r"""
#include <inttypes.h>
#include <stdio.h>
#include <string.h>
#include "shockbench_fixmath.h"

int main(void) {
    char fn[32];
    while (scanf("%31s", fn) == 1) {
        uint8_t c = 0;
        if (!strcmp(fn, "ssat")) {
            int64_t x; int b; scanf("%" SCNd64 " %d", &x, &b);
            { int64_t r = sb_ssat(x, b, &c); printf("%" PRId64 " %u\n", r, c); }
        } else if (!strcmp(fn, "usat")) {
            int64_t x; int b; scanf("%" SCNd64 " %d", &x, &b);
            { int64_t r = sb_usat(x, b, &c); printf("%" PRId64 " %u\n", r, c); }
        } else if (!strcmp(fn, "rshift_round")) {
            int64_t x; int n; scanf("%" SCNd64 " %d", &x, &n);
            printf("%" PRId64 " 0\n", sb_rshift_round(x, n));
        } else if (!strcmp(fn, "mul_q15")) {
            int a, b; scanf("%d %d", &a, &b);
            { int r = sb_mul_q15((int16_t)a, (int16_t)b, &c); printf("%d %u\n", r, c); }
        } else if (!strcmp(fn, "mul_q31")) {
            int32_t a, b; scanf("%" SCNd32 " %" SCNd32, &a, &b);
            { int32_t r = sb_mul_q31(a, b, &c); printf("%" PRId32 " %u\n", r, c); }
        } else if (!strcmp(fn, "mul_shift")) {
            int64_t a, b; int s, bits; scanf("%" SCNd64 " %" SCNd64 " %d %d", &a, &b, &s, &bits);
            { int64_t r = sb_mul_shift(a, b, s, bits, &c); printf("%" PRId64 " %u\n", r, c); }
        } else if (!strcmp(fn, "mul_s64_sat")) {
            int64_t a, b; scanf("%" SCNd64 " %" SCNd64, &a, &b);
            { int64_t r = sb_mul_s64_sat(a, b, &c); printf("%" PRId64 " %u\n", r, c); }
        } else if (!strcmp(fn, "mac_s64")) {
            int64_t acc; int32_t a, b; scanf("%" SCNd64 " %" SCNd32 " %" SCNd32, &acc, &a, &b);
            { int64_t r = sb_mac_s64(acc, a, b, &c); printf("%" PRId64 " %u\n", r, c); }
        } else if (!strcmp(fn, "clz32")) {
            uint32_t x; scanf("%" SCNu32, &x);
            printf("%d 0\n", sb_clz32(x));
        } else if (!strcmp(fn, "udiv_frac")) {
            uint32_t n, d; int f; scanf("%" SCNu32 " %" SCNu32 " %d", &n, &d, &f);
            printf("%" PRIu32 " 0\n", sb_udiv_frac(n, d, f));
        } else if (!strcmp(fn, "div_sat")) {
            int32_t n, d; int f, bits; scanf("%" SCNd32 " %" SCNd32 " %d %d", &n, &d, &f, &bits);
            { int64_t r = sb_div_sat(n, d, f, bits, &c); printf("%" PRId64 " %u\n", r, c); }
        } else if (!strcmp(fn, "is_multiple_u32")) {
            uint32_t x, inv, most; int k;
            scanf("%" SCNu32 " %" SCNu32 " %" SCNu32 " %d", &x, &inv, &most, &k);
            printf("%d 0\n", sb_is_multiple_u32(x, inv, most, k));
        } else if (!strcmp(fn, "isqrt_u64")) {
            uint64_t x; scanf("%" SCNu64, &x);
            printf("%" PRIu32 " 0\n", sb_isqrt_u64(x));
        } else if (!strcmp(fn, "isqrt_round_u64")) {
            uint64_t x; scanf("%" SCNu64, &x);
            printf("%" PRIu64 " 0\n", sb_isqrt_round_u64(x));
        } else if (!strcmp(fn, "hp1_cascade")) {
            int n, k, i, m; int32_t half, st[8], x;
            scanf("%d %d %" SCNd32 " %d", &n, &k, &half, &m);
            for (i = 0; i <= n; i++) scanf("%" SCNd32, &st[i]);
            for (i = 0; i < m; i++) {
                scanf("%" SCNd32, &x);
                printf(i ? ",%" PRId32 : "%" PRId32, sb_hp1_cascade(st, n, x, k, half, &c));
            }
            printf(" %u\n", c);
        } else {
            fprintf(stderr, "unknown function %s\n", fn);
            return 2;
        }
    }
    return 0;
}
"""

S64 = (fm.S64_MIN, fm.S64_MAX)
S32 = (fm.Q31_MIN, fm.Q31_MAX)


def _edge_ints(lo: int, hi: int) -> list[int]:
    near = [lo, lo + 1, -1, 0, 1, hi - 1, hi]
    powers = [s * (1 << k) + d for k in range(1, 63) for s in (1, -1) for d in (-1, 0, 1)]
    return [v for v in near + powers if lo <= v <= hi]


def cases(rng: random.Random) -> list[tuple[str, tuple[int, ...], tuple[int, int]]]:
    """(function, C arguments, Python's (result, saturation count)) per case."""
    out = []

    def add(name: str, args: tuple[int, ...], fn, *py_args) -> None:
        c = fm.SatCounter()
        res = fn(*py_args, counter=c) if "counter" in fn.__code__.co_varnames else fn(*py_args)
        out.append((name, args, (res, c.count)))

    r64 = [rng.randint(*S64) for _ in range(300)] + _edge_ints(*S64)
    r32 = [rng.randint(*S32) for _ in range(300)] + _edge_ints(*S32)
    for x in r64:
        b = rng.choice((1, 2, 8, 16, 24, 31, 32, 33, 48, 63, 64))
        add("ssat", (x, b), fm.ssat, x, b)
        bu = rng.choice((1, 8, 16, 32, 63))
        add("usat", (x, bu), fm.usat, x, bu)
        n = rng.randint(0, 63)
        add("rshift_round", (x, n), fm.rshift_round, x, n)  # every int64, S64_MAX too
        y = rng.choice(r64) >> rng.randint(0, 63)
        add("mul_s64_sat", (x, y), fm.mul_s64_sat, x, y)
    for _ in range(2000):
        a, b = rng.randint(-32768, 32767), rng.randint(-32768, 32767)
        add("mul_q15", (a, b), fm.mul_q15, a, b)
    add("mul_q15", (-32768, -32768), fm.mul_q15, -32768, -32768)
    for a in r32:
        b = rng.choice(r32)
        add("mul_q31", (a, b), fm.mul_q31, a, b)
        s, bits = rng.randint(0, 62), rng.choice((16, 32, 48, 64))
        add("mul_shift", (a, b, s, bits), fm.mul_shift, a, b, s, bits)
        acc = rng.choice(r64)
        add("mac_s64", (acc, a, b), fm.mac_s64, acc, a, b)
        d = rng.choice(r32) or 1
        f, bits = rng.randint(0, 30), rng.randint(2, 32)
        add("div_sat", (a, d, f, bits), fm.div_sat, a, d, f, bits)
        add("div_sat", (a, 0, f, bits), fm.div_sat, a, 0, f, bits)
    add("mul_q31", (S32[0], S32[0]), fm.mul_q31, S32[0], S32[0])
    for a, b in ((S64[0], -1), (S64[0], 1), (-1, S64[0]), (S64[1], -1), (3037000499, 3037000499),
                 (3037000500, 3037000500), (-3037000500, 3037000500), (1 << 31, -(1 << 32)),
                 ((1 << 31) + 1, -(1 << 32))):
        add("mul_s64_sat", (a, b), fm.mul_s64_sat, a, b)
    add("mac_s64", (S64[1], S32[0], S32[0]), fm.mac_s64, S64[1], S32[0], S32[0])
    add("mac_s64", (S64[0], S32[0], S32[1]), fm.mac_s64, S64[0], S32[0], S32[1])
    u32 = [rng.randint(0, fm.U32_MAX) for _ in range(500)] + [0, 1, fm.U32_MAX] + \
        [1 << k for k in range(32)]
    for x in u32:
        add("clz32", (x,), fm.clz32, x)
        d, f = rng.choice(u32) or 1, rng.randint(0, 31)
        add("udiv_frac", (x, d, f), fm.udiv_frac, x, d, f)
    periods = [1, 2, 3, 5, 20, 25, 100, 200, 256, 1000, 65535, 2**30, 2**31 - 1] + \
        [rng.randint(1, 2**31 - 1) for _ in range(20)]
    for period in periods:  # against x % period, for the constants the C header derives
        inv, most, k = multiple_test_constants(period)
        for x in [rng.choice(u32) for _ in range(30)] + [0, period, period * 7 % 2**32,
                                                          2**32 - 1, 2**32 - period]:
            out.append(("is_multiple_u32", (x, inv, most, k), (int(x % period == 0), 0)))
    u64 = [rng.randint(0, (1 << 64) - 1) for _ in range(500)] + \
        [0, 1, 2, 3, (1 << 64) - 1] + [k * k + d for k in (1 << 31, (1 << 32) - 1, 12345)
                                       for d in (-1, 0, 1, k, k + 1)]
    for x in u64:
        add("isqrt_u64", (x,), fm.isqrt_u64, x)
        add("isqrt_round_u64", (x,), fm.isqrt_round_u64, x)
    for _ in range(40):
        n, k = rng.randint(1, 6), rng.randint(1, 20)
        half = 1 << (k - 1)
        st = [rng.randint(*S32) for _ in range(n + 1)]
        xs = [rng.choice((rng.randint(*S32), S32[0], S32[1], 0)) for _ in range(50)]
        c = fm.SatCounter()
        py_st = list(st)
        ys = [fm.hp1_cascade(py_st, n, x, k, half, c) for x in xs]
        out.append(("hp1_cascade", (n, k, half, len(xs), *st, *xs), (ys, c.count)))  # type: ignore[arg-type]
    return out


def test_c_header_equals_python_fixmath(tmp_path: Path) -> None:
    binary = build_driver(DRIVER, tmp_path, "driver")
    todo = cases(random.Random(20261221))
    stdin = "".join(f"{name} {' '.join(map(str, args))}\n" for name, args, _ in todo)
    lines = run_driver(binary, stdin)
    assert len(lines) == len(todo)
    mismatches = []
    for (name, args, (want, want_count)), line in zip(todo, lines, strict=True):
        text, count = line.rsplit(" ", 1)
        got = [int(v) for v in text.split(",")] if name == "hp1_cascade" else int(text)
        if got != want or int(count) != want_count:
            mismatches.append(f"{name}{args[:6]}: C {line!r}, Python {want} {want_count}")
    assert not mismatches, f"{len(mismatches)} of {len(todo)}:\n" + "\n".join(mismatches[:10])
    names = {name for name, _, _ in todo}
    assert len(names) == 15 and len(todo) > 8000
