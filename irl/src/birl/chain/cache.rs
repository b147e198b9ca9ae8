//! [`PolicyCache`]: everything the sampler knows about one policy, valid for any reward.
//!
//! `M = (I - gamma P_pi)^-1` and the sensitivities `G[i][x][a] = gamma (P_a M)[x][i]` (how
//! much Q(x, a) moves, beyond the common r(x) term, when r_i moves by 1), built by LU or
//! derived from a neighbouring policy's cache by a low-rank (Woodbury) update. Entries
//! outside the MDP's reachability [`Pattern`] are 0 in exact arithmetic: M keeps them
//! exactly 0, and G does not store them at all (only the rows `pattern.rows(i)` of each
//! coordinate, about a quarter of all on the recycling MDP), so a low-rank update copies
//! and touches only what can be non-zero. A proposal along coordinate i needs the relative
//! sensitivities `G[i][x][a] - G[i][x][pi x]`; it forms them from G's rows as it goes
//! (`numeric::axpy_relative_above`), which is cheaper than keeping a second copy that every
//! policy change would invalidate.

use super::numeric::{add_scaled, dims};
use super::pattern::Pattern;
use crate::mdp::{Mdp, MdpError};

/// Everything that depends on the policy alone.
pub(super) struct PolicyCache {
    pub pi: Vec<usize>,
    /// `(I - gamma P_pi)^-1`, row-major, 0 where the pattern says y cannot reach i.
    pub minv: Vec<f64>,
    /// `gamma * (P_a M)[x][i]` for the rows x of `pattern.rows(i)`, coordinate after
    /// coordinate (row (i, x) at `pattern.slot(i, x) * mp`), padded to `mp` lanes with zeros;
    /// the rows outside the pattern are 0 and not stored.
    pub g: Vec<f64>,
    /// One row of `mp` zeros: [`Self::g_row`] of a row outside the pattern.
    zeros: Vec<f64>,
    /// Unique among all contents this chain's caches ever held (never 0).
    pub id: u64,
    /// Low-rank updates since the last rebuild by LU.
    pub low_rank_updates: usize,
    n: usize,
    m: usize,
    mp: usize,
}

impl PolicyCache {
    pub fn new(n: usize, m: usize, mp: usize, pattern_rows: usize) -> Self {
        Self {
            pi: vec![0; n],
            minv: vec![0.0; n * n],
            g: vec![0.0; pattern_rows * mp],
            zeros: vec![0.0; mp],
            id: 0,
            low_rank_updates: 0,
            n,
            m,
            mp,
        }
    }

    /// Approximate size of one cache in bytes, as the number of recent caches kept was
    /// fixed with (it still counts the relative sensitivities the cache no longer stores:
    /// fewer kept caches would change which policies are derived afresh, and so the bits).
    pub fn bytes(n: usize, mp: usize, pattern_rows: usize) -> usize {
        8 * (n * n + 2 * pattern_rows * mp + 3 * n)
    }

    /// Row x of `G[i]` (`mp` lanes; zeros outside the pattern).
    #[inline(always)]
    pub fn g_row<const M: usize>(&self, i: usize, x: usize, pattern: &Pattern) -> &[f64] {
        let mp = dims::<M>(self.m, self.mp).1;
        match pattern.slot(i, x) {
            Some(s) => &self.g[s * mp..(s + 1) * mp],
            None => &self.zeros,
        }
    }

    /// M and G for `self.pi`, by LU, masked to the pattern (entries that are 0 in exact
    /// arithmetic become exactly 0).
    ///
    /// On x86-64 CPUs with AVX2 compiled a second time with AVX2 enabled, like the sampler
    /// loop (G's row sums `acc += p M[y]` are element-wise, so the same bits).
    pub fn build(&mut self, mdp: &Mdp, pattern: &Pattern, id: u64) -> Result<(), MdpError> {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU supports AVX2 (checked just above), the only requirement of a
            // `target_feature(enable = "avx2")` function.
            return unsafe { self.build_avx2(mdp, pattern, id) };
        }
        self.build_portable(mdp, pattern, id)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn build_avx2(&mut self, mdp: &Mdp, pattern: &Pattern, id: u64) -> Result<(), MdpError> {
        self.build_portable(mdp, pattern, id)
    }

    #[inline(always)]
    fn build_portable(&mut self, mdp: &Mdp, pattern: &Pattern, id: u64) -> Result<(), MdpError> {
        let (n, m, mp) = (self.n, self.m, self.mp);
        let inverse = mdp
            .policy_system(&self.pi)
            .lu()
            .try_inverse()
            .ok_or(MdpError::Singular)?;
        for y in 0..n {
            for i in 0..n {
                self.minv[y * n + i] = if pattern.reaches(y, i) {
                    inverse[(y, i)]
                } else {
                    0.0
                };
            }
        }
        let gamma = mdp.gamma();
        let mut acc = vec![0.0; n];
        for a in 0..m {
            for x in 0..n {
                acc.fill(0.0);
                for (y, &p) in mdp.row(a, x).iter().enumerate() {
                    if p != 0.0 {
                        let my = &self.minv[y * n..(y + 1) * n];
                        for (acc, &mv) in acc.iter_mut().zip(my) {
                            *acc += p * mv;
                        }
                    }
                }
                // Outside the pattern acc is exactly 0 (M is masked), so nothing is lost.
                for (i, &v) in acc.iter().enumerate() {
                    if let Some(s) = pattern.slot(i, x) {
                        self.g[s * mp + a] = gamma * v;
                    }
                }
            }
        }
        self.id = id;
        self.low_rank_updates = 0;
        Ok(())
    }

    /// Fills `self` with the cache of `pi_new`, which differs from `from.pi` in the states
    /// `switched`, after a successful low-rank evaluation left `Wt = K^-1 W` in columns 1..
    /// of `lr_rhs` (rows of stride n + 1, masked to the pattern):
    /// `M' = M + U Wt` with `U = M E`, and `G'[i] = G[i] + sum_l Wt[l][i] G[x_l]`. Only
    /// entries inside the pattern change; each receives its terms in the order of l.
    /// Out of place, so `from` stays valid for `from.pi`.
    pub fn derive<const M: usize>(
        &mut self,
        from: &PolicyCache,
        switched: &[usize],
        pi_new: &[usize],
        lr_rhs: &[f64],
        pattern: &Pattern,
        id: u64,
    ) {
        let (n, mp) = (self.n, dims::<M>(self.m, self.mp).1);
        let stride = n + 1;
        self.minv.copy_from_slice(&from.minv);
        self.g.copy_from_slice(&from.g);
        for (l, &x_l) in switched.iter().enumerate() {
            let wt = &lr_rhs[l * stride + 1..(l + 1) * stride];
            pattern.for_each_reaching(x_l, |y| {
                let u = from.minv[y * n + x_l];
                for (d, &w) in self.minv[y * n..(y + 1) * n].iter_mut().zip(wt) {
                    *d += u * w;
                }
            });
            let (rows, first) = (pattern.rows(x_l), pattern.rows_offset(x_l));
            for (i, &c) in wt.iter().enumerate() {
                if c == 0.0 {
                    continue;
                }
                for (src, &x) in (first..).zip(rows) {
                    // x reaches x_l and x_l reaches i (c != 0), so x reaches i: the slot
                    // always exists.
                    if let Some(dst) = pattern.slot(i, x) {
                        add_scaled(
                            &mut self.g[dst * mp..(dst + 1) * mp],
                            c,
                            &from.g[src * mp..(src + 1) * mp],
                        );
                    }
                }
            }
        }
        self.pi.copy_from_slice(pi_new);
        self.id = id;
        self.low_rank_updates = from.low_rank_updates + 1;
    }
}

#[cfg(test)]
mod tests {
    use super::super::numeric::padded;
    use super::{Pattern, PolicyCache};
    use crate::mdp::Mdp;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// The dispatched build (AVX2 where the CPU has it) and the portable one give the same
    /// M and G, bit for bit, on random MDPs with sparse and dense rows.
    #[test]
    fn dispatched_and_portable_builds_agree_bit_for_bit() {
        let mut rng = ChaCha8Rng::seed_from_u64(32);
        for case in 0..200 {
            let (n, m) = (1 + case % 19, 1 + case % 7);
            let p: Vec<Vec<Vec<f64>>> = (0..m)
                .map(|_| {
                    (0..n)
                        .map(|x| {
                            let mut row: Vec<f64> = (0..n)
                                .map(|_| {
                                    if case % 2 == 0 && rng.random::<f64>() < 0.8 {
                                        0.0
                                    } else {
                                        rng.random::<f64>()
                                    }
                                })
                                .collect();
                            row[x] += 1e-3;
                            let sum: f64 = row.iter().sum();
                            row.into_iter().map(|v| v / sum).collect()
                        })
                        .collect()
                })
                .collect();
            let mdp = Mdp::new([0.5, 0.9, 0.99][case % 3], p).unwrap();
            let pattern = Pattern::new(n, m, |a, x| mdp.row(a, x), &vec![None; n]);
            let pi: Vec<usize> = (0..n).map(|_| rng.random_range(0..m)).collect();
            let build = |portable: bool| {
                let mut cache = PolicyCache::new(n, m, padded(m), pattern.total_rows());
                cache.pi.copy_from_slice(&pi);
                if portable {
                    cache.build_portable(&mdp, &pattern, 1).unwrap();
                } else {
                    cache.build(&mdp, &pattern, 1).unwrap();
                }
                let bits = |v: &[f64]| v.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
                (bits(&cache.minv), bits(&cache.g))
            };
            assert_eq!(build(true), build(false), "case {case}");
        }
    }
}
