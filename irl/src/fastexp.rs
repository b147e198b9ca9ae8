//! A portable, vectorizable `exp` for the sampler's softmax weights.
//!
//! The sampler evaluates about |S||A| exponentials whenever the policy changes, which on a
//! dense random MDP is every few steps; scalar `libm::exp` (~7 ns) would then dominate. This
//! is the same fdlibm algorithm `libm::exp` uses (Cody-Waite reduction by ln 2, the degree-5
//! Remez rational form) written without branches, so loops over slices compile to SIMD code.
//! It uses only IEEE-754 `+ - * /` and bit operations and Rust never contracts them into
//! FMAs, so results are identical on every platform and for the SSE2 and AVX2 code paths.
//! It equals `libm::exp` bit for bit except in two narrow bands where fdlibm branches on the
//! top 32 bits of `x` and this kernel does not: |x| above 0.5 ln 2 whose high word is still
//! 0x3fd62e42 (fdlibm reduces with k = 0 there, this kernel with k = ±1) and |x| ≤ 2^-28
//! (fdlibm returns 1 + x); there the two differ by at most one unit in the last place. The
//! tests check both: bit equality outside the bands, one ulp inside. The sampler always uses
//! this kernel, so its results are the same on every platform. Arguments with |x| beyond
//! [`FAST_EXP_LIMIT`] (where 2^k would leave the normal range) go to `libm::exp` itself.

/// Largest |x| the branch-free kernel handles.
pub(crate) const FAST_EXP_LIMIT: f64 = 700.0;

/// The kernel's constants (fdlibm `e_exp.c`'s, digit for digit), shared with the sampler's
/// AVX2 copy of the kernel (`birl::chain::avx2`).
#[allow(
    clippy::excessive_precision,
    reason = "fdlibm's constants, digit for digit"
)]
pub(crate) mod fdlibm {
    pub const LN2_HI: f64 = 6.931_471_803_691_238_164_90e-1;
    pub const LN2_LO: f64 = 1.908_214_929_270_587_700_02e-10;
    pub const P1: f64 = 1.666_666_666_666_660_190_37e-1;
    pub const P2: f64 = -2.777_777_777_701_559_338_42e-3;
    pub const P3: f64 = 6.613_756_321_437_934_361_17e-5;
    pub const P4: f64 = -1.653_390_220_546_525_153_90e-6;
    pub const P5: f64 = 4.138_136_797_057_238_460_39e-8;
    /// Adding 1.5 * 2^52 rounds to the nearest integer and leaves it in the low mantissa
    /// bits.
    pub const SHIFT: f64 = 6_755_399_441_055_744.0;
}

/// `e^x` for |x| <= [`FAST_EXP_LIMIT`] (fdlibm `e_exp.c`, without the special cases).
#[inline(always)]
pub(crate) fn exp_kernel(x: f64) -> f64 {
    use fdlibm::{LN2_HI, LN2_LO, P1, P2, P3, P4, P5, SHIFT};
    const LOG2_E: f64 = std::f64::consts::LOG2_E;
    let t = x * LOG2_E + SHIFT;
    let k_float = t - SHIFT;
    let k_bits = t.to_bits().wrapping_sub(SHIFT.to_bits());
    let hi = x - k_float * LN2_HI;
    let lo = k_float * LN2_LO;
    let r = hi - lo;
    let rr = r * r;
    let c = r - rr * (P1 + rr * (P2 + rr * (P3 + rr * (P4 + rr * P5))));
    let e_r = 1.0 - ((lo - (r * c) / (2.0 - c)) - hi);
    e_r * f64::from_bits(k_bits.wrapping_add(1023).wrapping_shl(52))
}

#[inline(always)]
fn kernel_loop(values: &mut [f64]) {
    for v in values.iter_mut() {
        *v = exp_kernel(*v);
    }
}

/// Replaces every element `x` of `values` by `e^x`.
///
/// Inlined and compiled with the caller's target features: the sampler loop, which is
/// built for AVX2 where the CPU has it, gets 4-wide vectors without a call and a run-time
/// dispatch per use. Element-wise IEEE operations only, so every build gives the same bits.
#[inline(always)]
pub(crate) fn exp_in_place(values: &mut [f64]) {
    let mut in_range = true;
    for v in values.iter() {
        in_range &= v.abs() <= FAST_EXP_LIMIT;
    }
    if !in_range {
        exp_with_fallback(values);
        return;
    }
    kernel_loop(values);
}

#[cold]
fn exp_with_fallback(values: &mut [f64]) {
    for v in values.iter_mut() {
        *v = if v.abs() <= FAST_EXP_LIMIT {
            exp_kernel(*v)
        } else {
            libm::exp(*v)
        };
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn equals_libm_bit_for_bit() {
        let mut args = Vec::new();
        let mut x = -FAST_EXP_LIMIT;
        while x <= FAST_EXP_LIMIT {
            args.push(x);
            x += 0.000_937_1;
        }
        // Small arguments, where the sampler's factors live, and reduction boundaries.
        args.extend((-200_000..200_000).map(|i| f64::from(i) * 1.3e-6));
        args.extend([
            0.0,
            -0.0,
            1e-300,
            -1e-300,
            1e-9,
            0.5 * std::f64::consts::LN_2,
        ]);
        let mut values = args.clone();
        exp_in_place(&mut values);
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            #[target_feature(enable = "avx2")]
            fn exp_avx2(values: &mut [f64]) {
                exp_in_place(values);
            }
            let mut wide = args.clone();
            // SAFETY: the CPU supports AVX2 (checked just above).
            unsafe { exp_avx2(&mut wide) };
            assert!(
                values
                    .iter()
                    .zip(&wide)
                    .all(|(a, b)| a.to_bits() == b.to_bits())
            );
        }
        let mut scalar = args.clone();
        kernel_loop(&mut scalar);
        for ((&x, &v), &s) in args.iter().zip(&values).zip(&scalar) {
            assert_eq!(v.to_bits(), libm::exp(x).to_bits(), "exp({x})");
            assert_eq!(v.to_bits(), s.to_bits(), "SIMD and scalar differ at {x}");
        }
    }

    /// Inside fdlibm's two branch bands the kernel may differ from `libm::exp`, by at most
    /// one ulp (and outside them it does not: `equals_libm_bit_for_bit`).
    #[test]
    fn in_fdlibm_branch_bands_differs_by_at_most_one_ulp() {
        let half_ln2 = (0.5 * std::f64::consts::LN_2).to_bits();
        let band_top = 0x3FD6_2E42_FFFF_FFFF_u64;
        let tiny = 2f64.powi(-28).to_bits();
        let mut args = Vec::new();
        for i in 0..20_000u64 {
            let above = half_ln2 + i * ((band_top - half_ln2) / 20_000);
            args.extend([f64::from_bits(above), -f64::from_bits(above)]);
            let small = tiny - i * (tiny / 20_001);
            args.extend([f64::from_bits(small), -f64::from_bits(small)]);
        }
        let mut values = args.clone();
        exp_in_place(&mut values);
        let mut differ = 0;
        for (&x, &v) in args.iter().zip(&values) {
            let ulps = v.to_bits().abs_diff(libm::exp(x).to_bits());
            assert!(ulps <= 1, "exp({x}) is {ulps} ulps from libm");
            differ += usize::from(ulps == 1);
        }
        // The bands are real (the docs above say so): some arguments do differ.
        assert!(differ > 0);
    }

    #[test]
    fn out_of_range_falls_back_to_libm() {
        let args = [-1000.0, 800.0, 1.0, f64::NEG_INFINITY, -745.5, f64::NAN];
        let mut values = args;
        exp_in_place(&mut values);
        for (&x, &v) in args.iter().zip(&values).take(5) {
            assert_eq!(v, libm::exp(x));
        }
        assert_eq!(values[0], 0.0);
        assert!(values[1].is_infinite());
        assert!(values[5].is_nan());
    }
}
