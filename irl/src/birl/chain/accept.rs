//! The Metropolis decision of the fast sampler taken from the two parts of the
//! log-likelihood change, `count` and the likelihood ratios' `product`, without waiting for
//! `ln product` (and, for a proposal that may be rejected, for `exp` of the change), yet
//! always the decision of [`steps::accept`](super::super::steps::accept) on
//! `delta = count - libm::log(product)`.
//!
//! Why: a step is one long dependency chain ending in the acceptance branch, and a
//! mispredicted acceptance throws away the work issued past it until the branch's inputs are
//! known. `libm::log` (a division and a degree-14 polynomial) and, where a uniform is drawn,
//! `libm::exp` (another division) sat on that chain. Here `e^count` is computed while the
//! product is still being formed (`count` is ready early), and the branches compare the
//! product, or `u * product`, with `e^count` times a constant: one multiply and a compare
//! after the product. `delta` itself is still computed (the chain adds it to its
//! log-likelihood), off the branch's path.
//!
//! Exactness. Let `L = ln p` (real), `Lm = libm::log(p)`, `E = exp_kernel(c)` and `ε = 2^-52`;
//! assume `|Lm - L| <= K ε |L|`, `|E - e^c| <= K ε e^c` and the same for `libm::exp`
//! (fdlibm's analysis gives `K = 1` for both libm functions, the kernel is within one ulp of
//! libm's exp; the constants below hold for `K = 64`). The fast tests run only for
//! `|c| <= 16` and `p` in `[2^-32, 2^32]` (so `|L| <= 22.2`, and `u p` is 0 or normal);
//! anything else takes the exact test. With `ρ <= 2^-53` the rounding of one multiply:
//! - `p < fl(E A_LO)` gives `L < c + ln A_LO + (K + 1/2) ε`, so the real
//!   `c - Lm >= c - L - 22.2 K ε > -ln A_LO - 23.7 K ε`, which is above `-LL_TIE` for
//!   `ln A_LO = 5e-13` (`23.7 * 64 ε = 3.4e-13`); rounding is monotone and `-LL_TIE` is a
//!   double, so `fl(c - Lm) >= -LL_TIE`: accepted, no uniform drawn, as `accept` does.
//! - `p > fl(E A_HI)` gives, the same way, the real `c - Lm < -ln A_HI + 23.7 K ε`, below
//!   `-LL_TIE` by more than its ulp for `ln A_HI = 1.5e-12`: `accept` draws a uniform `u`,
//!   and so does this test.
//! - then `delta` lies within `D = 22.2 K ε + 19.1 ε` of `c - L` (`|delta| <= 38.2`, so
//!   `libm::exp(delta)` is normal) and `libm::exp(delta)` within `e^(±D) (1 ± K ε)` of
//!   `e^(c - L)`. `u p < fl(E B_LO)` with `B_LO = 1 - 1e-12` gives
//!   `u < e^(c - L) (1 - 1e-12 + 2.1 K ε)`, below `libm::exp(delta)`'s lower bound
//!   `e^(c - L) (1 - 3.5e-13)`: accepted. `u p > fl(E B_HI)` with `B_HI = 1 + 1e-12` puts `u`
//!   above its upper bound: rejected.
//! - in the bands between (`delta` within about 1e-12 of `-LL_TIE`, or `u` within 1e-12
//!   relative of `e^delta`) the exact test decides, on the same uniform.
//!
//! The unit tests check the decision against `accept` on pairs placed at and around every
//! boundary, and the chain tests check whole chains against the generic build and the
//! reference sampler.

use super::super::steps::{LL_TIE, accept};
use crate::fastexp::exp_kernel;
use rand::Rng;

/// The log-likelihood change of a proposal, `delta = count - ln product`, with its parts.
#[derive(Debug, Clone, Copy)]
pub(super) struct Change {
    /// The change as the chain tracks it.
    pub delta: f64,
    /// The count terms' part.
    pub count: f64,
    /// The likelihood ratios' product, or NaN where the chain formed `delta` otherwise
    /// (then the exact test decides).
    pub product: f64,
}

/// `|count|` above which the exact test decides.
const COUNT_LIMIT: f64 = 16.0;
/// The range of `product` in which the fast tests run: `[2^-32, 2^32]`.
const PRODUCT_MIN: f64 = 1.0 / 4_294_967_296.0;
const PRODUCT_MAX: f64 = 4_294_967_296.0;
/// `product < e^count A_LO`: `delta >= -LL_TIE` for sure (see the module docs).
const A_LO: f64 = 1.0 + 5e-13;
/// `product > e^count A_HI`: `delta < -LL_TIE` for sure.
const A_HI: f64 = 1.0 + 1.5e-12;
/// `u product < e^count B_LO`: `u < exp(delta)` for sure.
const B_LO: f64 = 1.0 - 1e-12;
/// `u product > e^count B_HI`: `u >= exp(delta)` for sure.
const B_HI: f64 = 1.0 + 1e-12;

/// Metropolis-Hastings acceptance of `change`: the decision, and the random numbers drawn,
/// of `accept(change.delta, rng)`.
#[inline(always)]
pub(super) fn accept_change<R: Rng + ?Sized>(change: Change, rng: &mut R) -> bool {
    use rand::RngExt;
    let (c, p) = (change.count, change.product);
    // Non-short-circuit `&` (not `contains`, whose `&&` may compile to a branch per test):
    // one branch, which is almost always not taken. NaN fails every test.
    #[allow(
        clippy::manual_range_contains,
        reason = "one branch for the three tests"
    )]
    let in_range = (c.abs() <= COUNT_LIMIT) & (p >= PRODUCT_MIN) & (p <= PRODUCT_MAX);
    if !in_range {
        return accept(change.delta, rng);
    }
    let e = exp_kernel(c);
    if p < e * A_LO {
        return true;
    }
    // `p` is not NaN here (the range test above), and `e` is finite and positive.
    if p <= e * A_HI {
        return accept(change.delta, rng);
    }
    debug_assert!(change.delta < -LL_TIE);
    let u: f64 = rng.random();
    let w = u * p;
    if w < e * B_LO {
        return true;
    }
    if w > e * B_HI {
        return false;
    }
    u < libm::exp(change.delta)
}

#[cfg(test)]
mod tests {
    use super::{Change, accept_change};
    use crate::birl::steps::accept;
    use rand::{Rng, RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// The decision and the next draw of the generator after it, both ways.
    fn both(delta: f64, count: f64, product: f64, seed: u64) -> ((bool, u64), (bool, u64)) {
        let change = Change {
            delta,
            count,
            product,
        };
        let (mut a, mut b) = (
            ChaCha8Rng::seed_from_u64(seed),
            ChaCha8Rng::seed_from_u64(seed),
        );
        let fast = accept_change(change, &mut a);
        let exact = accept(delta, &mut b);
        ((fast, a.next_u64()), (exact, b.next_u64()))
    }

    /// Counts and products as the chain forms them (`delta = count - ln product`), spread
    /// over the fast tests' range and beyond it, and placed at `delta = -LL_TIE` and at
    /// `delta = ln u` for the uniform the test will draw, each moved by a few ulps either
    /// way: the decision and the generator's state match `accept` everywhere.
    #[test]
    fn decides_as_accept_at_and_around_every_boundary() {
        let mut rng = ChaCha8Rng::seed_from_u64(30);
        let mut cases = 0;
        for trial in 0..20_000u64 {
            let count = match trial % 4 {
                0 => rng.random_range(-1.0..1.0),
                1 => rng.random_range(-20.0..20.0),
                2 => 0.0,
                _ => rng.random_range(-1e-3..1e-3),
            };
            let seed = trial;
            // The uniform `accept` would draw from this seed.
            let u: f64 = ChaCha8Rng::seed_from_u64(seed).random();
            let targets = [
                // delta at -LL_TIE: ln p = count + LL_TIE.
                count + super::LL_TIE,
                // delta at ln u: ln p = count - ln u.
                count - libm::log(u.max(1e-300)),
                // anywhere.
                count + rng.random_range(-30.0..30.0),
                count + rng.random_range(-1e-11..1e-11),
            ];
            for target in targets {
                let p0 = libm::exp(target);
                for ulps in -20i64..=20 {
                    let p = f64::from_bits((p0.to_bits() as i64 + ulps * 2_000) as u64);
                    for p in [p, f64::from_bits((p0.to_bits() as i64 + ulps) as u64)] {
                        if !(p > 0.0 && p.is_finite()) {
                            continue;
                        }
                        let delta = count - libm::log(p);
                        let (fast, exact) = both(delta, count, p, seed);
                        assert_eq!(fast, exact, "count {count:e}, product {p:e}, u {u:e}");
                        cases += 1;
                    }
                }
            }
        }
        assert!(cases > 1_000_000);
    }

    /// A product the chain did not form (NaN) and counts or products outside the fast
    /// range take the exact test.
    #[test]
    fn outside_the_fast_range_decides_as_accept() {
        for (count, product) in [
            (0.0, f64::NAN),
            (17.0, 1.0),
            (-17.0, 1e-7),
            (0.5, 1e-12),
            (0.5, 1e12),
        ] {
            for seed in 0..1000 {
                let delta = if product.is_nan() {
                    -0.3
                } else {
                    count - libm::log(product)
                };
                let (fast, exact) = both(delta, count, product, seed);
                assert_eq!(fast, exact);
            }
        }
    }
}
