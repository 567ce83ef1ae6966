"""Direct Form I biquad cascade, Q31 coefficients and state, 64-bit accumulator
(the ``arm_biquad_cascade_df1_q31`` algorithm, with saturation instead of wrap)."""

from __future__ import annotations

from dataclasses import dataclass

from ecu.core.fixmath import Q31_MAX, Q31_MIN, S64_MAX, S64_MIN, SatCounter, sat_q31, sat_s64

#: Coefficient words per stage: b0, b1, b2, -a1, -a2 (CMSIS order and sign).
COEFFS_PER_STAGE = 5
#: State words per stage: x[n-1], x[n-2], y[n-1], y[n-2].
STATE_PER_STAGE = 4
MAX_STAGES = 8
MAX_POST_SHIFT = 7


@dataclass(frozen=True)
class BiquadCoeffsQ31:
    """Immutable coefficient table shared by instances (as CMSIS ``pCoeffs``).

    ``stages_q31[k] = (b0, b1, b2, -a1, -a2)`` of scipy's second-order section k, each scaled
    by ``2**(31 - post_shift)`` and rounded: a coefficient of magnitude up to
    ``2**post_shift`` is representable. ``post_shift`` is 0..7.

    Validation (raises ``ValueError``): 1..8 stages of 5 int32 words, and each stage's poles
    strictly inside the unit circle (integer Jury test: ``|a2| < 1`` and ``|a1| < 1 + a2``).
    """

    stages_q31: tuple[tuple[int, int, int, int, int], ...]
    post_shift: int

    def __post_init__(self) -> None:
        if not 0 <= self.post_shift <= MAX_POST_SHIFT:
            raise ValueError(
                f"biquad post_shift must be 0..{MAX_POST_SHIFT}, got {self.post_shift}"
            )
        n = len(self.stages_q31)
        if not 1 <= n <= MAX_STAGES:
            raise ValueError(f"biquad cascade needs 1..{MAX_STAGES} stages, got {n}")
        one = 1 << (31 - self.post_shift)  # 1.0 in the coefficient format
        for k, stage in enumerate(self.stages_q31):
            if len(stage) != COEFFS_PER_STAGE:
                raise ValueError(f"biquad stage {k}: expected 5 coefficients, got {len(stage)}")
            for c in stage:
                if not isinstance(c, int) or isinstance(c, bool) or not Q31_MIN <= c <= Q31_MAX:
                    raise ValueError(f"biquad stage {k}: coefficient {c!r} is not an int32")
            neg_a1, neg_a2 = stage[3], stage[4]
            # scipy a2 = -neg_a2, a1 = -neg_a1: |a2| < 1 and |a1| < 1 + a2 (stable, causal)
            if not (-one < neg_a2 < one and abs(neg_a1) < one - neg_a2):
                raise ValueError(
                    f"biquad stage {k}: poles not strictly inside the unit circle "
                    f"(-a1={neg_a1}, -a2={neg_a2} at scale 2^{31 - self.post_shift})"
                )

    @property
    def num_stages(self) -> int:
        return len(self.stages_q31)


class BiquadCascadeDf1Q31:
    """One filter channel: its own state, a reference to shared coefficients.

    Per stage and sample::

        acc_s64 = b0*x[n] + b1*x[n-1] + b2*x[n-2] + (-a1)*y[n-1] + (-a2)*y[n-2]   (Q62 sums)
        y[n]    = sat_q31(round(acc_s64 >> (31 - post_shift)))

    Formats: input, output and state are int32 words (Q31, or any format the caller chooses:
    the filter is linear, e.g. Q4.11 counts shifted left by 14 leave 2 bits of headroom);
    coefficients Q(post_shift).(31-post_shift); products Q62 in a 64-bit accumulator.

    Rounding: ``round_output=True`` (the project rule) rounds half up at the narrowing shift;
    ``False`` truncates (floor), bit-exact with CMSIS ``arm_biquad_cascade_df1_q31``.

    Scaling and overflow: the 5-term sum is formed exactly and clipped to int64, the stage
    output clipped to int32; each clip bumps ``sat`` (CMSIS wraps instead). Keep the input
    within +-0.25 of full scale for filters with gain <= 4 to never clip.

    Cost per stage and sample: 5 multiply-accumulates (32x32->64), 1 shift, 1 saturation.
    """

    __slots__ = ("coeffs", "state_q31", "sat", "round_output", "_shift", "_half")

    def __init__(
        self,
        coeffs: BiquadCoeffsQ31,
        sat: SatCounter | None = None,
        round_output: bool = True,
    ) -> None:
        if not isinstance(coeffs, BiquadCoeffsQ31):
            raise ValueError("BiquadCascadeDf1Q31 needs a BiquadCoeffsQ31 table")
        self.coeffs = coeffs
        self.sat = sat if sat is not None else SatCounter()
        self.round_output = round_output
        self._shift = 31 - coeffs.post_shift
        # the rounding constant of rshift_round (0: truncating shift, or shift 0)
        self._half = 1 << (self._shift - 1) if round_output and self._shift > 0 else 0
        self.state_q31: list[int] = [0] * (STATE_PER_STAGE * coeffs.num_stages)

    def reset(self) -> None:
        """Zero the state (as the CMSIS init does)."""
        for i in range(len(self.state_q31)):
            self.state_q31[i] = 0

    def process_q31(self, x_q31: int) -> int:
        """Filter one int32 sample; returns the int32 output of the last stage."""
        sat = self.sat
        x = x_q31
        if x > Q31_MAX or x < Q31_MIN:
            x = sat_q31(x, sat)
        st = self.state_q31
        shift = self._shift
        half = self._half
        i = 0
        for b0, b1, b2, na1, na2 in self.coeffs.stages_q31:
            x1, x2, y1, y2 = st[i], st[i + 1], st[i + 2], st[i + 3]
            acc_s64 = b0 * x + b1 * x1 + b2 * x2 + na1 * y1 + na2 * y2
            if acc_s64 > S64_MAX or acc_s64 < S64_MIN:
                acc_s64 = sat_s64(acc_s64, sat)
            # rshift_round(acc, shift) when rounding, a plain arithmetic shift otherwise
            y = (acc_s64 + half) >> shift
            if y > Q31_MAX or y < Q31_MIN:
                y = sat_q31(y, sat)
            st[i] = x
            st[i + 1] = x1
            st[i + 2] = y
            st[i + 3] = y1
            x = y
            i += STATE_PER_STAGE
        return x

    def process_block(self, xs_q31: list[int] | tuple[int, ...]) -> list[int]:
        """Filter a block (convenience for tests; same result as sample by sample)."""
        return [self.process_q31(x) for x in xs_q31]
