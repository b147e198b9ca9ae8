//! The fast PolicyWalk sampler behind [`crate::birl::policy_walk`].
//!
//! For the current policy pi it caches `M = (I - gamma P_pi)^-1` and, for every reward
//! coordinate i, the sensitivities `G[i][x][a] = gamma (P_a M)[x][i]` (how much Q(x, a)
//! moves, beyond the common r(x) term, when r_i moves by 1). Under a fixed policy Q is linear
//! in r, so a one-coordinate proposal updates every `Q(x, a) - Q(x, pi(x))` in O(|S||A|) and
//! shows at once whether pi is still optimal. The softmax weights `exp(eta (Q - Q_pi))` of
//! demonstrated states change by factors `exp(eta d (G[i][x][a] - G[i][x][pi x]))` that
//! depend only on (i, direction, pi): they are tabulated lazily and reused until the policy
//! changes. A step that keeps the policy therefore costs multiply-adds and one logarithm;
//! only a proposal that changes the optimal policy runs policy iteration (warm-started) and
//! rebuilds the cache.

use crate::birl::{
    BirlConfig, BirlError, ChainOutcome, ChainStats, DemoCounts, Grid, Samples, accept, propose,
    random_start,
};
use crate::mdp::{Mdp, MdpError, improvement_tol};
use rand::Rng;

/// Recompute the incrementally updated quantities from scratch after this many accepted
/// moves, so rounding drift stays at the 1e-13 level however long the chain runs.
const REFRESH_EVERY: usize = 1024;

/// Everything the sampler knows about the chain's current reward and policy.
pub(crate) struct Chain<'m> {
    mdp: &'m Mdp,
    n: usize,
    m: usize,
    eta: f64,
    grid: Grid,
    /// An action must beat the policy's by more than this to count as better.
    tol: f64,

    /// Demonstrated states, their pair counts and their `[j][a]` counts.
    demo_states: Vec<usize>,
    demo_n: Vec<u32>,
    demo_c: Vec<f64>,

    /// Current grid point and reward.
    k: Vec<i32>,
    r: Vec<f64>,
    pi: Vec<usize>,

    /// `(I - gamma P_pi)^-1`, row-major.
    minv: Vec<f64>,
    /// `[i][x][a]`: `gamma * (P_a M)[x][i]`.
    g: Vec<f64>,
    /// `[i]`: `sum_{x,a} c(x,a) (G[i][x][a] - G[i][x][pi x])`, the slope of the count term.
    lin: Vec<f64>,
    /// Lazily filled `[i][direction][j][a]` softmax factors, valid when the stamp matches.
    factors: Vec<f64>,
    factor_stamp: Vec<u64>,
    generation: u64,

    /// `[x][a]`: `Q(x, a) - Q(x, pi x)` for the current reward.
    rel: Vec<f64>,
    /// `[j][a]`: `exp(eta * rel)` for demonstrated states; `z[j]` their row sums.
    w: Vec<f64>,
    z: Vec<f64>,
    ll: f64,

    cand: Vec<f64>,
    z_new: Vec<f64>,
    accepted_since_refresh: usize,
    stats: ChainStats,
}

impl<'m> Chain<'m> {
    /// Random grid start, policy iteration from scratch, cache for that policy.
    pub fn start<R: Rng + ?Sized>(
        mdp: &'m Mdp,
        counts: &DemoCounts,
        eta: f64,
        grid: Grid,
        rng: &mut R,
    ) -> Result<Self, BirlError> {
        let (n, m) = (mdp.n_states(), mdp.n_actions());
        let k = random_start(n, grid, rng);
        let r: Vec<f64> = k.iter().map(|&k| grid.value(k)).collect();
        let pi = mdp.policy_iteration(&r, None)?.policy;
        let demo_states = counts.demonstrated_states();
        let demo_n = demo_states.iter().map(|&x| counts.state_count(x)).collect();
        let demo_c = demo_states
            .iter()
            .flat_map(|&x| (0..m).map(move |a| f64::from(counts.count(x, a))))
            .collect();
        let d = demo_states.len();
        // The largest reward magnitude on the grid fixes the value scale for the tolerance.
        let tol = improvement_tol(mdp.gamma(), &[grid.value(grid.k_max)]);
        let mut chain = Self {
            mdp,
            n,
            m,
            eta,
            grid,
            tol,
            demo_states,
            demo_n,
            demo_c,
            k,
            r,
            pi,
            minv: vec![0.0; n * n],
            g: vec![0.0; n * n * m],
            lin: vec![0.0; n],
            factors: vec![0.0; n * 2 * d * m],
            factor_stamp: vec![0; 2 * n],
            generation: 0,
            rel: vec![0.0; n * m],
            w: vec![0.0; d * m],
            z: vec![0.0; d],
            ll: 0.0,
            cand: vec![0.0; n * m],
            z_new: vec![0.0; d],
            accepted_since_refresh: 0,
            stats: ChainStats::default(),
        };
        chain.build_cache()?;
        chain.refresh_q();
        Ok(chain)
    }

    /// Runs `config.steps` proposals, tracking the MAP and, on request, samples and sums.
    pub fn run<R: Rng + ?Sized>(
        &mut self,
        config: &BirlConfig,
        rng: &mut R,
    ) -> Result<ChainOutcome, BirlError> {
        let mut recorder = Recorder::new(config, self.grid, &self.k, self.ll);
        for step in 0..config.steps {
            let moved = self.step(rng)?;
            recorder.record(step, &self.k, self.ll, moved);
        }
        Ok(recorder.finish(self.stats))
    }

    /// One proposal; returns whether it was accepted.
    fn step<R: Rng + ?Sized>(&mut self, rng: &mut R) -> Result<bool, BirlError> {
        self.stats.proposals += 1;
        let (i, dir) = propose(self.n, rng);
        let k_new = self.k[i] + dir;
        if k_new.abs() > self.grid.k_max {
            self.stats.out_of_box += 1;
            return Ok(false);
        }
        let d = f64::from(dir) * self.grid.delta;
        let m = self.m;
        let gi = &self.g[i * self.n * m..(i + 1) * self.n * m];
        let mut most_improved = f64::NEG_INFINITY;
        for x in 0..self.n {
            let row = &gi[x * m..(x + 1) * m];
            let base = row[self.pi[x]];
            let rel = &self.rel[x * m..(x + 1) * m];
            let cand = &mut self.cand[x * m..(x + 1) * m];
            for a in 0..m {
                let v = rel[a] + d * (row[a] - base);
                cand[a] = v;
                most_improved = most_improved.max(v);
            }
        }
        let accepted = if most_improved > self.tol {
            self.policy_changing_step(i, k_new, rng)?
        } else {
            self.same_policy_step(i, dir, k_new, rng)
        };
        if accepted {
            self.stats.accepted += 1;
        }
        Ok(accepted)
    }

    /// The policy stays optimal: the likelihood change follows from cached factors.
    fn same_policy_step<R: Rng + ?Sized>(
        &mut self,
        i: usize,
        dir: i32,
        k_new: i32,
        rng: &mut R,
    ) -> bool {
        let d = f64::from(dir) * self.grid.delta;
        let slot = self.ensure_factors(i, dir);
        let m = self.m;
        let dm = self.demo_states.len() * m;
        let f = &self.factors[slot * dm..(slot + 1) * dm];
        // ln prod_j (z'_j / z_j)^{n_j}, folding the product into a sum of logs whenever it
        // leaves a safe range, so one logarithm usually suffices.
        let mut log_ratio = 0.0;
        let mut prod = 1.0;
        for j in 0..self.demo_states.len() {
            let wj = &self.w[j * m..(j + 1) * m];
            let fj = &f[j * m..(j + 1) * m];
            let mut z_new = 0.0;
            for a in 0..m {
                z_new += wj[a] * fj[a];
            }
            self.z_new[j] = z_new;
            prod *= pow_u32(z_new / self.z[j], self.demo_n[j]);
            if !(1e-150..1e150).contains(&prod) {
                log_ratio += libm::log(prod);
                prod = 1.0;
            }
        }
        log_ratio += libm::log(prod);
        let delta_ll = self.eta * d * self.lin[i] - log_ratio;
        if !accept(delta_ll, rng) {
            return false;
        }
        std::mem::swap(&mut self.rel, &mut self.cand);
        for (w, f) in self.w.iter_mut().zip(f) {
            *w *= f;
        }
        std::mem::swap(&mut self.z, &mut self.z_new);
        self.ll += delta_ll;
        self.k[i] = k_new;
        self.r[i] = self.grid.value(k_new);
        self.accepted_since_refresh += 1;
        if self.accepted_since_refresh >= REFRESH_EVERY {
            self.refresh_q();
        }
        true
    }

    /// Some action beats the policy under the proposed reward: warm-started policy
    /// iteration from the improved policy, likelihood from scratch, cache rebuilt on accept.
    fn policy_changing_step<R: Rng + ?Sized>(
        &mut self,
        i: usize,
        k_new: i32,
        rng: &mut R,
    ) -> Result<bool, BirlError> {
        self.stats.policy_solves += 1;
        let mut r_new = self.r.clone();
        r_new[i] = self.grid.value(k_new);
        let mut pi_new = self.pi.clone();
        improve_from_relative(&self.cand, self.m, &mut pi_new, self.tol);
        let q = loop {
            let v = self.mdp.policy_values(&pi_new, &r_new)?;
            let q = self.mdp.q_from_values_unchecked(&r_new, &v);
            if !q.improve_policy(&mut pi_new, self.tol) {
                break q;
            }
        };
        let m = self.m;
        let mut rel_new = vec![0.0; self.n * m];
        for x in 0..self.n {
            let row = q.row(x);
            let base = row[pi_new[x]];
            for a in 0..m {
                rel_new[x * m + a] = row[a] - base;
            }
        }
        let (w_new, z_new, ll_new) = self.softmax_state(&rel_new);
        if !accept(ll_new - self.ll, rng) {
            return Ok(false);
        }
        self.k[i] = k_new;
        self.r = r_new;
        self.rel = rel_new;
        self.w = w_new;
        self.z = z_new;
        self.ll = ll_new;
        if pi_new != self.pi {
            self.stats.policy_changes += 1;
            self.pi = pi_new;
            self.build_cache()?;
        }
        Ok(true)
    }

    /// `M`, `G` and the count slopes for the current policy; invalidates the factor tables.
    fn build_cache(&mut self) -> Result<(), MdpError> {
        let (n, m) = (self.n, self.m);
        let inverse = self
            .mdp
            .policy_system(&self.pi)
            .lu()
            .try_inverse()
            .ok_or(MdpError::Singular)?;
        for y in 0..n {
            for i in 0..n {
                self.minv[y * n + i] = inverse[(y, i)];
            }
        }
        let gamma = self.mdp.gamma();
        let mut acc = vec![0.0; n];
        for a in 0..m {
            for x in 0..n {
                acc.fill(0.0);
                for (y, &p) in self.mdp.row(a, x).iter().enumerate() {
                    if p != 0.0 {
                        let my = &self.minv[y * n..(y + 1) * n];
                        for (acc, &mv) in acc.iter_mut().zip(my) {
                            *acc += p * mv;
                        }
                    }
                }
                for (i, &v) in acc.iter().enumerate() {
                    self.g[(i * n + x) * m + a] = gamma * v;
                }
            }
        }
        for i in 0..n {
            let gi = &self.g[i * n * m..(i + 1) * n * m];
            let mut slope = 0.0;
            for (j, &x) in self.demo_states.iter().enumerate() {
                let row = &gi[x * m..(x + 1) * m];
                let base = row[self.pi[x]];
                let counts = &self.demo_c[j * m..(j + 1) * m];
                for (c, g) in counts.iter().zip(row) {
                    slope += c * (g - base);
                }
            }
            self.lin[i] = slope;
        }
        self.generation += 1;
        Ok(())
    }

    /// Returns the factor-table slot for (i, dir), filling it if stale.
    fn ensure_factors(&mut self, i: usize, dir: i32) -> usize {
        let slot = 2 * i + usize::from(dir < 0);
        if self.factor_stamp[slot] == self.generation {
            return slot;
        }
        let (n, m) = (self.n, self.m);
        let dm = self.demo_states.len() * m;
        let scale = self.eta * f64::from(dir) * self.grid.delta;
        let gi = &self.g[i * n * m..(i + 1) * n * m];
        let table = &mut self.factors[slot * dm..(slot + 1) * dm];
        for (j, &x) in self.demo_states.iter().enumerate() {
            let row = &gi[x * m..(x + 1) * m];
            let base = row[self.pi[x]];
            for a in 0..m {
                table[j * m + a] = libm::exp(scale * (row[a] - base));
            }
        }
        self.factor_stamp[slot] = self.generation;
        slot
    }

    /// Recomputes `rel`, `w`, `z` and the log-likelihood from `M` and `r`.
    fn refresh_q(&mut self) {
        let (n, m) = (self.n, self.m);
        let v: Vec<f64> = (0..n)
            .map(|y| {
                self.minv[y * n..(y + 1) * n]
                    .iter()
                    .zip(&self.r)
                    .map(|(a, b)| a * b)
                    .sum()
            })
            .collect();
        let q = self.mdp.q_from_values_unchecked(&self.r, &v);
        for x in 0..n {
            let row = q.row(x);
            let base = row[self.pi[x]];
            for (rel, q) in self.rel[x * m..(x + 1) * m].iter_mut().zip(row) {
                *rel = q - base;
            }
        }
        let rel = std::mem::take(&mut self.rel);
        let (w, z, ll) = self.softmax_state(&rel);
        self.rel = rel;
        self.w = w;
        self.z = z;
        self.ll = ll;
        self.accepted_since_refresh = 0;
    }

    /// Softmax weights, their sums and the log-likelihood for relative Q-values `rel`.
    fn softmax_state(&self, rel: &[f64]) -> (Vec<f64>, Vec<f64>, f64) {
        let m = self.m;
        let d = self.demo_states.len();
        let mut w = vec![0.0; d * m];
        let mut z = vec![0.0; d];
        let mut ll = 0.0;
        for (j, &x) in self.demo_states.iter().enumerate() {
            let mut count_term = 0.0;
            for a in 0..m {
                let e = self.eta * rel[x * m + a];
                w[j * m + a] = libm::exp(e);
                z[j] += w[j * m + a];
                count_term += self.demo_c[j * m + a] * e;
            }
            ll += count_term - f64::from(self.demo_n[j]) * libm::log(z[j]);
        }
        (w, z, ll)
    }
}

/// Policy improvement from values relative to the current policy (same argmax as from Q).
fn improve_from_relative(rel: &[f64], m: usize, policy: &mut [usize], tol: f64) {
    for (x, current) in policy.iter_mut().enumerate() {
        let row = &rel[x * m..(x + 1) * m];
        let best = row.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        if best > row[*current] + tol {
            *current = row.iter().position(|&v| v == best).unwrap_or(*current);
        }
    }
}

/// `base^n` by repeated squaring (deterministic, unlike `powi`, whose precision may vary
/// between platforms).
fn pow_u32(base: f64, mut n: u32) -> f64 {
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

/// Relative margin by which a visit's log-likelihood must exceed the best so far to become
/// the new MAP (see [`Recorder::record`]).
const MAP_TIE: f64 = 1e-9;

/// Tracks what the caller asked to keep while a sampler runs: the MAP visit, the samples
/// and their sums (as grid integers, so the mean has no rounding drift).
pub(crate) struct Recorder {
    grid: Grid,
    burn_in: usize,
    best_ll: f64,
    map_k: Vec<i32>,
    k_sums: Option<Vec<i64>>,
    n_summed: usize,
    samples: Option<Samples>,
}

impl Recorder {
    pub fn new(config: &BirlConfig, grid: Grid, k_start: &[i32], ll_start: f64) -> Self {
        let n = k_start.len();
        let kept = config.steps.saturating_sub(config.burn_in);
        Self {
            grid,
            burn_in: config.burn_in,
            best_ll: ll_start,
            map_k: k_start.to_vec(),
            k_sums: config.posterior_mean.then(|| vec![0; n]),
            n_summed: 0,
            samples: config.keep_samples.then(|| Samples::new(n, kept)),
        }
    }

    /// Called after proposal `step` with the chain's (possibly unchanged) position.
    pub fn record(&mut self, step: usize, k: &[i32], ll: f64, moved: bool) {
        // Rewards that differ by a constant have exactly the same likelihood, so near-ties are
        // common: a later visit must beat the best by more than rounding error to replace it.
        if moved && ll > self.best_ll + MAP_TIE * (1.0 + self.best_ll.abs()) {
            self.best_ll = ll;
            self.map_k.copy_from_slice(k);
        }
        if step < self.burn_in {
            return;
        }
        if let Some(sums) = &mut self.k_sums {
            for (s, &k) in sums.iter_mut().zip(k) {
                *s += i64::from(k);
            }
            self.n_summed += 1;
        }
        if let Some(samples) = &mut self.samples {
            let grid = self.grid;
            samples.push(k.iter().map(|&k| grid.value(k)));
        }
    }

    pub fn finish(self, stats: ChainStats) -> ChainOutcome {
        ChainOutcome {
            map_k: self.map_k,
            grid: self.grid,
            stats,
            k_sums: self.k_sums,
            n_summed: self.n_summed,
            samples: self.samples,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::pow_u32;

    #[test]
    fn pow_by_squaring() {
        assert_eq!(pow_u32(2.0, 0), 1.0);
        assert_eq!(pow_u32(2.0, 10), 1024.0);
        assert_eq!(pow_u32(0.5, 3), 0.125);
    }
}
