//! The fast PolicyWalk sampler behind [`super::policy_walk`].
//!
//! For the current policy pi it caches `M = (I - gamma P_pi)^-1` and, for every reward
//! coordinate i, the sensitivities `G[i][x][a] = gamma (P_a M)[x][i]` (how much Q(x, a)
//! moves, beyond the common r(x) term, when r_i moves by 1). Under a fixed policy Q is linear
//! in r, so a one-coordinate proposal updates every `Q(x, a) - Q(x, pi(x))` in O(|S||A|) and
//! shows at once whether pi is still optimal.
//!
//! * Policy unchanged (the common case): the softmax weights `exp(eta (Q - Q_pi))` of the
//!   demonstrated states change by factors `exp(eta d (G[i][x][a] - G[i][x][pi x]))` that
//!   depend only on (i, direction, pi); they are tabulated lazily and reused until the policy
//!   changes, so the step costs multiply-adds and one logarithm.
//! * A few states' actions change (typical when the policy does change; on dense random
//!   MDPs in a quarter to a third of all steps): `I - gamma P_pi` changes by a rank-k term,
//!   so policy iteration evaluates each candidate policy by the Woodbury identity in
//!   O(k |S| |A|) (the needed rows of `gamma (P_new - P_old) M` are differences of G
//!   entries), and on acceptance M and G are updated in O(k |S|^2 |A|) instead of rebuilt.
//! * More than [`MAX_SWITCHES`] states: warm-started policy iteration by LU and a rebuild.
//!
//! Everything that depends on the policy alone (M, G, the count slopes, the factor tables)
//! lives in a [`PolicyCache`]. The chain keeps the caches of the last few policies: on dense
//! MDPs it often crosses a policy boundary and comes back, and about half of all policy
//! changes then find their cache ready (low-rank updates are written out of place, so the
//! old policy's cache stays intact for free).
//!
//! M and G are rebuilt from scratch every [`REBUILD_EVERY`] low-rank updates, and the
//! incrementally tracked values every [`REFRESH_EVERY`] accepted moves, so rounding drift
//! stays negligible however long the chain runs.

use super::likelihood::DemoCounts;
use super::result::ChainStats;
use super::settings::{BirlConfig, BirlError, Grid};
use super::steps::{ChainOutcome, MAP_TIE, Recorder, accept, propose, random_start};
use crate::fastexp::exp_in_place;
use crate::mdp::{Mdp, MdpError, improvement_tol};
use rand::Rng;

/// Accepted moves between recomputations of `rel`, `w`, `z` and the log-likelihood.
const REFRESH_EVERY: usize = 1024;
/// Low-rank policy updates between rebuilds of M and G by LU.
const REBUILD_EVERY: usize = 128;
/// Policies differing from the cached one in more states than this are solved by LU.
const MAX_SWITCHES: usize = 8;
/// Policy-iteration rounds tried with low-rank evaluations before falling back to LU.
const MAX_LOW_RANK_ROUNDS: usize = 8;

/// The demonstration restricted to its states: `states[j]`, `n[j]` pairs there, and the
/// `[j][a]` counts.
struct DemoTable {
    states: Vec<usize>,
    /// `index[x]`: the j with `states[j] == x`.
    index: Vec<Option<usize>>,
    n: Vec<u32>,
    c: Vec<f64>,
}

/// An evaluated proposal (see [`Chain::evaluate`]).
enum Pending {
    /// The policy stays: apply factor-table `slot` for the move of coordinate `i`.
    SamePolicy {
        i: usize,
        k_new: i32,
        slot: usize,
        delta_ll: f64,
    },
    /// The policy changes to `pi_new`; `low_rank` says whether M and G can be updated.
    NewPolicy {
        i: usize,
        k_new: i32,
        low_rank: bool,
        ll_new: f64,
    },
}

/// Everything the sampler knows about the chain's current reward and policy.
pub(crate) struct Chain<'m> {
    mdp: &'m Mdp,
    n: usize,
    m: usize,
    eta: f64,
    grid: Grid,
    /// An action must beat the policy's by more than this to count as better.
    tol: f64,
    demo: DemoTable,

    /// Current grid point, reward and (optimal) policy.
    k: Vec<i32>,
    r: Vec<f64>,
    /// The current policy's cache (`cur.pi` is the chain's optimal policy) and those of
    /// recently left policies, most recent first.
    cur: PolicyCache,
    recent: Vec<PolicyCache>,
    max_recent: usize,
    next_id: u64,

    /// `[x][a]`: `Q(x, a) - Q(x, pi x)` for the current reward.
    rel: Vec<f64>,
    /// `[j][a]`: `exp(eta * rel)` for demonstrated states; `z[j]` their row sums.
    w: Vec<f64>,
    z: Vec<f64>,
    ll: f64,

    // Scratch space for proposals, kept to avoid allocating per step.
    cand: Vec<f64>,
    rel_new: Vec<f64>,
    w_new: Vec<f64>,
    z_new: Vec<f64>,
    r_new: Vec<f64>,
    pi_new: Vec<usize>,
    switched: Vec<usize>,
    /// Low-rank (Woodbury) evaluation of the policy `pi_new`, which differs from pi in the
    /// states `switched` (at most [`MAX_SWITCHES`]): rows
    /// `W_l = gamma (P_new(x_l) - P_old(x_l))^T M`, the small system `K = I - W E`, and its
    /// solution `[s | Wt] = K^-1 [W r_new | W]`.
    lr_w: Vec<f64>,
    lr_k: Vec<f64>,
    lr_rhs: Vec<f64>,

    accepted_since_refresh: usize,
    stats: ChainStats,
}

/// Memory the caches of recent policies may use (each holds M, G and factor tables).
const RECENT_CACHE_BYTES: usize = 4 << 20;
/// At most this many recent policies are kept.
const MAX_RECENT: usize = 8;

/// Everything that depends on the policy alone, valid for any reward.
struct PolicyCache {
    pi: Vec<usize>,
    /// `(I - gamma P_pi)^-1`, row-major.
    minv: Vec<f64>,
    /// `[i][x][a]`: `gamma * (P_a M)[x][i]`.
    g: Vec<f64>,
    /// Lazily filled `[i][x][a]`: `G[i][x][a] - G[i][x][pi x]`, how much `Q(x, a) - Q(x, pi x)`
    /// moves per unit of r_i (one flat block per coordinate, so a proposal's update is one
    /// vectorizable multiply-add); block i is valid when `relative_stamp[i]` equals `id`.
    relative: Vec<f64>,
    relative_stamp: Vec<u64>,
    /// `[i]`: `sum_{j,a} c(j,a) (G[i][x_j][a] - G[i][x_j][pi x_j])`, the slope of the count
    /// term of the log-likelihood along coordinate i.
    lin: Vec<f64>,
    /// Lazily filled `[i][direction][j][a]` softmax factors; a slot is valid when its stamp
    /// equals `id`.
    factors: Vec<f64>,
    factor_stamp: Vec<u64>,
    /// Unique among all contents this chain's caches ever held (never 0).
    id: u64,
    /// Low-rank updates since the last rebuild by LU.
    low_rank_updates: usize,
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
        let k = random_start(mdp.n_states(), grid, rng);
        Self::at(mdp, counts, eta, grid, k)
    }

    /// A chain positioned at grid point `k`.
    pub fn at(
        mdp: &'m Mdp,
        counts: &DemoCounts,
        eta: f64,
        grid: Grid,
        k: Vec<i32>,
    ) -> Result<Self, BirlError> {
        let (n, m) = (mdp.n_states(), mdp.n_actions());
        let r: Vec<f64> = k.iter().map(|&k| grid.value(k)).collect();
        let pi = mdp.policy_iteration(&r, None)?.policy;
        let states = counts.demonstrated_states();
        let mut index = vec![None; n];
        for (j, &x) in states.iter().enumerate() {
            index[x] = Some(j);
        }
        let demo = DemoTable {
            index,
            n: states.iter().map(|&x| counts.state_count(x)).collect(),
            c: states
                .iter()
                .flat_map(|&x| (0..m).map(move |a| f64::from(counts.count(x, a))))
                .collect(),
            states,
        };
        let d = demo.states.len();
        // The largest reward magnitude on the grid fixes the value scale for the tolerance.
        let tol = improvement_tol(mdp.gamma(), &[grid.value(grid.k_max)]);
        let mut chain = Self {
            mdp,
            n,
            m,
            eta,
            grid,
            tol,
            demo,
            k,
            r: r.clone(),
            cur: PolicyCache::new(n, m, d),
            recent: Vec::new(),
            max_recent: (RECENT_CACHE_BYTES / PolicyCache::bytes(n, m, d)).clamp(1, MAX_RECENT),
            next_id: 1,
            rel: vec![0.0; n * m],
            w: vec![0.0; d * m],
            z: vec![0.0; d],
            ll: 0.0,
            cand: vec![0.0; n * m],
            rel_new: vec![0.0; n * m],
            w_new: vec![0.0; d * m],
            z_new: vec![0.0; d],
            r_new: r,
            pi_new: pi.clone(),
            switched: Vec::with_capacity(n),
            lr_w: vec![0.0; MAX_SWITCHES * n],
            lr_k: vec![0.0; MAX_SWITCHES * MAX_SWITCHES],
            lr_rhs: vec![0.0; MAX_SWITCHES * (n + 1)],
            accepted_since_refresh: 0,
            stats: ChainStats::default(),
        };
        chain.cur.pi.copy_from_slice(&pi);
        chain.cur.build(mdp, &chain.demo, 1)?;
        chain.refresh_q();
        Ok(chain)
    }

    /// Runs `config.steps` proposals, tracking the MAP and, on request, samples and sums.
    ///
    /// On x86-64 CPUs with AVX2 the same code is compiled a second time with AVX2 enabled
    /// (wider SIMD for the O(|S|^2 |A|) updates). Only element-wise IEEE operations are
    /// vectorized and nothing is contracted into FMAs, so both versions give identical bits.
    pub fn run<R: Rng + ?Sized>(
        &mut self,
        config: &BirlConfig,
        rng: &mut R,
    ) -> Result<ChainOutcome, BirlError> {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU supports AVX2 (checked just above), the only requirement of a
            // `target_feature(enable = "avx2")` function.
            return unsafe { self.run_avx2(config, rng) };
        }
        self.run_portable(config, rng)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn run_avx2<R: Rng + ?Sized>(
        &mut self,
        config: &BirlConfig,
        rng: &mut R,
    ) -> Result<ChainOutcome, BirlError> {
        self.run_portable(config, rng)
    }

    #[inline(always)]
    fn run_portable<R: Rng + ?Sized>(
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
    #[inline(always)]
    fn step<R: Rng + ?Sized>(&mut self, rng: &mut R) -> Result<bool, BirlError> {
        self.stats.proposals += 1;
        let (i, dir) = propose(self.n, rng);
        if (self.k[i] + dir).abs() > self.grid.k_max {
            self.stats.out_of_box += 1;
            return Ok(false);
        }
        let (pending, delta_ll) = self.evaluate(i, dir)?;
        if !accept(delta_ll, rng) {
            return Ok(false);
        }
        self.commit(pending)?;
        self.stats.accepted += 1;
        Ok(true)
    }

    /// Coordinate ascent on the likelihood over grid neighbours: sweeps coordinates in order,
    /// moving each up by delta while that improves, then down while that improves, until a
    /// sweep changes nothing. Deterministic; the likelihood rises at every move, so it terminates.
    pub fn climb(&mut self) -> Result<(), BirlError> {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU supports AVX2 (checked just above), the only requirement of a
            // `target_feature(enable = "avx2")` function.
            return unsafe { self.climb_avx2() };
        }
        self.climb_portable()
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn climb_avx2(&mut self) -> Result<(), BirlError> {
        self.climb_portable()
    }

    #[inline(always)]
    fn climb_portable(&mut self) -> Result<(), BirlError> {
        loop {
            let mut improved = false;
            for i in 0..self.n {
                for dir in [1, -1] {
                    // Keep going while it pays (a line search along the coordinate).
                    while (self.k[i] + dir).abs() <= self.grid.k_max {
                        let (pending, delta_ll) = self.evaluate(i, dir)?;
                        if delta_ll <= MAP_TIE * (1.0 + self.ll.abs()) {
                            break;
                        }
                        self.commit(pending)?;
                        improved = true;
                    }
                }
            }
            if !improved {
                return Ok(());
            }
        }
    }

    /// The chain's current grid point.
    pub fn position(&self) -> &[i32] {
        &self.k
    }

    /// Evaluates moving coordinate `i` by `dir` grid steps (inside the box): returns the
    /// log-likelihood change and what [`Self::commit`] needs, with the candidate's data left
    /// in the scratch buffers (so commit must follow before the next evaluation).
    #[inline(always)]
    fn evaluate(&mut self, i: usize, dir: i32) -> Result<(Pending, f64), BirlError> {
        let k_new = self.k[i] + dir;
        let d = f64::from(dir) * self.grid.delta;
        let gi = self.cur.relative(i);
        // An OR of comparisons (not a running max) keeps the loop free of a serial dependency.
        let tol = self.tol;
        let mut improvable = false;
        for ((c, &r), &g) in self.cand.iter_mut().zip(&self.rel).zip(gi) {
            *c = r + d * g;
            improvable |= *c > tol;
        }
        if improvable {
            self.evaluate_new_policy(i, k_new)
        } else {
            Ok(self.evaluate_same_policy(i, dir, k_new))
        }
    }

    /// The policy stays optimal: the likelihood change follows from cached factors.
    #[inline(always)]
    fn evaluate_same_policy(&mut self, i: usize, dir: i32, k_new: i32) -> (Pending, f64) {
        let d = f64::from(dir) * self.grid.delta;
        let slot = self.cur.ensure_factors(
            i,
            dir,
            self.eta * f64::from(dir) * self.grid.delta,
            &self.demo,
        );
        let m = self.m;
        let dm = self.demo.states.len() * m;
        let f = &self.cur.factors[slot * dm..(slot + 1) * dm];
        let mut log_ratio = LogOfProduct::default();
        for j in 0..self.demo.states.len() {
            let wj = &self.w[j * m..(j + 1) * m];
            let fj = &f[j * m..(j + 1) * m];
            let mut z_new = 0.0;
            for a in 0..m {
                z_new += wj[a] * fj[a];
            }
            self.z_new[j] = z_new;
            log_ratio.push(z_new / self.z[j], self.demo.n[j]);
        }
        let delta_ll = self.eta * d * self.cur.lin[i] - log_ratio.finish();
        (
            Pending::SamePolicy {
                i,
                k_new,
                slot,
                delta_ll,
            },
            delta_ll,
        )
    }

    /// Some action beats the policy under the proposed reward: find the new optimal policy
    /// (low-rank evaluations when few states switch, policy iteration by LU otherwise) and
    /// the likelihood under it.
    #[inline(always)]
    fn evaluate_new_policy(&mut self, i: usize, k_new: i32) -> Result<(Pending, f64), BirlError> {
        self.stats.policy_solves += 1;
        self.r_new.copy_from_slice(&self.r);
        self.r_new[i] = self.grid.value(k_new);
        self.pi_new.copy_from_slice(&self.cur.pi);
        improve_from_relative(
            &self.cand,
            self.m,
            &mut self.pi_new,
            self.tol,
            &mut self.switched,
        );
        let low_rank = self.evaluate_switches();
        if !low_rank {
            let sol = self.mdp.policy_iteration(&self.r_new, Some(&self.pi_new))?;
            self.pi_new.copy_from_slice(&sol.policy);
            let m = self.m;
            for x in 0..self.n {
                let row = sol.q.row(x);
                let base = row[self.pi_new[x]];
                for (rel, q) in self.rel_new[x * m..(x + 1) * m].iter_mut().zip(row) {
                    *rel = q - base;
                }
            }
        }
        let ll_new = softmax(
            &self.demo,
            self.m,
            self.eta,
            &self.rel_new,
            &mut self.w_new,
            &mut self.z_new,
        );
        Ok((
            Pending::NewPolicy {
                i,
                k_new,
                low_rank,
                ll_new,
            },
            ll_new - self.ll,
        ))
    }

    /// Moves the chain to the evaluated proposal.
    #[inline(always)]
    fn commit(&mut self, pending: Pending) -> Result<(), BirlError> {
        match pending {
            Pending::SamePolicy {
                i,
                k_new,
                slot,
                delta_ll,
            } => {
                let dm = self.demo.states.len() * self.m;
                let f = &self.cur.factors[slot * dm..(slot + 1) * dm];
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
            }
            Pending::NewPolicy {
                i,
                k_new,
                low_rank,
                ll_new,
            } => {
                self.k[i] = k_new;
                std::mem::swap(&mut self.r, &mut self.r_new);
                std::mem::swap(&mut self.rel, &mut self.rel_new);
                std::mem::swap(&mut self.w, &mut self.w_new);
                std::mem::swap(&mut self.z, &mut self.z_new);
                self.ll = ll_new;
                if self.pi_new != self.cur.pi {
                    self.stats.policy_changes += 1;
                    self.switch_cache(low_rank)?;
                }
            }
        }
        Ok(())
    }

    /// Makes `pi_new` the current policy: its cache from the recent ones if it is there,
    /// else derived from the current cache by the pending low-rank update (written into the
    /// least recently used buffer) or rebuilt by LU.
    #[inline(always)]
    fn switch_cache(&mut self, low_rank: bool) -> Result<(), MdpError> {
        if let Some(j) = self.recent.iter().position(|c| c.pi == self.pi_new) {
            let entry = self.recent.remove(j);
            let old = std::mem::replace(&mut self.cur, entry);
            self.recent.insert(0, old);
            return Ok(());
        }
        let (n, m, d) = (self.n, self.m, self.demo.states.len());
        let mut dest = if self.recent.len() >= self.max_recent {
            self.recent.pop()
        } else {
            None
        }
        .unwrap_or_else(|| PolicyCache::new(n, m, d));
        self.next_id += 1;
        let rebuild = !low_rank || self.cur.low_rank_updates + 1 >= REBUILD_EVERY;
        if rebuild {
            dest.pi.copy_from_slice(&self.pi_new);
            dest.build(self.mdp, &self.demo, self.next_id)?;
        } else {
            dest.derive(
                &self.cur,
                &self.switched,
                &self.pi_new,
                &self.lr_rhs,
                &self.demo,
                self.next_id,
            );
        }
        let old = std::mem::replace(&mut self.cur, dest);
        self.recent.insert(0, old);
        if rebuild {
            self.refresh_q();
        }
        Ok(())
    }

    /// Policy iteration from `pi_new` (pi improved once; `switched` lists where they differ)
    /// under `r_new`, evaluating each policy by the Woodbury identity against the cached M:
    /// `V_new = V + M E K^-1 W r_new` with `W = gamma D^T M` (D the changed rows of P) and
    /// `K = I - W E`, hence `Q_new(x, a) = Q(x, a) + sum_l s_l G[x_l][x][a]` with
    /// `s = K^-1 W r_new`.
    /// Leaves the optimal policy's relative Q-values in `rel_new` and returns true, or returns
    /// false when too many states switch (the caller then uses LU).
    #[inline(always)]
    fn evaluate_switches(&mut self) -> bool {
        let (n, m) = (self.n, self.m);
        for _ in 0..MAX_LOW_RANK_ROUNDS {
            let k = self.switched.len();
            if k == 0 || k > MAX_SWITCHES {
                return false;
            }
            let stride = n + 1;
            for (l, &x) in self.switched.iter().enumerate() {
                // gamma W_l = gamma (P_new(x) - P_old(x))^T M is a difference of two entries
                // of G per coordinate: no O(|S|^2) product needed.
                let w = &mut self.lr_w[l * n..(l + 1) * n];
                let (new, old) = (self.pi_new[x], self.cur.pi[x]);
                for (i, w) in w.iter_mut().enumerate() {
                    let row = &self.cur.g[(i * n + x) * m..(i * n + x + 1) * m];
                    *w = row[new] - row[old];
                }
                for (l2, &x2) in self.switched.iter().enumerate() {
                    let identity = if l == l2 { 1.0 } else { 0.0 };
                    self.lr_k[l * k + l2] = identity - w[x2];
                }
                let rhs = &mut self.lr_rhs[l * stride..(l + 1) * stride];
                rhs[0] = w.iter().zip(&self.r_new).map(|(a, b)| a * b).sum();
                rhs[1..].copy_from_slice(w);
            }
            if !solve_small(
                k,
                &mut self.lr_k[..k * k],
                &mut self.lr_rhs[..k * stride],
                stride,
            ) {
                return false;
            }
            let tol = self.tol;
            let mut improvable = false;
            for (y, (out, cand)) in self
                .rel_new
                .chunks_exact_mut(m)
                .zip(self.cand.chunks_exact(m))
                .enumerate()
            {
                let b = self.pi_new[y];
                for (o, &c) in out.iter_mut().zip(cand) {
                    *o = c - cand[b];
                }
                for (l, &x) in self.switched.iter().enumerate() {
                    let s = self.lr_rhs[l * stride];
                    let gy = &self.cur.g[(x * n + y) * m..(x * n + y + 1) * m];
                    let base = gy[b];
                    for (o, &g) in out.iter_mut().zip(gy) {
                        *o += s * (g - base);
                    }
                }
                for &v in out.iter() {
                    improvable |= v > tol;
                }
            }
            if !improvable {
                return true;
            }
            // Another round of policy improvement, still measured against the cached pi.
            self.switched.clear();
            for x in 0..n {
                let row = &self.rel_new[x * m..(x + 1) * m];
                let best = row.iter().copied().fold(f64::NEG_INFINITY, f64::max);
                if best > row[self.pi_new[x]] + self.tol {
                    self.pi_new[x] = row
                        .iter()
                        .position(|&v| v == best)
                        .unwrap_or(self.pi_new[x]);
                }
                if self.pi_new[x] != self.cur.pi[x] {
                    self.switched.push(x);
                }
            }
        }
        false
    }

    /// Recomputes `rel`, `w`, `z` and the log-likelihood from `M` and `r`.
    fn refresh_q(&mut self) {
        let (n, m) = (self.n, self.m);
        let v: Vec<f64> = (0..n)
            .map(|y| {
                self.cur.minv[y * n..(y + 1) * n]
                    .iter()
                    .zip(&self.r)
                    .map(|(a, b)| a * b)
                    .sum()
            })
            .collect();
        let q = self.mdp.q_from_values_unchecked(&self.r, &v);
        for x in 0..n {
            let row = q.row(x);
            let base = row[self.cur.pi[x]];
            for (rel, q) in self.rel[x * m..(x + 1) * m].iter_mut().zip(row) {
                *rel = q - base;
            }
        }
        self.ll = softmax(&self.demo, m, self.eta, &self.rel, &mut self.w, &mut self.z);
        self.accepted_since_refresh = 0;
    }
}

impl PolicyCache {
    fn new(n: usize, m: usize, d: usize) -> Self {
        Self {
            pi: vec![0; n],
            minv: vec![0.0; n * n],
            g: vec![0.0; n * n * m],
            relative: vec![0.0; n * n * m],
            relative_stamp: vec![0; n],
            lin: vec![0.0; n],
            factors: vec![0.0; n * 2 * d * m],
            factor_stamp: vec![0; 2 * n],
            id: 0,
            low_rank_updates: 0,
        }
    }

    /// Approximate size of one cache in bytes.
    fn bytes(n: usize, m: usize, d: usize) -> usize {
        8 * (n * n + 2 * n * n * m + 2 * n * d * m + 6 * n)
    }

    /// M, G and the count slopes for `self.pi`, by LU.
    fn build(&mut self, mdp: &Mdp, demo: &DemoTable, id: u64) -> Result<(), MdpError> {
        let (n, m) = (mdp.n_states(), mdp.n_actions());
        let inverse = mdp
            .policy_system(&self.pi)
            .lu()
            .try_inverse()
            .ok_or(MdpError::Singular)?;
        for y in 0..n {
            for i in 0..n {
                self.minv[y * n + i] = inverse[(y, i)];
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
                for (i, &v) in acc.iter().enumerate() {
                    self.g[(i * n + x) * m + a] = gamma * v;
                }
            }
        }
        for i in 0..n {
            let gi = &self.g[i * n * m..(i + 1) * n * m];
            let mut slope = 0.0;
            for (j, &x) in demo.states.iter().enumerate() {
                let row = &gi[x * m..(x + 1) * m];
                let base = row[self.pi[x]];
                let counts = &demo.c[j * m..(j + 1) * m];
                for (c, g) in counts.iter().zip(row) {
                    slope += c * (g - base);
                }
            }
            self.lin[i] = slope;
        }
        self.id = id;
        self.low_rank_updates = 0;
        Ok(())
    }

    /// Fills `self` with the cache of `pi_new`, which differs from `from.pi` in the states
    /// `switched`, after a successful [`Chain::evaluate_switches`] left
    /// `Wt = K^-1 W` in columns 1.. of `lr_rhs`:
    /// `M' = M + U Wt` with `U = M E`, `G'[i] = G[i] + sum_l Wt[l][i] G[x_l]`, and the count
    /// slopes by the same low-rank terms. Out of place, so `from` stays valid for `from.pi`.
    #[inline(always)]
    fn derive(
        &mut self,
        from: &PolicyCache,
        switched: &[usize],
        pi_new: &[usize],
        lr_rhs: &[f64],
        demo: &DemoTable,
        id: u64,
    ) {
        let n = from.pi.len();
        let nm = from.g.len() / n;
        let m = nm / n;
        let k = switched.len();
        let stride = n + 1;
        let wt = |l: usize| &lr_rhs[l * stride + 1..(l + 1) * stride];
        // Count slopes: lin[i] = sum_{j,a} c~(j,a) G[i][x_j][a] with c~ = c - n_j [a = pi x_j];
        // both c~ (at switched demonstrated states) and G change.
        self.lin.copy_from_slice(&from.lin);
        for &x in switched {
            if let Some(j) = demo.index[x] {
                let n_j = f64::from(demo.n[j]);
                let (new, old) = (pi_new[x], from.pi[x]);
                for (i, lin) in self.lin.iter_mut().enumerate() {
                    let row = &from.g[(i * n + x) * m..(i * n + x + 1) * m];
                    *lin -= n_j * (row[new] - row[old]);
                }
            }
        }
        for (l, &x_l) in switched.iter().enumerate() {
            let block = &from.g[x_l * nm..(x_l + 1) * nm];
            let mut beta = 0.0;
            for (j, &x) in demo.states.iter().enumerate() {
                let row = &block[x * m..(x + 1) * m];
                let counts = &demo.c[j * m..(j + 1) * m];
                for (c, g) in counts.iter().zip(row) {
                    beta += c * g;
                }
                beta -= f64::from(demo.n[j]) * row[pi_new[x]];
            }
            for (lin, &w) in self.lin.iter_mut().zip(wt(l)) {
                *lin += w * beta;
            }
        }
        for y in 0..n {
            let dst = &mut self.minv[y * n..(y + 1) * n];
            dst.copy_from_slice(&from.minv[y * n..(y + 1) * n]);
            for (l, &x) in switched.iter().enumerate() {
                let u = from.minv[y * n + x];
                for (d, &w) in dst.iter_mut().zip(wt(l)) {
                    *d += u * w;
                }
            }
        }
        for i in 0..n {
            let dst = &mut self.g[i * nm..(i + 1) * nm];
            let src = &from.g[i * nm..(i + 1) * nm];
            let coef = |l: usize| lr_rhs[l * stride + 1 + i];
            let block = |l: usize| &from.g[switched[l] * nm..(switched[l] + 1) * nm];
            // Two blocks per pass halve the traffic on G.
            let mut l = if k >= 2 {
                let (c0, c1, b0, b1) = (coef(0), coef(1), block(0), block(1));
                for (((d, &s), &x0), &x1) in dst.iter_mut().zip(src).zip(b0).zip(b1) {
                    *d = (s + c0 * x0) + c1 * x1;
                }
                2
            } else {
                let (c0, b0) = (coef(0), block(0));
                for ((d, &s), &x0) in dst.iter_mut().zip(src).zip(b0) {
                    *d = s + c0 * x0;
                }
                1
            };
            while l + 1 < k {
                let (c0, c1, b0, b1) = (coef(l), coef(l + 1), block(l), block(l + 1));
                for ((d, &x0), &x1) in dst.iter_mut().zip(b0).zip(b1) {
                    *d = (*d + c0 * x0) + c1 * x1;
                }
                l += 2;
            }
            if l < k {
                let (c0, b0) = (coef(l), block(l));
                for (d, &x0) in dst.iter_mut().zip(b0) {
                    *d += c0 * x0;
                }
            }
        }
        self.pi.copy_from_slice(pi_new);
        self.id = id;
        self.low_rank_updates = from.low_rank_updates + 1;
    }

    /// Block i of `relative`, computed from G if stale. The same subtraction as writing
    /// `G[i][x][a] - G[i][x][pi x]` where it is used, so the bits are the same.
    #[inline(always)]
    fn relative(&mut self, i: usize) -> &[f64] {
        let n = self.pi.len();
        let nm = self.g.len() / n;
        let m = nm / n;
        let block = i * nm..(i + 1) * nm;
        if self.relative_stamp[i] != self.id {
            for ((out, row), &p) in self.relative[block.clone()]
                .chunks_exact_mut(m)
                .zip(self.g[block.clone()].chunks_exact(m))
                .zip(&self.pi)
            {
                let base = row[p];
                for (o, &g) in out.iter_mut().zip(row) {
                    *o = g - base;
                }
            }
            self.relative_stamp[i] = self.id;
        }
        &self.relative[block]
    }

    /// Returns the factor-table slot for (i, direction of `scale`), filling it if stale:
    /// `exp(scale * (G[i][x_j][a] - G[i][x_j][pi x_j]))` with `scale = eta * d`.
    #[inline(always)]
    fn ensure_factors(&mut self, i: usize, dir: i32, scale: f64, demo: &DemoTable) -> usize {
        let slot = 2 * i + usize::from(dir < 0);
        if self.factor_stamp[slot] == self.id {
            return slot;
        }
        let n = self.pi.len();
        let m = self.g.len() / (n * n);
        let dm = demo.states.len() * m;
        self.relative(i);
        let gi = &self.relative[i * n * m..(i + 1) * n * m];
        let table = &mut self.factors[slot * dm..(slot + 1) * dm];
        for (j, &x) in demo.states.iter().enumerate() {
            for (t, &g) in table[j * m..(j + 1) * m]
                .iter_mut()
                .zip(&gi[x * m..(x + 1) * m])
            {
                *t = scale * g;
            }
        }
        exp_in_place(table);
        self.factor_stamp[slot] = self.id;
        slot
    }
}

/// Softmax weights `w = exp(eta rel)` of the demonstrated states, their row sums `z`, and
/// the log-likelihood `sum_j [sum_a c(j,a) eta rel(x_j,a)] - n_j ln z_j`.
#[inline(always)]
fn softmax(demo: &DemoTable, m: usize, eta: f64, rel: &[f64], w: &mut [f64], z: &mut [f64]) -> f64 {
    let mut count_term = 0.0;
    for (j, &x) in demo.states.iter().enumerate() {
        let counts = &demo.c[j * m..(j + 1) * m];
        for ((w, &rel), &c) in w[j * m..(j + 1) * m]
            .iter_mut()
            .zip(&rel[x * m..(x + 1) * m])
            .zip(counts)
        {
            *w = eta * rel;
            count_term += c * *w;
        }
    }
    exp_in_place(w);
    let mut log_z = LogOfProduct::default();
    for (j, z) in z.iter_mut().enumerate() {
        *z = w[j * m..(j + 1) * m].iter().sum();
        log_z.push(*z, demo.n[j]);
    }
    count_term - log_z.finish()
}

/// `ln prod base_j^{n_j}` with one logarithm for the whole product unless it would leave a
/// safe range, in which case the partial product is folded into a running sum of logs.
#[derive(Default)]
struct LogOfProduct {
    logs: f64,
    product: Option<f64>,
}

impl LogOfProduct {
    #[inline(always)]
    fn push(&mut self, base: f64, power: u32) {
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

    fn finish(self) -> f64 {
        self.logs + self.product.map_or(0.0, libm::log)
    }
}

/// Policy improvement from values relative to the current policy (same argmax as from Q);
/// records the states that switched.
#[inline(always)]
fn improve_from_relative(
    rel: &[f64],
    m: usize,
    policy: &mut [usize],
    tol: f64,
    switched: &mut Vec<usize>,
) {
    switched.clear();
    for (x, (row, current)) in rel.chunks_exact(m).zip(policy.iter_mut()).enumerate() {
        // First index of the maximum, by strict comparisons.
        let mut best = 0;
        for a in 1..m {
            if row[a] > row[best] {
                best = a;
            }
        }
        if row[best] > row[*current] + tol {
            *current = best;
            switched.push(x);
        }
    }
}

/// Solves `A X = B` in place (A is k x k, B is k x `stride`, both row-major) by Gaussian
/// elimination with partial pivoting; X replaces B. Returns false if A is singular.
fn solve_small(k: usize, a: &mut [f64], b: &mut [f64], stride: usize) -> bool {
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

/// `base^n` by repeated squaring (deterministic, unlike `powi`, whose precision may vary
/// between platforms).
#[inline(always)]
fn pow_u32(base: f64, mut n: u32) -> f64 {
    if n == 1 {
        return base;
    }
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

#[cfg(test)]
mod tests {
    use super::{Chain, LogOfProduct, pow_u32, solve_small};
    use crate::birl::likelihood::DemoCounts;
    use crate::birl::settings::BirlConfig;
    use crate::mdp::Mdp;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// The AVX2 build of the sampler loop (used when the CPU has it) and the portable build
    /// must give identical bits: same visits, same tracked log-likelihood, same caches.
    #[test]
    fn portable_and_dispatched_loops_agree_bit_for_bit() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let (n, m) = (9, 4);
        let p: Vec<Vec<Vec<f64>>> = (0..m)
            .map(|_| {
                (0..n)
                    .map(|_| {
                        let row: Vec<f64> = (0..n).map(|_| rng.random::<f64>()).collect();
                        let sum: f64 = row.iter().sum();
                        row.into_iter().map(|v| v / sum).collect()
                    })
                    .collect()
            })
            .collect();
        let mdp = Mdp::new(0.9, p).unwrap();
        let demos: Vec<(usize, usize)> = (0..30).map(|i| (i % n, (i * 7) % m)).collect();
        let counts = DemoCounts::new(&mdp, &demos).unwrap();
        let config = BirlConfig {
            steps: 5000,
            keep_samples: true,
            ..BirlConfig::default()
        };
        let grid = config.validate().unwrap();
        let run = |portable: bool| {
            let mut rng = ChaCha8Rng::seed_from_u64(11);
            let mut chain = Chain::start(&mdp, &counts, config.eta, grid, &mut rng).unwrap();
            let outcome = if portable {
                chain.run_portable(&config, &mut rng).unwrap()
            } else {
                chain.run(&config, &mut rng).unwrap()
            };
            (
                outcome.map_k,
                outcome.samples,
                chain.ll.to_bits(),
                chain.cur.g.clone(),
            )
        };
        let (a, b) = (run(true), run(false));
        assert_eq!(a.0, b.0);
        assert_eq!(a.1, b.1);
        assert_eq!(a.2, b.2);
        assert!(
            a.3.iter()
                .zip(&b.3)
                .all(|(x, y)| x.to_bits() == y.to_bits())
        );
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
    }

    #[test]
    fn pow_by_squaring() {
        assert_eq!(pow_u32(2.0, 0), 1.0);
        assert_eq!(pow_u32(2.0, 10), 1024.0);
        assert_eq!(pow_u32(0.5, 3), 0.125);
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
}
