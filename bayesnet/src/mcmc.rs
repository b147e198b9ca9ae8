//! Structure MCMC over DAGs (Madigan-York / BNT `learn_struct_mcmc`): propose a
//! uniformly chosen neighbour (one arc added, deleted or reversed, acyclic and
//! within the constraints), accept with the Metropolis-Hastings ratio including
//! the neighbourhood-size correction `|nbrs(G)| / |nbrs(G')|`.

use serde::{Deserialize, Serialize};

use rand::RngExt;

use crate::bits::{BitRows, FxHashMap, ones};
use crate::dag::Dag;
use crate::dataset::Dataset;
use crate::error::{Error, Result};
use crate::score::{FamilyScoreCache, Score};
use crate::search::{Constraints, Move, Resolved, SearchState, StructurePrior};

/// Settings of a structure MCMC run. The chain runs `burn_in` iterations that
/// are discarded, then `steps` iterations of which every `thin`-th is a sample.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct McmcConfig {
    pub steps: usize,
    pub burn_in: usize,
    pub thin: usize,
    pub score: Score,
    pub prior: StructurePrior,
    pub constraints: Constraints,
    /// Starting graph as arcs `[from, to]`; default: the required arcs only.
    pub init: Option<Vec<(String, String)>>,
    /// How many of the most frequently sampled graphs to report in `top_dags`.
    pub top_dags: usize,
    /// Keep the score of every `thin`-th iteration in [`McmcResult::score_trace`]
    /// (8 bytes each). Off by default: everything else the chain reports is streamed
    /// (edge counts and graph frequencies are credited when the graph changes), so
    /// without the trace the memory does not grow with the number of steps, only with
    /// the number of distinct graphs sampled.
    pub trace: bool,
}

impl Default for McmcConfig {
    /// docs/modelling.md §1: BDeu with ESS 1, uniform prior, 20,000 steps, 2,000 burn-in.
    fn default() -> Self {
        McmcConfig {
            steps: 20_000,
            burn_in: 2_000,
            thin: 1,
            score: Score::Bdeu { ess: 1.0 },
            prior: StructurePrior::Uniform,
            constraints: Constraints::default(),
            init: None,
            top_dags: 10,
            trace: false,
        }
    }
}

/// What a structure MCMC run found. Scores are `ln p(data | G) + ln prior(G)`
/// (the prior up to a constant; zero under the uniform prior).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct McmcResult {
    /// Variable names, the index order of the graphs and of `edge_posterior`.
    pub variables: Vec<String>,
    /// The highest-scoring graph visited (burn-in included); ties: first visited.
    pub map_dag: Dag,
    pub map_score: f64,
    /// The graph sampled most often; ties: first sampled.
    pub most_frequent_dag: Dag,
    pub most_frequent_count: u64,
    /// `edge_posterior[i][j]`: fraction of samples containing arc `i -> j`.
    pub edge_posterior: Vec<Vec<f64>>,
    /// Score of the current graph after every `thin`-th iteration, burn-in included;
    /// empty unless [`McmcConfig::trace`] is set.
    pub score_trace: Vec<f64>,
    /// Accepted moves over proposals.
    pub acceptance_rate: f64,
    pub proposals: u64,
    pub accepted: u64,
    pub samples: u64,
    /// Number of different graphs among the samples.
    pub distinct_dags: usize,
    /// The `config.top_dags` most sampled graphs with their sample counts,
    /// most frequent first (ties: first sampled first).
    pub top_dags: Vec<(Dag, u64)>,
}

/// Proposal slots tried before falling back to listing all legal moves.
const SLOT_TRIES: usize = 64;

/// Runs structure MCMC on `data`. Deterministic given the RNG state.
pub fn mcmc<R: rand::Rng + ?Sized>(
    data: &Dataset,
    config: &McmcConfig,
    rng: &mut R,
) -> Result<McmcResult> {
    let mut cache = FamilyScoreCache::new(data, config.score)?;
    mcmc_with_cache(&mut cache, config, rng)
}

/// Structure MCMC reusing a family-score cache (e.g. across several chains).
pub fn mcmc_with_cache<R: rand::Rng + ?Sized>(
    cache: &mut FamilyScoreCache<'_>,
    config: &McmcConfig,
    rng: &mut R,
) -> Result<McmcResult> {
    let data = cache.data();
    if cache.score() != config.score {
        return Err(Error::InvalidConfig(
            "the family-score cache was built for a different score".into(),
        ));
    }
    if config.thin == 0 {
        return Err(Error::InvalidConfig("thin must be at least 1".into()));
    }
    if config.steps < config.thin {
        return Err(Error::InvalidConfig(format!(
            "steps ({}) must be at least thin ({}) so that there is one sample",
            config.steps, config.thin
        )));
    }
    let variables = data.variables();
    let n = variables.len();
    let c = Resolved::new(variables, &config.constraints, &config.prior)?;
    let init = c.initial_dag(variables, config.init.as_deref())?;
    let mut tally = Tally::new(n, config.top_dags);
    let run = run_chain(cache, &c, init, config, &mut tally, rng)?;
    let samples = tally.samples;
    let (edge_posterior, distinct_dags, ranked) = tally.finish()?;
    let (most_frequent_count, _, most_frequent_dag) =
        ranked.first().cloned().expect("at least one sample");
    let top_dags = ranked
        .into_iter()
        .take(config.top_dags)
        .map(|(c, _, d)| (d, c))
        .collect();
    let chain = run.chain;
    Ok(McmcResult {
        variables: variables.iter().map(|v| v.name.clone()).collect(),
        map_dag: chain.map_dag,
        map_score: chain.map_score,
        most_frequent_dag,
        most_frequent_count,
        edge_posterior,
        score_trace: run.score_trace,
        acceptance_rate: chain.accepted as f64 / run.proposals as f64,
        proposals: run.proposals,
        accepted: chain.accepted,
        samples,
        distinct_dags,
        top_dags,
    })
}

/// Where a chain's samples go: every sample is announced with the graph it is of, and a
/// graph about to change is announced first (so a sink may credit samples lazily).
trait SampleSink {
    /// One more sample of `state`, the chain's current graph.
    fn sample(&mut self, state: &SearchState);
    /// `state` is about to change (an accepted move).
    fn leaving(&mut self, state: &SearchState);
}

/// A finished chain, before its samples are summarised.
struct ChainRun<'c> {
    chain: Chain<'c>,
    proposals: u64,
    score_trace: Vec<f64>,
}

/// Runs the chain of [`mcmc_with_cache`] from `init`, handing its samples to `sink`.
fn run_chain<'c, R: rand::Rng + ?Sized>(
    cache: &mut FamilyScoreCache<'_>,
    c: &'c Resolved,
    init: Dag,
    config: &McmcConfig,
    sink: &mut impl SampleSink,
    rng: &mut R,
) -> Result<ChainRun<'c>> {
    let n = init.n();
    let mut chain = Chain::start(cache, c, init, n)?;
    let total_iterations = config.burn_in + config.steps;
    let mut score_trace = Vec::with_capacity(if config.trace {
        total_iterations / config.thin
    } else {
        0
    });
    let mut proposals: u64 = 0;
    for t in 0..total_iterations {
        proposals += 1;
        if chain.neighbours > 0 {
            chain.step(cache, sink, rng)?;
        }
        if config.trace && (t + 1).is_multiple_of(config.thin) {
            score_trace.push(chain.current);
        }
        if t >= config.burn_in && (t - config.burn_in + 1).is_multiple_of(config.thin) {
            sink.sample(&chain.state);
        }
    }
    sink.leaving(&chain.state);
    Ok(ChainRun {
        chain,
        proposals,
        score_trace,
    })
}

/// The state of the Markov chain: the current graph with its per-family scores, its
/// number of legal neighbours, and the best graph visited.
struct Chain<'c> {
    c: &'c Resolved,
    state: SearchState,
    /// Per-family score (data term + prior term); the total is summed in node order.
    family: Vec<f64>,
    current: f64,
    map_score: f64,
    map_dag: Dag,
    neighbours: usize,
    /// Scratch copy of the descendant sets, to undo a proposal.
    saved_desc: BitRows,
    slots: u64,
    accepted: u64,
}

impl<'c> Chain<'c> {
    /// The chain at `init`, a graph over `n` variables.
    fn start(
        cache: &mut FamilyScoreCache<'_>,
        c: &'c Resolved,
        init: Dag,
        n: usize,
    ) -> Result<Self> {
        let state = SearchState::from_dag(&init);
        let mut family = vec![0.0; n];
        for (j, f) in family.iter_mut().enumerate() {
            *f = cache.family_score(j, state.parents(j))? + c.family_prior(j, state.parents(j));
        }
        let current = total(&family);
        let neighbours = state.count_neighbours(c);
        let saved_desc = state.desc().clone();
        let slots = state.slot_count();
        Ok(Chain {
            c,
            state,
            family,
            current,
            map_score: current,
            map_dag: init,
            neighbours,
            saved_desc,
            slots,
            accepted: 0,
        })
    }

    /// One Metropolis-Hastings step: propose, score, accept or undo. `sink` hears of the
    /// old graph before an accepted move changes it.
    fn step<R: rand::Rng + ?Sized>(
        &mut self,
        cache: &mut FamilyScoreCache<'_>,
        sink: &mut impl SampleSink,
        rng: &mut R,
    ) -> Result<()> {
        let mv = propose(&self.state, self.c, self.neighbours, self.slots, rng);
        let (delta, new_a, new_b) = self.rescored(cache, mv)?;
        self.saved_desc.copy_from(self.state.desc());
        self.state.apply(mv);
        let new_neighbours = self.state.count_neighbours(self.c);
        let log_ratio =
            delta + libm::log(self.neighbours as f64) - libm::log(new_neighbours as f64);
        let accept = log_ratio >= 0.0 || rng.random::<f64>() < libm::exp(log_ratio);
        if !accept {
            self.state.undo(mv, &self.saved_desc);
            return Ok(());
        }
        // Credit the samples of the old graph before it changes.
        self.state.undo(mv, &self.saved_desc);
        sink.leaving(&self.state);
        self.state.apply(mv);
        self.accepted += 1;
        self.neighbours = new_neighbours;
        self.family[new_a.0] = new_a.1;
        if let Some((i, f)) = new_b {
            self.family[i] = f;
        }
        self.current = total(&self.family);
        if self.current > self.map_score {
            self.map_score = self.current;
            self.map_dag = self.state.to_dag();
        }
        Ok(())
    }

    /// The score change of `mv` and the new scores of the families it changes.
    #[allow(clippy::type_complexity)]
    fn rescored(
        &self,
        cache: &mut FamilyScoreCache<'_>,
        mv: Move,
    ) -> Result<(f64, (usize, f64), Option<(usize, f64)>)> {
        let (c, state, family) = (self.c, &self.state, &self.family);
        Ok(match mv {
            Move::Add(i, j) => {
                let f = cache.family_score_with(j, state.parents(j), i)?
                    + c.family_prior(j, state.parents(j))
                    + c.arc_log_odds(i, j);
                (f - family[j], (j, f), None)
            }
            Move::Delete(i, j) => {
                let f = cache.family_score_without(j, state.parents(j), i)?
                    + c.family_prior(j, state.parents(j))
                    - c.arc_log_odds(i, j);
                (f - family[j], (j, f), None)
            }
            Move::Reverse(i, j) => {
                let fj = cache.family_score_without(j, state.parents(j), i)?
                    + c.family_prior(j, state.parents(j))
                    - c.arc_log_odds(i, j);
                let fi = cache.family_score_with(i, state.parents(i), j)?
                    + c.family_prior(i, state.parents(i))
                    + c.arc_log_odds(j, i);
                (fj - family[j] + fi - family[i], (j, fj), Some((i, fi)))
            }
        })
    }
}

/// The total score: the family scores summed in node order.
fn total(family: &[f64]) -> f64 {
    family.iter().sum::<f64>()
}

/// The samples taken so far. Samples are credited lazily: `pending` samples of the current
/// graph are added to the edge counts and the frequency table when the graph changes.
///
/// The frequency table keys each sampled graph by a 128-bit BLAKE3 digest of its parent bit
/// matrix, 32 bytes per distinct graph with its count and first sample (the whole matrix of
/// an ALARM graph is 296 bytes). The graphs that will be reported need their matrices, and
/// those are kept exactly: `top` holds, at every moment, the `top` best graphs so far
/// (count, then earliest first sample) with their matrices. Counts only grow and a flush
/// raises one graph's count, so only that graph can enter `top`, and it does so while it is
/// the chain's current graph, whose matrix is at hand; a graph that ends in the final `top`
/// was in it after its last flush. The memory therefore grows with the number of distinct
/// graphs at 32 bytes each (exact up to a BLAKE3 collision among them, odds about
/// `distinct² / 2^129`), plus `top` matrices, not with the number of steps.
struct Tally {
    n: usize,
    edge_counts: Vec<u64>,
    /// Per sampled graph (digest of its parent bit matrix): (count, index of its first sample).
    freq: FxHashMap<u128, (u64, u64)>,
    /// The `top_len` best graphs so far, best first.
    top: Vec<Ranked>,
    top_len: usize,
    pending: u64,
    first_pending_sample: u64,
    samples: u64,
}

/// A graph among the best so far: its count, first sample, digest and parent bit matrix.
struct Ranked {
    count: u64,
    first: u64,
    digest: u128,
    bits: Box<[u64]>,
}

impl Ranked {
    /// Sorts best first: the higher count, then the earlier first sample (first samples
    /// are distinct, so this order is total).
    fn order(count: u64, first: u64) -> (std::cmp::Reverse<u64>, u64) {
        (std::cmp::Reverse(count), first)
    }

    fn key(&self) -> (std::cmp::Reverse<u64>, u64) {
        Self::order(self.count, self.first)
    }
}

/// The 128-bit digest a graph is counted under: BLAKE3 of its parent bit matrix.
fn digest(bits: &[u64]) -> u128 {
    let mut hasher = blake3::Hasher::new();
    for w in bits {
        hasher.update(&w.to_le_bytes());
    }
    let hash = hasher.finalize();
    let mut first = [0u8; 16];
    first.copy_from_slice(&hash.as_bytes()[..16]);
    u128::from_le_bytes(first)
}

impl Tally {
    /// A tally that will report the `top_len` (at least 1) most sampled graphs.
    fn new(n: usize, top_len: usize) -> Self {
        Tally {
            n,
            edge_counts: vec![0u64; n * n],
            freq: FxHashMap::default(),
            top: Vec::new(),
            top_len: top_len.max(1),
            pending: 0,
            first_pending_sample: 0,
            samples: 0,
        }
    }

    /// Credits the pending samples to `state`, the graph they were taken of.
    fn flush(&mut self, state: &SearchState) {
        if self.pending == 0 {
            return;
        }
        let (n, pending) = (self.n, self.pending);
        let edge_counts = &mut self.edge_counts;
        state.for_each_arc(|i, j| edge_counts[i * n + j] += pending);
        let bits = state.fingerprint();
        let digest = digest(bits);
        let first = self.first_pending_sample;
        let entry = self.freq.entry(digest).or_insert((0, first));
        let old = entry.0;
        entry.0 += pending;
        let (count, first) = *entry;
        self.pending = 0;
        self.rank(digest, old, count, first, bits);
    }

    /// Keeps `top` the best graphs after the graph `digest` went from `old` to `count`
    /// samples (`old` 0: a new graph).
    fn rank(&mut self, digest: u128, old: u64, count: u64, first: u64, bits: &[u64]) {
        let top = &mut self.top;
        // With fewer than `top_len` graphs seen, every graph is in `top`; otherwise a
        // graph is in it exactly when its old rank is not below the last entry's.
        let was_in = old > 0
            && (top.len() < self.top_len
                || top
                    .last()
                    .is_some_and(|w| Ranked::order(old, first) <= w.key()));
        let at = if was_in {
            let at = top
                .binary_search_by(|r| r.key().cmp(&Ranked::order(old, first)))
                .expect("a graph in top is found by its old rank");
            debug_assert_eq!(top[at].digest, digest);
            top[at].count = count;
            at
        } else {
            if top.len() == self.top_len
                && top
                    .last()
                    .is_some_and(|w| Ranked::order(count, first) > w.key())
            {
                return;
            }
            top.push(Ranked {
                count,
                first,
                digest,
                bits: bits.into(),
            });
            top.len() - 1
        };
        // Move the raised entry up to its place, then drop whatever fell off the end.
        let place = top[..at].partition_point(|r| r.key() < Ranked::order(count, first));
        top[place..=at].rotate_right(1);
        top.truncate(self.top_len);
    }

    /// Edge posteriors, the number of distinct graphs, and the `top_len` graphs ranked by
    /// count, then earliest first sample, as (count, first sample, graph).
    #[allow(clippy::type_complexity)]
    fn finish(self) -> Result<(Vec<Vec<f64>>, usize, Vec<(u64, u64, Dag)>)> {
        let (n, samples) = (self.n, self.samples);
        let edge_posterior = (0..n)
            .map(|i| {
                (0..n)
                    .map(|j| self.edge_counts[i * n + j] as f64 / samples as f64)
                    .collect()
            })
            .collect();
        let distinct_dags = self.freq.len();
        let ranked = self
            .top
            .into_iter()
            .map(|r| Ok((r.count, r.first, dag_from_parent_bits(n, &r.bits)?)))
            .collect::<Result<_>>()?;
        Ok((edge_posterior, distinct_dags, ranked))
    }
}

impl SampleSink for Tally {
    /// One more sample of the current graph, credited when it changes.
    fn sample(&mut self, _state: &SearchState) {
        if self.pending == 0 {
            self.first_pending_sample = self.samples;
        }
        self.pending += 1;
        self.samples += 1;
    }

    fn leaving(&mut self, state: &SearchState) {
        self.flush(state);
    }
}

/// The graph whose parent bit matrix (row j: the parents of j, as in
/// [`SearchState::fingerprint`]) is `bits`.
fn dag_from_parent_bits(n: usize, bits: &[u64]) -> Result<Dag> {
    let words = bits.len() / n.max(1);
    Dag::from_parents(
        bits.chunks_exact(words.max(1))
            .take(n)
            .map(|row| ones(row).collect())
            .collect(),
    )
}

/// A uniformly random legal move (there is at least one).
fn propose<R: rand::Rng + ?Sized>(
    state: &SearchState,
    c: &Resolved,
    neighbours: usize,
    slots: u64,
    rng: &mut R,
) -> Move {
    for _ in 0..SLOT_TRIES {
        let slot = rng.random_range(0..slots);
        if let Some(mv) = state.slot_move(slot)
            && state.legal(c, mv)
        {
            return mv;
        }
    }
    // Few slots are legal: pick the k-th legal move in slot order.
    let k = rng.random_range(0..neighbours as u64);
    let mut seen = 0;
    for slot in 0..slots {
        if let Some(mv) = state.slot_move(slot)
            && state.legal(c, mv)
        {
            if seen == k {
                return mv;
            }
            seen += 1;
        }
    }
    unreachable!("count_neighbours and legal agree")
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dataset::Variable;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;
    use std::collections::BTreeMap;

    /// Keeps the whole chain: the parent bit matrix of every sample.
    #[derive(Default)]
    struct KeptChain {
        graphs: Vec<Vec<u64>>,
    }

    impl SampleSink for KeptChain {
        fn sample(&mut self, state: &SearchState) {
            self.graphs.push(state.fingerprint().to_vec());
        }
        fn leaving(&mut self, _state: &SearchState) {}
    }

    /// Five binary variables, each a noisy copy of the one before (so the chain wanders
    /// over many graphs).
    fn noisy_chain_data(rows: usize) -> Dataset {
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let variables: Vec<Variable> = (0..5)
            .map(|v| Variable::new(format!("v{v}"), ["a", "b"]))
            .collect();
        let rows: Vec<Vec<usize>> = (0..rows)
            .map(|_| {
                let mut row = vec![rng.random_range(0..2usize)];
                for v in 1..5 {
                    let copy = rng.random::<f64>() < 0.7;
                    row.push(if copy {
                        row[v - 1]
                    } else {
                        rng.random_range(0..2)
                    });
                }
                row
            })
            .collect();
        Dataset::from_rows(variables, &rows).unwrap()
    }

    /// The streamed statistics (edge counts, graph frequencies credited when the graph
    /// changes) equal those counted over the kept chain, sample by sample.
    #[test]
    fn streamed_statistics_equal_the_kept_chain() {
        let data = noisy_chain_data(60);
        let config = McmcConfig {
            steps: 20_000,
            burn_in: 300,
            thin: 3,
            top_dags: 1_000,
            ..McmcConfig::default()
        };
        let run = |sink: &mut dyn FnMut(&mut FamilyScoreCache, &Resolved, Dag)| {
            let mut cache = FamilyScoreCache::new(&data, config.score).unwrap();
            let c = Resolved::new(data.variables(), &config.constraints, &config.prior).unwrap();
            let init = c.initial_dag(data.variables(), None).unwrap();
            sink(&mut cache, &c, init);
        };
        let mut tally = Tally::new(5, 1_000);
        run(&mut |cache, c, init| {
            let mut rng = ChaCha8Rng::seed_from_u64(8);
            run_chain(cache, c, init, &config, &mut tally, &mut rng).unwrap();
        });
        // The same chain reporting only its 4 best graphs (so `top` drops graphs on the way).
        let mut short = Tally::new(5, 4);
        run(&mut |cache, c, init| {
            let mut rng = ChaCha8Rng::seed_from_u64(8);
            run_chain(cache, c, init, &config, &mut short, &mut rng).unwrap();
        });
        let mut kept = KeptChain::default();
        let mut accepted = 0;
        run(&mut |cache, c, init| {
            let mut rng = ChaCha8Rng::seed_from_u64(8);
            accepted = run_chain(cache, c, init, &config, &mut kept, &mut rng)
                .unwrap()
                .chain
                .accepted;
        });
        assert_eq!(kept.graphs.len() as u64, 20_000 / 3);
        assert!(accepted > 1_000, "the chain moves: {accepted} accepted");
        // Counted over the kept chain.
        let mut edges = [0u64; 25];
        let mut freq: BTreeMap<&[u64], (u64, usize)> = BTreeMap::new();
        for (t, g) in kept.graphs.iter().enumerate() {
            let dag = dag_from_parent_bits(5, g).unwrap();
            for (i, j) in dag.arcs() {
                edges[i * 5 + j] += 1;
            }
            freq.entry(g).or_insert((0, t)).0 += 1;
        }
        let mut ranked: Vec<(u64, u64, Dag)> = freq
            .iter()
            .map(|(g, &(count, first))| (count, first as u64, dag_from_parent_bits(5, g).unwrap()))
            .collect();
        ranked.sort_by(|a, b| b.0.cmp(&a.0).then(a.1.cmp(&b.1)));
        ranked.truncate(1_000);
        let samples = kept.graphs.len() as f64;
        let posterior: Vec<Vec<f64>> = (0..5)
            .map(|i| (0..5).map(|j| edges[i * 5 + j] as f64 / samples).collect())
            .collect();
        assert_eq!(tally.samples, kept.graphs.len() as u64);
        let (streamed_posterior, distinct, streamed_ranked) = tally.finish().unwrap();
        assert!(distinct > 10, "{distinct} distinct graphs");
        assert_eq!(distinct, freq.len());
        assert_eq!(streamed_posterior, posterior);
        assert_eq!(streamed_ranked, ranked);
        let (short_posterior, short_distinct, short_ranked) = short.finish().unwrap();
        assert_eq!(short_posterior, posterior);
        assert_eq!(short_distinct, freq.len());
        assert_eq!(short_ranked, ranked[..4]);
    }
}
