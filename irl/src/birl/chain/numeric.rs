//! Small numerical pieces of the sampler: padded rows of action values, the logarithm of a
//! product of powers, exact integer powers and a small dense solver.
//!
//! Rows of per-action values are padded to a multiple of [`LANES`] with zeros so that every
//! row operation is whole SIMD vectors (the sampler touches a few scattered rows per step,
//! and a 6-long loop would otherwise run scalar). Only element-wise IEEE operations are
//! used, never contracted into FMAs, so the SSE2 and AVX2 builds give the same bits. The
//! row helpers copy each chunk into a local array first: on slices (which LLVM cannot prove
//! disjoint once inlined) the loops compiled to scalar code.

/// Doubles per SIMD vector the row layout is padded to.
pub(super) const LANES: usize = 4;

/// The padded length of a row of `m` action values.
pub(super) const fn padded(m: usize) -> usize {
    m.div_ceil(LANES) * LANES
}

/// The action count and padded row length of a sampler specialised for `M` actions (`M`
/// and its padding, known at compile time, so row loops have fixed trip counts), or, for
/// `M == 0`, the runtime values `m` and `mp`.
#[inline(always)]
pub(super) const fn dims<const M: usize>(m: usize, mp: usize) -> (usize, usize) {
    if M == 0 { (m, mp) } else { (M, padded(M)) }
}

/// Row `r` (`len` values) of a buffer of rows, without a bounds test: the sampler's hot
/// loops index rows by states and slots read from the pattern, which LLVM cannot bound, so
/// every checked access cost a compare and a branch (about 200 instructions a step). The
/// chain checks once, at construction, that every index it reads from the pattern lies
/// inside the buffers (`Chain::check_layout`), and its buffers never change length.
///
/// # Safety
///
/// `(r + 1) * len <= buf.len()`.
#[inline(always)]
pub(super) unsafe fn row(buf: &[f64], r: usize, len: usize) -> &[f64] {
    debug_assert!((r + 1) * len <= buf.len());
    // SAFETY: the caller guarantees that the range lies inside `buf`.
    unsafe { buf.get_unchecked(r * len..(r + 1) * len) }
}

/// [`row`], mutable.
///
/// # Safety
///
/// `(r + 1) * len <= buf.len()`.
#[inline(always)]
pub(super) unsafe fn row_mut(buf: &mut [f64], r: usize, len: usize) -> &mut [f64] {
    debug_assert!((r + 1) * len <= buf.len());
    // SAFETY: the caller guarantees that the range lies inside `buf`.
    unsafe { buf.get_unchecked_mut(r * len..(r + 1) * len) }
}

/// `buf[i]` without a bounds test (see [`row`]).
///
/// # Safety
///
/// `i < buf.len()`.
#[inline(always)]
pub(super) unsafe fn at<T: Copy>(buf: &[T], i: usize) -> T {
    debug_assert!(i < buf.len());
    // SAFETY: the caller guarantees that `i` is inside `buf`.
    unsafe { *buf.get_unchecked(i) }
}

/// `&mut buf[i]` without a bounds test (see [`row`]).
///
/// # Safety
///
/// `i < buf.len()`.
#[inline(always)]
pub(super) unsafe fn at_mut<T>(buf: &mut [T], i: usize) -> &mut T {
    debug_assert!(i < buf.len());
    // SAFETY: the caller guarantees that `i` is inside `buf`.
    unsafe { buf.get_unchecked_mut(i) }
}

/// `out = a + d * b`, element-wise, with `b = g - g_pi` on the first `m` lanes and 0 on the
/// padding (a proposal's row update from the row of G and the policy action's entry, so the
/// relative sensitivities need no cache of their own); returns whether any element exceeds
/// `tol`. Whole arrays of LANES (not slices) keep each row in vector registers; the
/// comparisons are counted as 0/1 lanes so the test stays vector code too.
#[inline(always)]
pub(super) fn axpy_relative_above(
    out: &mut [f64],
    a: &[f64],
    d: f64,
    g: &[f64],
    g_pi: f64,
    m: usize,
    tol: f64,
) -> bool {
    let mut above = [0u64; LANES];
    for (c, ((o, a), g)) in out
        .as_chunks_mut::<LANES>()
        .0
        .iter_mut()
        .zip(a.as_chunks::<LANES>().0)
        .zip(g.as_chunks::<LANES>().0)
        .enumerate()
    {
        let (a, g) = (*a, *g);
        let mut v = [0.0; LANES];
        for l in 0..LANES {
            let b = if c * LANES + l < m { g[l] - g_pi } else { 0.0 };
            v[l] = a[l] + d * b;
            above[l] |= u64::from(v[l] > tol);
        }
        *o = v;
    }
    above.iter().any(|&x| x != 0)
}

/// `out = a - a[b]` on every lane of a padded row (the padding lanes receive `-a[b]`; the
/// caller clears them), in whole arrays of LANES like [`axpy_relative_above`].
#[inline(always)]
pub(super) fn relative_to(out: &mut [f64], a: &[f64], b: usize) {
    let ab = a[b];
    for (o, a) in out
        .as_chunks_mut::<LANES>()
        .0
        .iter_mut()
        .zip(a.as_chunks::<LANES>().0)
    {
        let a = *a;
        let mut v = [0.0; LANES];
        for l in 0..LANES {
            v[l] = a[l] - ab;
        }
        *o = v;
    }
}

/// `out += s * (g - g[b])` on every lane of a padded row (the padding too; see
/// [`relative_to`]).
#[inline(always)]
pub(super) fn add_scaled_relative(out: &mut [f64], s: f64, g: &[f64], b: usize) {
    let gb = g[b];
    for (o, g) in out
        .as_chunks_mut::<LANES>()
        .0
        .iter_mut()
        .zip(g.as_chunks::<LANES>().0)
    {
        let (mut v, g) = (*o, *g);
        for l in 0..LANES {
            v[l] += s * (g[l] - gb);
        }
        *o = v;
    }
}

/// Whether any element of a padded row exceeds `tol`, the comparisons counted as 0/1 lanes
/// (vector code, no branch per element).
#[inline(always)]
pub(super) fn any_above(row: &[f64], tol: f64) -> bool {
    let mut above = [0u64; LANES];
    for v in row.as_chunks::<LANES>().0 {
        for l in 0..LANES {
            above[l] |= u64::from(v[l] > tol);
        }
    }
    above.iter().any(|&x| x != 0)
}

/// `out += c * b`, element-wise.
#[inline(always)]
pub(super) fn add_scaled(out: &mut [f64], c: f64, b: &[f64]) {
    for (o, b) in out
        .as_chunks_mut::<LANES>()
        .0
        .iter_mut()
        .zip(b.as_chunks::<LANES>().0)
    {
        let (mut v, b) = (*o, *b);
        for l in 0..LANES {
            v[l] += c * b[l];
        }
        *o = v;
    }
}

/// `out = c * a` on the first `out.len()` elements of `a` (a padded row's real lanes into a
/// compact row).
#[inline(always)]
pub(super) fn scaled_compact(out: &mut [f64], c: f64, a: &[f64]) {
    // Whole arrays of LANES, then the rest: element-wise loops over the slices compiled to
    // scalar code.
    let a = &a[..out.len()];
    let (out_chunks, out_rest) = out.as_chunks_mut::<LANES>();
    let (a_chunks, a_rest) = a.as_chunks::<LANES>();
    for (o, a) in out_chunks.iter_mut().zip(a_chunks) {
        let a = *a;
        let mut v = [0.0; LANES];
        for l in 0..LANES {
            v[l] = c * a[l];
        }
        *o = v;
    }
    for (o, &a) in out_rest.iter_mut().zip(a_rest) {
        *o = c * a;
    }
}

/// [`scaled_compact`] of `a` into `out`, then [`dot_compact`] of `c` with the result: a
/// demonstrated state's row of `eta * rel` and its count term `sum_a c[a] eta rel[a]`, in
/// one pass while the row is in registers (the same operations as the two in sequence).
#[inline(always)]
pub(super) fn scaled_compact_dot(out: &mut [f64], eta: f64, a: &[f64], c: &[f64]) -> f64 {
    scaled_compact(out, eta, a);
    dot_compact(c, out)
}

/// `sum_a c[a] * e[a]` over whole padded rows, in a fixed order: one partial sum per SIMD
/// lane, then `(lane 0 + lane 2) + (lane 1 + lane 3)` (a scalar loop in index order is a chain
/// of dependent additions, the longest latency of a step). The order the sampler's sums
/// were defined by on padded rows; it now sums compact rows ([`dot_compact`]) with the same
/// bits, which the tests check against this.
#[cfg(test)]
pub(super) fn dot(c: &[f64], e: &[f64]) -> f64 {
    let mut acc = [0.0; LANES];
    for (c, e) in c
        .as_chunks::<LANES>()
        .0
        .iter()
        .zip(e.as_chunks::<LANES>().0)
    {
        let (c, e) = (*c, *e);
        for l in 0..LANES {
            acc[l] += c[l] * e[l];
        }
    }
    (acc[0] + acc[2]) + (acc[1] + acc[3])
}

/// [`dot`] of two padded rows given by their real lanes alone (compact rows of `m`
/// values), with the same bits: lane `a` goes to partial sum `a % LANES` in index order, from
/// 0.0, then `(lane 0 + lane 2) + (lane 1 + lane 3)`. The padded rows' extra terms are
/// `0 * 0`, a signed zero, which leaves a partial sum unchanged (a partial sum that starts at
/// +0.0 is never -0.0 under round-to-nearest, and `s + ±0 = s` for every other `s`), so
/// skipping them changes no bit.
#[inline(always)]
pub(super) fn dot_compact(c: &[f64], e: &[f64]) -> f64 {
    // Lane a % LANES in index order, as whole arrays of LANES and then the rest (so the
    // loop is vector code, with the same additions in the same order).
    let mut acc = [0.0; LANES];
    let e = &e[..c.len()];
    let (c_chunks, c_rest) = c.as_chunks::<LANES>();
    let (e_chunks, e_rest) = e.as_chunks::<LANES>();
    for (c, e) in c_chunks.iter().zip(e_chunks) {
        let (c, e) = (*c, *e);
        for l in 0..LANES {
            acc[l] += c[l] * e[l];
        }
    }
    for (l, (&c, &e)) in c_rest.iter().zip(e_rest).enumerate() {
        acc[l] += c * e;
    }
    (acc[0] + acc[2]) + (acc[1] + acc[3])
}

/// `sum_a e[a]` over a compact row of exponentials with the bits of [`dot`] of the padded
/// row against the lane mask (1 on the real lanes, 0 on the padding): `1 * e = e` exactly,
/// and the padding's terms `0 * exp(0) = +0` leave the partial sums unchanged (see
/// [`dot_compact`]; exponentials are never -0.0).
#[inline(always)]
pub(super) fn lane_sum_compact(e: &[f64]) -> f64 {
    // As in `dot_compact`: lane a % LANES in index order, whole arrays first.
    let mut acc = [0.0; LANES];
    let (chunks, rest) = e.as_chunks::<LANES>();
    for e in chunks {
        let e = *e;
        for l in 0..LANES {
            acc[l] += e[l];
        }
    }
    for (l, &e) in rest.iter().enumerate() {
        acc[l] += e;
    }
    (acc[0] + acc[2]) + (acc[1] + acc[3])
}

/// `libm::log(x)` with the same bits, inlined: for positive normal finite `x` the operations of
/// libm's `log` (fdlibm `e_log.c`: x = 2^k (1 + f) with 1 + f in [sqrt(2)/2, sqrt(2)], then
/// the degree-14 rational form), in the same order, without its tests for zero, negative,
/// subnormal, infinite and NaN arguments (those go to `libm::log` itself) and without the
/// call: libm's `log` is compiled out of line without the sampler loop's AVX2, and its
/// special-case tests ran on every step. Rust never contracts the multiplies and adds into
/// FMAs, so the bits are libm's; a unit test checks them over the whole exponent range.
#[inline(always)]
pub(super) fn log_inline(x: f64) -> f64 {
    #[allow(
        clippy::excessive_precision,
        reason = "fdlibm's constants, digit for digit"
    )]
    mod fdlibm {
        pub const LN2_HI: f64 = 6.93147180369123816490e-01;
        pub const LN2_LO: f64 = 1.90821492927058770002e-10;
        pub const LG1: f64 = 6.666666666666735130e-01;
        pub const LG2: f64 = 3.999999999940941908e-01;
        pub const LG3: f64 = 2.857142874366239149e-01;
        pub const LG4: f64 = 2.222219843214978396e-01;
        pub const LG5: f64 = 1.818357216161805012e-01;
        pub const LG6: f64 = 1.531383769920937332e-01;
        pub const LG7: f64 = 1.479819860511658591e-01;
    }
    use fdlibm::*;
    let ui = x.to_bits();
    let hx = (ui >> 32) as u32;
    // Positive normal finite: the high word in [0x00100000, 0x7ff00000).
    if !(0x0010_0000..0x7ff0_0000).contains(&hx) {
        return libm::log(x);
    }
    // libm returns 0 for x == 1 by a test; the operations below give +0.0 there too.
    let hx = hx + (0x3ff0_0000 - 0x3fe6_a09e);
    let k = ((hx >> 20) as i32) - 0x3ff;
    let hx = (hx & 0x000f_ffff) + 0x3fe6_a09e;
    let x = f64::from_bits((u64::from(hx) << 32) | (ui & 0xffff_ffff));
    let f = x - 1.0;
    let hfsq = 0.5 * f * f;
    let s = f / (2.0 + f);
    let z = s * s;
    let w = z * z;
    let t1 = w * (LG2 + w * (LG4 + w * LG6));
    let t2 = z * (LG1 + w * (LG3 + w * (LG5 + w * LG7)));
    let r = t2 + t1;
    let dk = f64::from(k);
    s * (hfsq + r) + dk * LN2_LO - hfsq + f + dk * LN2_HI
}

/// `ln prod base_j^{n_j}` with one logarithm for the whole product unless it would leave a
/// safe range, in which case the partial product is folded into a running sum of logs.
#[derive(Default)]
pub(super) struct LogOfProduct {
    logs: f64,
    product: Option<f64>,
}

impl LogOfProduct {
    #[inline(always)]
    pub fn push(&mut self, base: f64, power: u32) {
        // Bases here lie in [1/|A|, |A|]; a large power could overflow on its own.
        if power > 32 {
            self.logs += f64::from(power) * libm::log(base);
            return;
        }
        let p = self.product.unwrap_or(1.0) * pow_u32(base, power);
        if (1e-150..1e150).contains(&p) {
            self.product = Some(p);
        } else {
            self.logs += libm::log(p);
            self.product = None;
        }
    }

    #[inline(always)]
    pub fn finish(self) -> f64 {
        self.logs + self.product.map_or(0.0, libm::log)
    }
}

/// `base^n` by repeated squaring (deterministic, unlike `powi`, whose precision may vary
/// between platforms).
#[inline(always)]
pub(super) fn pow_u32(base: f64, n: u32) -> f64 {
    if n >= 64 {
        return pow_loop(base, n);
    }
    pow_bits(base, n, 6)
}

/// `base^n` for `n < 2^bits`: the same products in the same order as [`pow_loop`], with the
/// unused bits multiplying by exactly 1.0. A trip count fixed per chain (the bit length of
/// its largest count), so no mispredicted loop exit while the powers vary from state to
/// state.
#[inline(always)]
pub(super) fn pow_bits(base: f64, n: u32, bits: u32) -> f64 {
    let (mut result, mut b) = (1.0, base);
    for bit in 0..bits {
        let factor = if (n >> bit) & 1 == 1 { b } else { 1.0 };
        result *= factor;
        b *= b;
    }
    result
}

/// [`pow_bits`] of LANES bases at once (lane l: `base[l]^n[l]`, the same products in the
/// same order), as vector code: the likelihood ratio of each changed demonstrated state is
/// raised to its pair count, and one row at a time the bit tests and selects were most of
/// the power's instructions.
#[inline(always)]
pub(super) fn pow_bits_lanes(base: [f64; LANES], n: [u64; LANES], bits: u32) -> [f64; LANES] {
    let (mut result, mut b) = ([1.0; LANES], base);
    for bit in 0..bits {
        for l in 0..LANES {
            let factor = if (n[l] >> bit) & 1 == 1 { b[l] } else { 1.0 };
            result[l] *= factor;
            b[l] *= b[l];
        }
    }
    result
}

fn pow_loop(base: f64, mut n: u32) -> f64 {
    let mut result = 1.0;
    let mut b = base;
    while n > 0 {
        if n & 1 == 1 {
            result *= b;
        }
        b *= b;
        n >>= 1;
    }
    result
}

/// Solves `A X = B` in place (A is k x k, B is k x `stride`, both row-major) by Gaussian
/// elimination with partial pivoting; X replaces B. Returns false if A is singular.
#[inline(always)]
pub(super) fn solve_small(k: usize, a: &mut [f64], b: &mut [f64], stride: usize) -> bool {
    if k == 1 {
        // One switched state, the common case: the elimination below reduces to this
        // division (same test, same quotients).
        let p = a[0];
        if !(p.abs() > 1e-300 && p.is_finite()) {
            return false;
        }
        for v in &mut b[..stride] {
            *v /= p;
        }
        return true;
    }
    for col in 0..k {
        let pivot = (col..k)
            .max_by(|&p, &q| a[p * k + col].abs().total_cmp(&a[q * k + col].abs()))
            .unwrap_or(col);
        let p = a[pivot * k + col];
        if !(p.abs() > 1e-300 && p.is_finite()) {
            return false;
        }
        if pivot != col {
            for c in 0..k {
                a.swap(pivot * k + c, col * k + c);
            }
            for c in 0..stride {
                b.swap(pivot * stride + c, col * stride + c);
            }
        }
        for row in col + 1..k {
            let f = a[row * k + col] / p;
            if f != 0.0 {
                for c in col..k {
                    a[row * k + c] -= f * a[col * k + c];
                }
                for c in 0..stride {
                    b[row * stride + c] -= f * b[col * stride + c];
                }
            }
        }
    }
    for col in (0..k).rev() {
        for later in col + 1..k {
            let f = a[col * k + later];
            for c in 0..stride {
                b[col * stride + c] -= f * b[later * stride + c];
            }
        }
        let d = a[col * k + col];
        for c in 0..stride {
            b[col * stride + c] /= d;
        }
    }
    true
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn log_inline_equals_libm_bit_for_bit() {
        use rand::{RngExt, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(30);
        let check = |x: f64| {
            let (got, want) = (log_inline(x), libm::log(x));
            assert!(
                got.to_bits() == want.to_bits() || (got.is_nan() && want.is_nan()),
                "x {x:e}: {got:e} against {want:e}"
            );
        };
        // Every bit pattern's neighbourhood class: random doubles of every exponent and
        // sign, values near 1 and near the reduction's boundary sqrt(2)/2 (times powers of
        // two), exact powers of two, and the special values.
        for _ in 0..2_000_000 {
            check(f64::from_bits(rng.random::<u64>()));
            check(1.0 + rng.random_range(-1e-3..1e-3));
            check(rng.random_range(0.0..4.0));
        }
        for e in -1074..=1023 {
            let p = 2f64.powi(e);
            check(p);
            for d in -64i64..=64 {
                let near_one = f64::from_bits((1.0f64.to_bits() as i64 + d) as u64);
                let near_boundary =
                    f64::from_bits((std::f64::consts::FRAC_1_SQRT_2.to_bits() as i64 + d) as u64);
                check(near_one * p);
                check(near_boundary * p);
            }
        }
        for x in [
            0.0,
            -0.0,
            -1.0,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NAN,
            f64::MIN_POSITIVE,
            f64::MAX,
            5e-324,
        ] {
            check(x);
        }
    }

    #[test]
    fn small_solver_with_pivoting() {
        // [[0, 2], [1, 1]] X = [[2, 4], [3, 5]]  =>  X = [[2, 3], [1, 2]]
        let mut a = vec![0.0, 2.0, 1.0, 1.0];
        let mut b = vec![2.0, 4.0, 3.0, 5.0];
        assert!(solve_small(2, &mut a, &mut b, 2));
        assert_eq!(b, vec![2.0, 3.0, 1.0, 2.0]);
        let mut singular = vec![1.0, 2.0, 2.0, 4.0];
        assert!(!solve_small(2, &mut singular, &mut [1.0, 1.0], 1));
        // 1 x 1: 4 x = [2, -6, 1]
        let mut b = vec![2.0, -6.0, 1.0];
        assert!(solve_small(1, &mut [4.0], &mut b, 3));
        assert_eq!(b, vec![0.5, -1.5, 0.25]);
        assert!(!solve_small(1, &mut [0.0], &mut [1.0], 1));
    }

    #[test]
    fn pow_by_squaring() {
        assert_eq!(pow_u32(2.0, 0), 1.0);
        assert_eq!(pow_u32(2.0, 10), 1024.0);
        assert_eq!(pow_u32(0.5, 3), 0.125);
        for n in [1, 5, 31, 32, 63, 64, 65, 200] {
            for base in [0.3, 1.7, 6.0, 1e-3] {
                assert_eq!(pow_u32(base, n).to_bits(), pow_loop(base, n).to_bits());
                let bits = 32 - n.leading_zeros();
                if n < 64 {
                    assert_eq!(
                        pow_bits(base, n, bits).to_bits(),
                        pow_loop(base, n).to_bits()
                    );
                    // Lane 1 of four: the others hold other bases and counts.
                    let lanes = pow_bits_lanes([1.1, base, 0.7, 3.0], [3, n.into(), 0, 7], 7);
                    assert_eq!(lanes[1].to_bits(), pow_loop(base, n).to_bits());
                    assert_eq!(
                        lanes.map(f64::to_bits)[2..],
                        [1f64.to_bits(), 2187f64.to_bits()]
                    );
                }
            }
        }
    }

    #[test]
    fn log_of_product_survives_overflow() {
        let mut l = LogOfProduct::default();
        for _ in 0..100 {
            l.push(1e10, 3);
        }
        let expected = 3000.0 * 10f64.ln();
        assert!((l.finish() - expected).abs() < 1e-9 * expected);
    }

    #[test]
    fn padded_row_operations() {
        assert_eq!((padded(1), padded(4), padded(6), padded(9)), (4, 4, 8, 12));
        let (a, b) = ([1.0, 2.0, 3.0, 0.0], [1.0, -1.0, 0.5, 0.0]);
        // G row with the policy action's entry 0.5 and a padding lane the update must ignore.
        let g = [1.5, -0.5, 1.0, 9.0];
        let mut out = [0.0; 4];
        assert!(axpy_relative_above(&mut out, &a, 2.0, &g, 0.5, 3, 3.5));
        assert_eq!(out, [3.0, 0.0, 4.0, 0.0]);
        assert!(!axpy_relative_above(&mut out, &a, 2.0, &g, 0.5, 3, 4.0));
        add_scaled(&mut out, -1.0, &b);
        assert_eq!(out, [2.0, 1.0, 3.5, 0.0]);
        let mut compact = [0.0; 3];
        scaled_compact(&mut compact, 2.0, &a);
        assert_eq!(compact, [2.0, 4.0, 6.0]);
        assert_eq!(dot(&a, &b), 1.0 - 2.0 + 1.5);
    }

    /// The compact sums give the padded ones' bits, for every real-lane count and on values
    /// whose sums depend on the order of the additions.
    #[test]
    fn compact_sums_equal_padded_sums_bit_for_bit() {
        let values: [f64; 11] = [
            1e16, 1.0, -1e16, 3.0, 0.1, -0.0, 2.5, 7e-17, 1.0, -1.0, 1e-300,
        ];
        for m in 1..=values.len() {
            let mp = padded(m);
            let (mut c, mut e, mut mask) = (vec![0.0; mp], vec![0.0; mp], vec![0.0; mp]);
            let mut exps = vec![1.0; mp];
            for a in 0..m {
                c[a] = values[(a * 7) % values.len()];
                e[a] = values[a];
                mask[a] = 1.0;
                exps[a] = values[a].abs();
            }
            let (ce, ee) = (&c[..m], &e[..m]);
            assert_eq!(
                dot_compact(ce, ee).to_bits(),
                dot(&c, &e).to_bits(),
                "m = {m}"
            );
            let sum = lane_sum_compact(&exps[..m]);
            assert_eq!(sum.to_bits(), dot(&mask, &exps).to_bits(), "m = {m}");
        }
    }
}
