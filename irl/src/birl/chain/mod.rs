//! The fast PolicyWalk sampler behind [`super::policy_walk`].
//!
//! For the current policy pi it caches `M = (I - gamma P_pi)^-1` and, for every reward
//! coordinate i, the sensitivities `G[i][x][a] = gamma (P_a M)[x][i]` (module `cache`).
//! Under a fixed policy Q is linear in r, so a proposal along coordinate i moves
//! `Q(x, a) - Q(x, pi x)` by `d (G[i][x][a] - G[i][x][pi x])`, and only in the rows x from
//! which i can be reached (module `pattern`: about 4 of 17 on the recycling MDP, all of
//! them on a dense MDP). A step therefore costs:
//!
//! * the update of those rows and the test whether pi is still optimal there;
//! * if it is (the common case), the softmax normalisers of the demonstrated states among
//!   those rows (one vectorized `exp` per action) and one logarithm for the likelihood
//!   change; every other state's terms are unchanged;
//! * if some action beats pi (module `switches`): policy iteration that evaluates each
//!   candidate by the Woodbury identity against the cached M while few states switch, and
//!   on acceptance a rank-k update of M and G confined to the rows that reach a switched
//!   state; more than [`MAX_SWITCHES`] states fall back to LU.
//!
//! The chain keeps the caches of the last few policies: it often crosses a policy boundary
//! and comes back, and then finds its cache ready (low-rank updates are written out of
//! place, so the old policy's cache stays intact). M and G are rebuilt from scratch every
//! [`REBUILD_EVERY`] low-rank updates, and the tracked values every [`REFRESH_EVERY`]
//! accepted moves, so rounding drift stays negligible however long the chain runs.

mod accept;
#[cfg(target_arch = "x86_64")]
mod avx2;
mod cache;
mod numeric;
mod pattern;
mod switches;

use super::likelihood::DemoCounts;
use super::result::ChainStats;
use super::settings::{BirlConfig, BirlError, Grid};
use super::steps::{ChainOutcome, MAP_TIE, Recorder, propose, random_start};
use crate::fastexp::exp_in_place;
use crate::mdp::{Mdp, MdpError, improvement_tol};
use accept::{Change, accept_change};
use cache::PolicyCache;
use numeric::{
    LANES, LogOfProduct, at, at_mut, axpy_relative_above, dims, lane_sum_compact, log_inline,
    padded, pow_bits_lanes, row, row_mut, scaled_compact_dot,
};
use pattern::{NO_DEMO, Pattern, for_each_bit};
use rand::Rng;

/// Action counts the sampler is compiled for separately (row loops with fixed trip counts);
/// other counts run the generic build (`Chain<0>`), which gives the same bits.
const SPECIALISED: usize = 6;

/// Runs a PolicyWalk chain from a random start (see [`Chain::start`] and [`Chain::run`]),
/// with the sampler specialised for the MDP's action count where there is such a build;
/// returns what it visited and its [`Layout`].
pub(crate) fn run_chain<R: Rng + ?Sized>(
    mdp: &Mdp,
    counts: &DemoCounts,
    config: &BirlConfig,
    grid: Grid,
    rng: &mut R,
) -> Result<(ChainOutcome, Layout), BirlError> {
    let layout = Layout::new(mdp, counts);
    if mdp.n_actions() == SPECIALISED {
        let mut chain = Chain::<SPECIALISED>::start(mdp, layout, config.eta, grid, rng)?;
        let outcome = chain.run(config, rng)?;
        return Ok((outcome, chain.into_layout()));
    }
    let mut chain = Chain::<0>::start(mdp, layout, config.eta, grid, rng)?;
    let outcome = chain.run(config, rng)?;
    Ok((outcome, chain.into_layout()))
}

/// The grid point that coordinate ascent reaches from `k` (see [`Chain::climb`]), with the
/// sampler specialised like [`run_chain`]; `layout` is [`Layout::new`] of `mdp` and the
/// demonstration.
pub(crate) fn climb_from(
    mdp: &Mdp,
    layout: Layout,
    eta: f64,
    grid: Grid,
    k: Vec<i32>,
) -> Result<Vec<i32>, BirlError> {
    if mdp.n_actions() == SPECIALISED {
        let mut climber = Chain::<SPECIALISED>::at(mdp, layout, eta, grid, k)?;
        climber.climb()?;
        return Ok(climber.position().to_vec());
    }
    let mut climber = Chain::<0>::at(mdp, layout, eta, grid, k)?;
    climber.climb()?;
    Ok(climber.position().to_vec())
}

/// Accepted moves between recomputations of `rel`, `z`, `ct` and the log-likelihood.
const REFRESH_EVERY: usize = 1024;
/// Low-rank policy updates between rebuilds of M and G by LU.
const REBUILD_EVERY: usize = 128;
/// Policies differing from the cached one in more states than this are solved by LU.
const MAX_SWITCHES: usize = 8;
/// Memory the caches of recent policies may use (each holds M and G).
const RECENT_CACHE_BYTES: usize = 4 << 20;
/// At most this many recent policies are kept.
const MAX_RECENT: usize = 8;

/// What a chain derives from the MDP and the demonstration alone, before it knows a reward:
/// the demonstration's table and the reachability pattern. A walk keeps its chain's, so
/// that the MAP refinement's climb (on the same MDP and demonstration) need not derive them
/// again.
#[derive(Debug, Clone)]
pub(crate) struct Layout {
    demo: DemoTable,
    pattern: Pattern,
}

impl Layout {
    pub(crate) fn new(mdp: &Mdp, counts: &DemoCounts) -> Self {
        let (n, m) = (mdp.n_states(), mdp.n_actions());
        let demo = demo_table(counts, n, m);
        let pattern = Pattern::new(n, m, |a, x| mdp.row(a, x), &demo.index);
        Layout { demo, pattern }
    }
}

/// The demonstration restricted to its states: `states[j]`, `n[j]` pairs there, and the
/// `[j][a]` counts (compact rows of `m`, like the exponentials' buffer).
#[derive(Debug, Clone)]
struct DemoTable {
    states: Vec<usize>,
    /// `index[x]`: the j with `states[j] == x`.
    index: Vec<Option<usize>>,
    /// The demonstrated states as a bitset over the states (64 a word).
    bits: Vec<u64>,
    n: Vec<u32>,
    c: Vec<f64>,
    /// Bit length of the largest `n[j]`: the trip count of [`pow_bits`].
    n_bits: u32,
    /// Whether a product of likelihood ratios over any set of demonstrated states stays
    /// inside the range where [`LogOfProduct`] keeps it unfolded (see
    /// [`Chain::likelihood_change`]), so one logarithm of the plain product gives its bits.
    plain_product: bool,
}

/// An evaluated proposal (see [`Chain::evaluate`]); the changed rows wait in the scratch
/// buffers.
enum Pending {
    /// The policy stays: the proposal's rows are in `cand`.
    SamePolicy { i: usize, k_new: i32, delta_ll: f64 },
    /// The policy changes to `pi_new` (all values in `rel_new`); `low_rank` says whether M
    /// and G can be updated rather than rebuilt.
    NewPolicy {
        i: usize,
        k_new: i32,
        low_rank: bool,
        delta_ll: f64,
    },
}

/// Everything the sampler knows about the chain's current reward and policy.
pub(crate) struct Chain<'m, const M: usize> {
    mdp: &'m Mdp,
    n: usize,
    m: usize,
    /// Row length of action values: `m` padded to whole SIMD vectors.
    mp: usize,
    eta: f64,
    grid: Grid,
    /// An action must beat the policy's by more than this to count as better.
    tol: f64,
    demo: DemoTable,
    pattern: Pattern,

    /// Current grid point, reward and (optimal) policy.
    k: Vec<i32>,
    r: Vec<f64>,
    /// The current policy's cache (`cur.pi` is the chain's optimal policy) and those of
    /// recently left policies, most recent first. Boxed, so that moving a cache between the
    /// two moves a pointer, not the struct (a call of `memcpy` per move).
    cur: Box<PolicyCache>,
    #[allow(
        clippy::vec_box,
        reason = "a Box moves as a pointer; the caches rotate through this list"
    )]
    recent: Vec<Box<PolicyCache>>,
    max_recent: usize,
    next_id: u64,

    /// `[x][a]` (padded with zeros): `Q(x, a) - Q(x, pi x)` for the current reward.
    rel: Vec<f64>,
    /// `[j]`: `sum_a exp(eta rel(x_j, a))`, the softmax normaliser of demonstrated state j.
    z: Vec<f64>,
    /// `[j]`: `eta sum_a c(j, a) rel(x_j, a)`, its count term.
    ct: Vec<f64>,
    /// `sum_j ct[j] - n_j ln z[j]`.
    ll: f64,

    // Scratch space for proposals, kept to avoid allocating per step.
    /// The proposal's rows (`pattern.rows(i)` in order) under the proposed reward: with
    /// `rel` on the other rows, what policy iteration starts from.
    cand: Vec<f64>,
    /// Relative values under the new policy, when it changes: valid on the rows `affected`
    /// marks (the others equal `rel`'s and are not written), so a policy solve copies no
    /// whole `rel` and its commit copies only those rows.
    rel_new: Vec<f64>,
    r_new: Vec<f64>,
    pi_new: Vec<usize>,
    switched: Vec<usize>,
    /// Bitset of the rows where `rel_new` may differ from `rel`.
    affected: Vec<u64>,
    /// The demonstrated states (j) whose terms a pending proposal changes, their rows of
    /// `eta * rel` (then their exponentials) in `expbuf`, and their new terms. `expbuf` holds
    /// only the real lanes (compact rows of `m`, the last padded to whole SIMD vectors with
    /// zeros), so `exp` runs on a quarter fewer lanes than the padded rows have.
    changed: Vec<usize>,
    expbuf: Vec<f64>,
    z_new: Vec<f64>,
    ct_new: Vec<f64>,
    /// Low-rank (Woodbury) evaluation of `pi_new`, which differs from pi in the states
    /// `switched` (at most [`MAX_SWITCHES`]): rows `W_l = gamma (P_new(x_l) - P_old(x_l))^T M`,
    /// the small system `K = I - W E`, and its solution `[s | Wt] = K^-1 [W r_new | W]`.
    lr_w: Vec<f64>,
    lr_k: Vec<f64>,
    lr_rhs: Vec<f64>,

    accepted_since_refresh: usize,
    stats: ChainStats,
    /// Whether the loop running now is the AVX2 build (set by `run_avx2` and `climb_avx2`
    /// for their duration), so that the 6-action build may use the kernels of `avx2`.
    avx2: bool,
}

impl<'m, const M: usize> Chain<'m, M> {
    /// Random grid start, policy iteration from scratch, cache for that policy.
    pub fn start<R: Rng + ?Sized>(
        mdp: &'m Mdp,
        layout: Layout,
        eta: f64,
        grid: Grid,
        rng: &mut R,
    ) -> Result<Self, BirlError> {
        let k = random_start(mdp.n_states(), grid, rng);
        Self::at(mdp, layout, eta, grid, k)
    }

    /// A chain positioned at grid point `k`; `layout` is [`Layout::new`] of `mdp` and the
    /// demonstration.
    pub fn at(
        mdp: &'m Mdp,
        layout: Layout,
        eta: f64,
        grid: Grid,
        k: Vec<i32>,
    ) -> Result<Self, BirlError> {
        let (n, m) = (mdp.n_states(), mdp.n_actions());
        assert!(
            M == 0 || M == m,
            "a chain specialised for {M} actions, MDP with {m}"
        );
        let mp = padded(m);
        let r: Vec<f64> = k.iter().map(|&k| grid.value(k)).collect();
        let pi = mdp.policy_iteration(&r, None)?.policy;
        let Layout { demo, pattern } = layout;
        let d = demo.states.len();
        let rows = pattern.total_rows();
        // The largest reward magnitude on the grid fixes the value scale for the tolerance.
        let tol = improvement_tol(mdp.gamma(), &[grid.value(grid.k_max)]);
        let mut chain = Self {
            mdp,
            n,
            m,
            mp,
            eta,
            grid,
            tol,
            k,
            r: r.clone(),
            cur: Box::new(PolicyCache::new(n, m, mp, rows)),
            recent: Vec::new(),
            max_recent: (RECENT_CACHE_BYTES / PolicyCache::bytes(n, mp, rows)).clamp(1, MAX_RECENT),
            next_id: 1,
            rel: vec![0.0; n * mp],
            z: vec![0.0; d],
            ct: vec![0.0; d],
            ll: 0.0,
            cand: vec![0.0; n * mp],
            rel_new: vec![0.0; n * mp],
            r_new: r,
            pi_new: pi.clone(),
            switched: Vec::with_capacity(n),
            affected: vec![0; pattern.words()],
            changed: Vec::with_capacity(d),
            expbuf: vec![0.0; d * m + LANES],
            z_new: vec![0.0; d],
            ct_new: vec![0.0; d],
            lr_w: vec![0.0; MAX_SWITCHES * n],
            lr_k: vec![0.0; MAX_SWITCHES * MAX_SWITCHES],
            lr_rhs: vec![0.0; MAX_SWITCHES * (n + 1)],
            accepted_since_refresh: 0,
            stats: ChainStats::default(),
            avx2: false,
            demo,
            pattern,
        };
        chain.check_layout();
        chain.cur.pi.copy_from_slice(&pi);
        chain.cur.build(mdp, &chain.pattern, 1)?;
        chain.refresh_q();
        Ok(chain)
    }

    /// Runs `config.steps` proposals, tracking the MAP and, on request, samples and sums.
    ///
    /// On x86-64 CPUs with AVX2 the same code is compiled a second time with AVX2 enabled
    /// (wider SIMD for the row updates). Only element-wise IEEE operations are vectorized
    /// and nothing is contracted into FMAs, so both versions give identical bits.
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
        self.avx2 = true;
        let outcome = self.run_portable(config, rng);
        self.avx2 = false;
        outcome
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
        let (pending, change) = self.evaluate(i, dir)?;
        if !accept_change(change, rng) {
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
        self.avx2 = true;
        let climbed = self.climb_portable();
        self.avx2 = false;
        climbed
    }

    #[inline(always)]
    fn climb_portable(&mut self) -> Result<(), BirlError> {
        loop {
            let mut improved = false;
            for i in 0..self.n {
                for dir in [1, -1] {
                    // Keep going while it pays (a line search along the coordinate).
                    while (self.k[i] + dir).abs() <= self.grid.k_max {
                        let (pending, change) = self.evaluate(i, dir)?;
                        if change.delta <= MAP_TIE * (1.0 + self.ll.abs()) {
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

    /// The action count and padded row length (see [`dims`]).
    #[inline(always)]
    fn dims(&self) -> (usize, usize) {
        dims::<M>(self.m, self.mp)
    }

    /// The padded row length of action values.
    #[inline(always)]
    fn mp(&self) -> usize {
        self.dims().1
    }

    /// The chain's current grid point.
    pub fn position(&self) -> &[i32] {
        &self.k
    }

    /// The chain's [`Layout`], for another chain on the same MDP and demonstration.
    pub fn into_layout(self) -> Layout {
        Layout {
            demo: self.demo,
            pattern: self.pattern,
        }
    }

    /// Evaluates moving coordinate `i` by `dir` grid steps (inside the box): returns the
    /// log-likelihood change (with its parts, for [`accept_change`]) and what [`Self::commit`] needs, with the candidate's data left
    /// in the scratch buffers (so commit must follow before the next evaluation).
    #[inline(always)]
    fn evaluate(&mut self, i: usize, dir: i32) -> Result<(Pending, Change), BirlError> {
        let k_new = self.k[i] + dir;
        let d = f64::from(dir) * self.grid.delta;
        let (m, mp) = self.dims();
        // SAFETY: i < n: `step` draws it by `propose(n)`, `climb` runs it over 0..n.
        let (first, rows, _) = unsafe { self.pattern.coordinate(i) };
        // Slices and the tolerance in locals: through the `Vec`s, every store into `cand`
        // reloaded the buffers' pointers (the store may alias the chain's fields).
        let (cand, g, rel, pi) = (
            &mut self.cand[..],
            &self.cur.g[..],
            &self.rel[..],
            &self.cur.pi[..],
        );
        let tol = self.tol;
        let mut improvable = false;
        for (r, &x) in rows.iter().enumerate() {
            // SAFETY: `check_layout`: x < n (`rel`, `pi` and `cand` hold n rows, and r is
            // below the n rows of a coordinate) and slot first + r < total rows (`g`'s).
            let (cand, g, rel, pi_x) = unsafe {
                (
                    row_mut(cand, r, mp),
                    row(g, first + r, mp),
                    row(rel, x, mp),
                    at(pi, x),
                )
            };
            improvable |= axpy_relative_above(cand, rel, d, g, g[pi_x], m, tol);
        }
        if improvable {
            self.evaluate_new_policy(i, k_new)
        } else {
            Ok(self.evaluate_same_policy(i, k_new))
        }
    }

    /// The policy stays optimal: only the demonstrated states among the proposal's rows
    /// change their terms.
    #[inline(always)]
    fn evaluate_same_policy(&mut self, i: usize, k_new: i32) -> (Pending, Change) {
        let (m, mp) = self.dims();
        // SAFETY: i < n, as in `evaluate`.
        let (_, _, rows_demo) = unsafe { self.pattern.coordinate(i) };
        // The staged states are counted in a local and written through the buffer's
        // pointer: `Vec::push` stored the length and reloaded the chain's buffers after
        // every row (its store may alias them).
        let (eta, changed) = (self.eta, self.changed.as_mut_ptr());
        let (expbuf, ct_new) = (&mut self.expbuf[..], &mut self.ct_new[..]);
        let (cand, counts) = (&self.cand[..], &self.demo.c[..]);
        let mut c = 0;
        for (r, &j) in rows_demo.iter().enumerate() {
            if j != NO_DEMO {
                let j = j as usize;
                // SAFETY: `check_layout`: r < n (`cand`'s rows), j < d, and c < d since
                // each demonstrated state appears at most once among a coordinate's rows
                // (`expbuf` holds d rows of m and more, `demo.c` and `ct_new` d rows, and
                // `changed` has capacity d).
                unsafe {
                    let (out, cand) = (row_mut(expbuf, c, m), row(cand, r, mp));
                    *at_mut(ct_new, c) = scaled_compact_dot(out, eta, cand, row(counts, j, m));
                    changed.add(c).write(j);
                }
                c += 1;
            }
        }
        // SAFETY: the first c entries were written above, and c <= d <= capacity.
        unsafe { self.changed.set_len(c) };
        let change = self.likelihood_change();
        let delta_ll = change.delta;
        (Pending::SamePolicy { i, k_new, delta_ll }, change)
    }

    /// Stages demonstrated state j as the next of the `changed` states: its row of
    /// `eta * rel` (the first m lanes of the padded row `rel_row`) into `expbuf`, and its new
    /// count term into `ct_new`.
    #[inline(always)]
    fn stage_demo(&mut self, j: usize, rel_row: &[f64]) {
        let m = self.dims().0;
        let c = self.changed.len();
        let (out, counts) = (
            &mut self.expbuf[c * m..(c + 1) * m],
            &self.demo.c[j * m..(j + 1) * m],
        );
        self.ct_new[c] = scaled_compact_dot(out, self.eta, rel_row, counts);
        self.changed.push(j);
    }

    /// Fills `z_new` for the `changed` states from their rows of `eta * rel` in `expbuf`,
    /// with the bits of the padded rows' lane sums (`numeric::lane_sum_compact`); their
    /// count terms are in `ct_new` already. `avx2`: whether the caller is the AVX2 loop (the
    /// field `avx2`); then the 6-action build sums the exponentials in registers
    /// (`avx2::exp_lane_sums`), else `expbuf`'s rows are replaced by their exponentials and
    /// summed from there.
    #[inline(always)]
    fn demo_terms(&mut self, avx2: bool) {
        let m = self.dims().0;
        let rows = self.changed.len();
        // Whole SIMD vectors: the padding lanes hold zeros, whose exponentials are unused.
        // One store of LANES zeros covers them (a `fill` of the exact range was a call of
        // `memset`).
        let lanes = (rows * m).next_multiple_of(LANES);
        // SAFETY: rows <= d and `expbuf` holds d * m + LANES values.
        unsafe {
            let tail = self
                .expbuf
                .as_mut_ptr()
                .add(rows * m)
                .cast::<[f64; LANES]>();
            tail.write_unaligned([0.0; LANES]);
        }
        let mut first = 0;
        #[cfg(target_arch = "x86_64")]
        if M == avx2::ACTIONS && avx2 {
            // SAFETY: `avx2` is true only while `run_avx2` or `climb_avx2` runs, which
            // `run` and `climb` call only on CPUs with AVX2.
            first = unsafe { avx2::exp_lane_sums(&self.expbuf, rows, &mut self.z_new) };
            if first == rows {
                return;
            }
        }
        // Whole vectors from row `first` on (the AVX2 kernel stops at an even row).
        // SAFETY: as above; first * m <= rows * m <= lanes.
        let padded = unsafe { self.expbuf.get_unchecked_mut(first * m..lanes) };
        exp_in_place(padded);
        for r in first..rows {
            // SAFETY: as above, r < rows <= d.
            unsafe { *at_mut(&mut self.z_new, r) = lane_sum_compact(row(&self.expbuf, r, m)) };
        }
    }

    /// The log-likelihood change if the `changed` states take their new terms:
    /// `sum (ct_new - ct) - ln prod (z_new / z)^n_j`, with its two parts (the product NaN
    /// where it is not formed as one plain product).
    #[inline(always)]
    fn likelihood_change(&mut self) -> Change {
        self.demo_terms(self.avx2);
        let mut count = 0.0;
        if self.demo.plain_product {
            // Every partial product stays in LogOfProduct's range: the same products, the
            // same single logarithm, without its per-factor range tests.
            // The powers LANES states at a time (vector code), multiplied in in order.
            let (bits, mut product) = (self.demo.n_bits, 1.0);
            for (first, js) in (0..).step_by(LANES).zip(self.changed.chunks(LANES)) {
                let (mut ratio, mut n) = ([1.0; LANES], [0; LANES]);
                for (l, &j) in js.iter().enumerate() {
                    let r = first + l;
                    // SAFETY: r < d and j < d (see `demo_terms`); all five hold d values.
                    unsafe {
                        ratio[l] = at(&self.z_new, r) / at(&self.z, j);
                        n[l] = u64::from(at(&self.demo.n, j));
                        count += at(&self.ct_new, r) - at(&self.ct, j);
                    }
                }
                for &power in &pow_bits_lanes(ratio, n, bits)[..js.len()] {
                    product *= power;
                }
            }
            return Change {
                delta: count - log_inline(product),
                count,
                product,
            };
        }
        let mut log_ratio = LogOfProduct::default();
        for (r, &j) in self.changed.iter().enumerate() {
            log_ratio.push(self.z_new[r] / self.z[j], self.demo.n[j]);
            count += self.ct_new[r] - self.ct[j];
        }
        Change {
            delta: count - log_ratio.finish(),
            count,
            product: f64::NAN,
        }
    }

    /// Moves the chain to the evaluated proposal.
    #[inline(always)]
    fn commit(&mut self, pending: Pending) -> Result<(), BirlError> {
        match pending {
            Pending::SamePolicy { i, k_new, delta_ll } => {
                let mp = self.mp();
                // SAFETY: i < n, as in `evaluate`.
                let (_, rows, _) = unsafe { self.pattern.coordinate(i) };
                for (r, &x) in rows.iter().enumerate() {
                    // SAFETY: r < n and x < n (see `evaluate`).
                    unsafe {
                        row_mut(&mut self.rel, x, mp).copy_from_slice(row(&self.cand, r, mp))
                    };
                }
                self.take_demo_terms();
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
                delta_ll,
            } => {
                self.k[i] = k_new;
                std::mem::swap(&mut self.r, &mut self.r_new);
                let (mp, rel, rel_new) = (self.mp(), &mut self.rel, &self.rel_new);
                for_each_bit(&self.affected, |x| {
                    rel[x * mp..(x + 1) * mp].copy_from_slice(&rel_new[x * mp..(x + 1) * mp]);
                });
                self.take_demo_terms();
                self.ll += delta_ll;
                if !same_policy(&self.pi_new, &self.cur.pi) {
                    self.stats.policy_changes += 1;
                    self.switch_cache(low_rank)?;
                }
            }
        }
        Ok(())
    }

    /// The `changed` states take their new terms.
    #[inline(always)]
    fn take_demo_terms(&mut self) {
        for (r, &j) in self.changed.iter().enumerate() {
            // SAFETY: r < d and j < d (see `demo_terms`).
            unsafe {
                *at_mut(&mut self.z, j) = at(&self.z_new, r);
                *at_mut(&mut self.ct, j) = at(&self.ct_new, r);
            }
        }
    }

    /// Makes `pi_new` the current policy: its cache from the recent ones if it is there,
    /// else derived from the current cache by the pending low-rank update (written into the
    /// least recently used buffer) or rebuilt by LU.
    #[inline(always)]
    fn switch_cache(&mut self, low_rank: bool) -> Result<(), MdpError> {
        let pi_new = &self.pi_new;
        if let Some(j) = self.recent.iter().position(|c| same_policy(&c.pi, pi_new)) {
            // The current cache takes entry j's place, which then moves to the front.
            std::mem::swap(&mut self.cur, &mut self.recent[j]);
            self.recent[..=j].rotate_right(1);
            return Ok(());
        }
        let (n, (m, mp)) = (self.n, self.dims());
        let rows = self.pattern.total_rows();
        let mut dest = if self.recent.len() >= self.max_recent {
            self.recent.pop()
        } else {
            None
        }
        .unwrap_or_else(|| Box::new(PolicyCache::new(n, m, mp, rows)));
        self.next_id += 1;
        let rebuild = !low_rank || self.cur.low_rank_updates + 1 >= REBUILD_EVERY;
        if rebuild {
            dest.pi.copy_from_slice(&self.pi_new);
            dest.build(self.mdp, &self.pattern, self.next_id)?;
        } else {
            dest.derive::<M>(
                &self.cur,
                &self.switched,
                &self.pi_new,
                &self.lr_rhs,
                &self.pattern,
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

    /// Asserts what the hot path's unchecked accesses (`numeric::row`, `numeric::at`) rely
    /// on: every state and slot the pattern names lies inside the buffers, which keep their
    /// lengths for the chain's life (every policy cache is made by `PolicyCache::new` with
    /// the same sizes), and each coordinate's rows name a demonstrated state at most once.
    fn check_layout(&self) {
        let (n, (m, mp), d) = (self.n, self.dims(), self.demo.states.len());
        let rows = self.pattern.total_rows();
        for i in 0..n {
            let (first, xs, js) = (
                self.pattern.rows_offset(i),
                self.pattern.rows(i),
                self.pattern.rows_demo(i),
            );
            assert!(first + xs.len() <= rows && xs.len() <= n && js.len() == xs.len());
            assert!(xs.iter().all(|&x| x < n) && xs.windows(2).all(|w| w[0] < w[1]));
            let mut seen = vec![false; d];
            for &j in js.iter().filter(|&&j| j != NO_DEMO) {
                assert!((j as usize) < d && !std::mem::replace(&mut seen[j as usize], true));
            }
        }
        assert!(m <= mp && self.cur.g.len() == rows * mp && self.cur.pi.len() == n);
        assert!(self.k.len() == n && self.r.len() == n);
        assert!(self.rel.len() == n * mp && self.cand.len() == n * mp);
        assert!(self.expbuf.len() >= d * m + LANES && self.demo.c.len() == d * m);
        assert!(self.changed.capacity() >= d);
        let lens = [
            self.z.len(),
            self.ct.len(),
            self.z_new.len(),
            self.ct_new.len(),
        ];
        assert!(lens.iter().all(|&l| l == d) && self.demo.n.len() == d);
    }

    /// Recomputes `rel`, `z`, `ct` and the log-likelihood from `M` and `r`.
    fn refresh_q(&mut self) {
        let (n, (m, mp)) = (self.n, self.dims());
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
            for (rel, q) in self.rel[x * mp..x * mp + m].iter_mut().zip(row) {
                *rel = q - base;
            }
        }
        self.changed.clear();
        for j in 0..self.demo.states.len() {
            let x = self.demo.states[j];
            let rel = std::mem::take(&mut self.rel);
            self.stage_demo(j, &rel[x * mp..(x + 1) * mp]);
            self.rel = rel;
        }
        // Out of line, not compiled with AVX2: the portable code.
        self.demo_terms(false);
        self.take_demo_terms();
        let mut log_z = LogOfProduct::default();
        let mut count = 0.0;
        for (j, (&z, &ct)) in self.z.iter().zip(&self.ct).enumerate() {
            log_z.push(z, self.demo.n[j]);
            count += ct;
        }
        self.ll = count - log_z.finish();
        self.accepted_since_refresh = 0;
    }
}

/// `a == b` for two policies, without a call of `memcmp` and its branches: the XOR of the
/// actions OR-ed together, in vector code (policy comparisons follow every policy change,
/// one per recent cache searched).
#[inline(always)]
fn same_policy(a: &[usize], b: &[usize]) -> bool {
    a.len() == b.len() && a.iter().zip(b).fold(0, |acc, (&x, &y)| acc | (x ^ y)) == 0
}

/// The demonstration's states, pair counts and padded count rows.
fn demo_table(counts: &DemoCounts, n: usize, m: usize) -> DemoTable {
    let states = counts.demonstrated_states();
    let mut index = vec![None; n];
    let mut bits = vec![0u64; n.div_ceil(64)];
    for (j, &x) in states.iter().enumerate() {
        index[x] = Some(j);
        bits[x / 64] |= 1 << (x % 64);
    }
    let mut c = vec![0.0; states.len() * m];
    for (row, &x) in c.chunks_exact_mut(m).zip(&states) {
        for (a, c) in row.iter_mut().enumerate() {
            *c = f64::from(counts.count(x, a));
        }
    }
    let n: Vec<u32> = states.iter().map(|&x| counts.state_count(x)).collect();
    let largest = n.iter().copied().max().unwrap_or(0);
    // A ratio of softmax normalisers lies in [1 / (m + 1), m + 1] (each normaliser is at
    // least the policy action's exp(0) = 1 and at most m times e^(eta tol)), so a product of
    // ratio^n_j over demonstrated states stays within (m + 1)^(pairs) of 1; LogOfProduct
    // folds a partial product only outside [1e-150, 1e150] and powers above 32.
    let pairs: u32 = n.iter().sum();
    let plain_product = largest <= 32 && f64::from(pairs) * ((m + 1) as f64).log10() < 140.0;
    DemoTable {
        index,
        bits,
        n,
        c,
        states,
        n_bits: 32 - largest.leading_zeros(),
        plain_product,
    }
}

#[cfg(test)]
mod tests {
    use super::{Chain, SPECIALISED};
    use crate::birl::likelihood::DemoCounts;
    use crate::birl::settings::BirlConfig;
    use crate::mdp::Mdp;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// What a chain's bits are compared by: visits, samples, tracked log-likelihood, caches.
    type Bits = (Vec<i32>, Option<crate::birl::Samples>, u64, Vec<u64>);

    /// A dense random MDP with `m` actions and a demonstration of 30 pairs.
    fn problem(n: usize, m: usize) -> (Mdp, DemoCounts) {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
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
        (mdp, counts)
    }

    /// A 5,000-step chain of the build `Chain<M>`, its loop portable or dispatched.
    fn run<const M: usize>(mdp: &Mdp, counts: &DemoCounts, portable: bool) -> Bits {
        let config = BirlConfig {
            steps: 5000,
            keep_samples: true,
            ..BirlConfig::default()
        };
        let grid = config.validate().unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let layout = super::Layout::new(mdp, counts);
        let mut chain = Chain::<M>::start(mdp, layout, config.eta, grid, &mut rng).unwrap();
        let outcome = if portable {
            chain.run_portable(&config, &mut rng).unwrap()
        } else {
            chain.run(&config, &mut rng).unwrap()
        };
        let g = chain.cur.g.iter().map(|v| v.to_bits()).collect();
        (outcome.map_k, outcome.samples, chain.ll.to_bits(), g)
    }

    /// The AVX2 build of the sampler loop (used when the CPU has it) and the portable build
    /// must give identical bits: same visits, same tracked log-likelihood, same caches.
    #[test]
    fn portable_and_dispatched_loops_agree_bit_for_bit() {
        let (mdp, counts) = problem(9, 4);
        assert_eq!(
            run::<0>(&mdp, &counts, true),
            run::<0>(&mdp, &counts, false)
        );
    }

    /// The build specialised for the action count and the generic one give identical bits,
    /// with either loop.
    #[test]
    fn specialised_and_generic_builds_agree_bit_for_bit() {
        let (mdp, counts) = problem(9, SPECIALISED);
        let generic = run::<0>(&mdp, &counts, true);
        assert!(generic.1.as_ref().is_some_and(|s| s.len() == 5000));
        assert_eq!(generic, run::<0>(&mdp, &counts, false));
        assert_eq!(generic, run::<SPECIALISED>(&mdp, &counts, true));
        assert_eq!(generic, run::<SPECIALISED>(&mdp, &counts, false));
    }
}
