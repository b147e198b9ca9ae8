//! AVX2 code for the 6-action build of the sampler loop (x86-64 only): the softmax
//! normalisers of the changed demonstrated states, `z = sum_a exp(eta rel(x, a))`, with the
//! exponentials and their lane sums in one pass.
//!
//! The portable code runs `fastexp::exp_in_place` over the compact rows (its range test a
//! pass of its own) and then sums each row from memory. Here a pair of compact rows of 6 is
//! exactly three vectors of 4: they are loaded once, tested against the kernel's range with
//! one compare per vector, turned into exponentials by [`exp4`] (the operations of
//! `fastexp`'s kernel, lane for lane) and summed while still in registers, in the lane order
//! of `numeric::lane_sum_compact`. The bits are the portable code's: the same IEEE
//! operations in the same order (separate multiply and add intrinsics are never fused, and
//! AVX2 alone has no FMA), which the chain tests check against the generic build.

use crate::fastexp::FAST_EXP_LIMIT;
use core::arch::x86_64::{
    __m128d, __m256d, _CMP_NLE_UQ, _mm_add_pd, _mm_cvtsd_f64, _mm_unpackhi_pd, _mm256_add_epi64,
    _mm256_add_pd, _mm256_and_pd, _mm256_castpd_si256, _mm256_castpd256_pd128, _mm256_castsi256_pd,
    _mm256_cmp_pd, _mm256_div_pd, _mm256_extractf128_pd, _mm256_loadu_pd, _mm256_movemask_pd,
    _mm256_mul_pd, _mm256_or_pd, _mm256_permute2f128_pd, _mm256_set1_epi64x, _mm256_set1_pd,
    _mm256_slli_epi64, _mm256_sub_epi64, _mm256_sub_pd,
};

/// The action count these kernels are written for: a pair of compact rows fills three
/// vectors of four lanes.
pub(super) const ACTIONS: usize = 6;

/// `fastexp::exp_kernel` on four lanes, operation for operation (fdlibm's reduction by
/// ln 2 and its rational form; for |x| <= [`FAST_EXP_LIMIT`]).
#[inline(always)]
unsafe fn exp4(x: __m256d) -> __m256d {
    use crate::fastexp::fdlibm::{LN2_HI, LN2_LO, P1, P2, P3, P4, P5, SHIFT};
    // SAFETY: the caller's (AVX2, which the intrinsics need).
    unsafe {
        let splat = _mm256_set1_pd;
        // t = x * LOG2_E + SHIFT; k = t - SHIFT (as a double and, from t's bits, an integer).
        let t = _mm256_add_pd(
            _mm256_mul_pd(x, splat(std::f64::consts::LOG2_E)),
            splat(SHIFT),
        );
        let k_float = _mm256_sub_pd(t, splat(SHIFT));
        let k_bits = _mm256_sub_epi64(
            _mm256_castpd_si256(t),
            _mm256_set1_epi64x(SHIFT.to_bits() as i64),
        );
        let hi = _mm256_sub_pd(x, _mm256_mul_pd(k_float, splat(LN2_HI)));
        let lo = _mm256_mul_pd(k_float, splat(LN2_LO));
        let r = _mm256_sub_pd(hi, lo);
        let rr = _mm256_mul_pd(r, r);
        // c = r - rr * (P1 + rr * (P2 + rr * (P3 + rr * (P4 + rr * P5))))
        let mut p = _mm256_add_pd(splat(P4), _mm256_mul_pd(rr, splat(P5)));
        p = _mm256_add_pd(splat(P3), _mm256_mul_pd(rr, p));
        p = _mm256_add_pd(splat(P2), _mm256_mul_pd(rr, p));
        p = _mm256_add_pd(splat(P1), _mm256_mul_pd(rr, p));
        let c = _mm256_sub_pd(r, _mm256_mul_pd(rr, p));
        // e_r = 1 - ((lo - (r * c) / (2 - c)) - hi)
        let q = _mm256_div_pd(_mm256_mul_pd(r, c), _mm256_sub_pd(splat(2.0), c));
        let e_r = _mm256_sub_pd(splat(1.0), _mm256_sub_pd(_mm256_sub_pd(lo, q), hi));
        // 2^k from the bits (k + 1023) << 52, wrapping like the scalar kernel.
        let scale = _mm256_slli_epi64::<52>(_mm256_add_epi64(k_bits, _mm256_set1_epi64x(1023)));
        _mm256_mul_pd(e_r, _mm256_castsi256_pd(scale))
    }
}

/// All-ones lanes where `!(|x| <= FAST_EXP_LIMIT)` (beyond the kernel's range, or NaN):
/// the test of `fastexp::exp_in_place`.
#[inline(always)]
unsafe fn beyond_range(x: __m256d) -> __m256d {
    // SAFETY: the caller's (AVX2, which the intrinsics need).
    unsafe {
        let abs = _mm256_and_pd(x, _mm256_castsi256_pd(_mm256_set1_epi64x(i64::MAX)));
        _mm256_cmp_pd::<_CMP_NLE_UQ>(abs, _mm256_set1_pd(FAST_EXP_LIMIT))
    }
}

/// The lane sum of a compact row of 6 exponentials, given as its first four `a` and its last
/// two `b`, with the bits of `numeric::lane_sum_compact`: lanes 4 and 5 go to partial sums
/// 0 and 1, then `(lane 0 + lane 2) + (lane 1 + lane 3)`. (That function's partial sums
/// start at +0.0; `0.0 + e` is `e` for every exponential, which is never -0.0.)
#[inline(always)]
unsafe fn lane_sum(a: __m256d, b: __m128d) -> f64 {
    // SAFETY: the caller's (AVX2, which the intrinsics need).
    unsafe {
        let low = _mm_add_pd(_mm256_castpd256_pd128(a), b);
        let s = _mm_add_pd(low, _mm256_extractf128_pd::<1>(a));
        _mm_cvtsd_f64(s) + _mm_cvtsd_f64(_mm_unpackhi_pd(s, s))
    }
}

/// `z[r] = sum_a exp(args[6 r + a])` for the first `rows` compact rows of 6 in `args`, two
/// rows at a time; `args` holds them back to back and then zeros up to a whole vector.
/// Returns how many rows it did: all of them, or, at the first pair (or last single row)
/// with an argument beyond [`FAST_EXP_LIMIT`], the rows before it, for the caller to finish
/// by the portable code (which gives the in-range arguments the same bits).
///
/// # Safety
///
/// The CPU has AVX2. Inlined into the sampler's AVX2 loop (not a `target_feature`
/// function, which could not be inlined), so its intrinsics compile there.
#[inline(always)]
pub(super) unsafe fn exp_lane_sums(args: &[f64], rows: usize, z: &mut [f64]) -> usize {
    assert!(args.len() >= (rows * ACTIONS).next_multiple_of(4) && z.len() >= rows);
    // SAFETY: AVX2 is the caller's guarantee; every load lies inside `args`, as noted at
    // each.
    unsafe {
        let mut r = 0;
        while r + 2 <= rows {
            // The 12 values of rows r and r + 1 lie inside `args` (asserted above).
            let (x0, x1, x2) = {
                let p = args.as_ptr().add(r * ACTIONS);
                (
                    _mm256_loadu_pd(p),
                    _mm256_loadu_pd(p.add(4)),
                    _mm256_loadu_pd(p.add(8)),
                )
            };
            let beyond = _mm256_or_pd(
                _mm256_or_pd(beyond_range(x0), beyond_range(x1)),
                beyond_range(x2),
            );
            if _mm256_movemask_pd(beyond) != 0 {
                return r;
            }
            let (e0, e1, e2) = (exp4(x0), exp4(x1), exp4(x2));
            z[r] = lane_sum(e0, _mm256_castpd256_pd128(e1));
            // Row r + 1: lanes 2 and 3 of e1, then e2.
            let first = _mm256_permute2f128_pd::<0x21>(e1, e2);
            z[r + 1] = lane_sum(first, _mm256_extractf128_pd::<1>(e2));
            r += 2;
        }
        if r < rows {
            // Row r and the two zeros after it (the padding to a whole vector) lie inside
            // `args` (asserted above).
            let (x0, x1) = {
                let p = args.as_ptr().add(r * ACTIONS);
                (_mm256_loadu_pd(p), _mm256_loadu_pd(p.add(4)))
            };
            if _mm256_movemask_pd(_mm256_or_pd(beyond_range(x0), beyond_range(x1))) != 0 {
                return r;
            }
            z[r] = lane_sum(exp4(x0), _mm256_castpd256_pd128(exp4(x1)));
            r += 1;
        }
        r
    }
}

#[cfg(test)]
mod tests {
    use super::{ACTIONS, exp_lane_sums};
    use crate::birl::chain::numeric::lane_sum_compact;
    use crate::fastexp::exp_in_place;

    /// For every row count up to 5 (pairs and a single last row) and an argument beyond the
    /// kernel's range at each position or none: the rows done have the portable code's bits,
    /// and the kernel stops at the pair (or single row) holding the bad argument.
    #[test]
    fn equals_portable_bits_and_stops_before_an_argument_beyond_range() {
        if !std::arch::is_x86_feature_detected!("avx2") {
            return;
        }
        for rows in 0..=5 {
            let lanes = (rows * ACTIONS).next_multiple_of(4);
            for bad in (0..rows * ACTIONS).map(Some).chain([None]) {
                for bad_value in [800.0, f64::NAN, -1e300] {
                    let mut args = vec![0.0; lanes];
                    for (i, a) in args.iter_mut().enumerate().take(rows * ACTIONS) {
                        // Arguments of both signs and magnitudes up to the limit itself.
                        *a = match i % 7 {
                            0 => -700.0,
                            3 => 700.0,
                            5 => 1e-20,
                            _ => (i as f64 * 0.37).sin() * 40.0,
                        };
                    }
                    if let Some(p) = bad {
                        args[p] = bad_value;
                    }
                    let mut z = vec![f64::NAN; rows];
                    // SAFETY: the CPU has AVX2 (checked above).
                    let done = unsafe { exp_lane_sums(&args, rows, &mut z) };
                    let expected = bad.map_or(rows, |p| (p / ACTIONS) - (p / ACTIONS) % 2);
                    assert_eq!(done, expected, "rows {rows}, bad {bad:?}");
                    let mut exps = args.clone();
                    exp_in_place(&mut exps);
                    for (r, &z) in z.iter().enumerate().take(done) {
                        let row = &exps[r * ACTIONS..(r + 1) * ACTIONS];
                        assert_eq!(z.to_bits(), lane_sum_compact(row).to_bits(), "row {r}");
                    }
                }
            }
        }
    }
}
