//! Structure MCMC over DAGs (Madigan-York / BNT `learn_struct_mcmc`): propose a
//! uniformly chosen neighbour (one arc added, deleted or reversed, acyclic and
//! within the constraints), accept with the Metropolis-Hastings ratio including
//! the neighbourhood-size correction `|nbrs(G)| / |nbrs(G')|`.

use serde::{Deserialize, Serialize};

use rand::RngExt;

use crate::bits::FxHashMap;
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
    /// Score of the current graph after every `thin`-th iteration, burn-in included.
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
    let mut state = SearchState::from_dag(&init);

    // Per-family score (data term + prior term); the total is summed in node order.
    let mut family = vec![0.0; n];
    for (j, f) in family.iter_mut().enumerate() {
        *f = cache.family_score(j, state.parents(j))? + c.family_prior(j, state.parents(j));
    }
    let total = |family: &[f64]| family.iter().sum::<f64>();

    let mut current = total(&family);
    let mut map_score = current;
    let mut map_dag = init.clone();
    let mut neighbours = state.count_neighbours(&c);
    let mut saved_desc = state.desc().clone();

    // Samples are credited lazily: `pending` samples of the current graph are
    // added to the edge counts and the frequency table when the graph changes.
    let mut edge_counts = vec![0u64; n * n];
    let mut freq: FxHashMap<Box<[u64]>, (u64, u64, Dag)> = FxHashMap::default();
    let mut pending: u64 = 0;
    let mut first_pending_sample: u64 = 0;
    let mut samples: u64 = 0;
    let mut flush =
        |state: &SearchState, pending: &mut u64, first: u64, edge_counts: &mut [u64]| {
            if *pending == 0 {
                return;
            }
            state.for_each_arc(|i, j| edge_counts[i * n + j] += *pending);
            let entry = freq
                .entry(state.fingerprint().to_vec().into_boxed_slice())
                .or_insert_with(|| (0, first, state.to_dag()));
            entry.0 += *pending;
            *pending = 0;
        };

    let total_iterations = config.burn_in + config.steps;
    let mut score_trace = Vec::with_capacity(total_iterations / config.thin);
    let mut proposals: u64 = 0;
    let mut accepted: u64 = 0;
    let slots = state.slot_count();

    for t in 0..total_iterations {
        proposals += 1;
        if neighbours > 0 {
            let mv = propose(&state, &c, neighbours, slots, rng);
            let (delta, new_a, new_b) = match mv {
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
            };
            saved_desc.copy_from(state.desc());
            state.apply(mv);
            let new_neighbours = state.count_neighbours(&c);
            let log_ratio = delta + libm::log(neighbours as f64) - libm::log(new_neighbours as f64);
            let accept = log_ratio >= 0.0 || rng.random::<f64>() < libm::exp(log_ratio);
            if accept {
                // Credit the samples of the old graph before it changes.
                state.undo(mv, &saved_desc);
                flush(&state, &mut pending, first_pending_sample, &mut edge_counts);
                state.apply(mv);
                accepted += 1;
                neighbours = new_neighbours;
                family[new_a.0] = new_a.1;
                if let Some((i, f)) = new_b {
                    family[i] = f;
                }
                current = total(&family);
                if current > map_score {
                    map_score = current;
                    map_dag = state.to_dag();
                }
            } else {
                state.undo(mv, &saved_desc);
            }
        }
        if (t + 1).is_multiple_of(config.thin) {
            score_trace.push(current);
        }
        if t >= config.burn_in && (t - config.burn_in + 1).is_multiple_of(config.thin) {
            if pending == 0 {
                first_pending_sample = samples;
            }
            pending += 1;
            samples += 1;
        }
    }
    flush(&state, &mut pending, first_pending_sample, &mut edge_counts);

    // Most frequent graphs: highest count, then earliest first sample.
    let distinct_dags = freq.len();
    let mut ranked: Vec<(u64, u64, Dag)> = freq.into_values().collect();
    ranked.sort_by(|a, b| b.0.cmp(&a.0).then(a.1.cmp(&b.1)));
    let (most_frequent_count, _, most_frequent_dag) =
        ranked.first().cloned().expect("at least one sample");
    ranked.truncate(config.top_dags);
    let top_dags = ranked.into_iter().map(|(c, _, d)| (d, c)).collect();
    let edge_posterior = (0..n)
        .map(|i| {
            (0..n)
                .map(|j| edge_counts[i * n + j] as f64 / samples as f64)
                .collect()
        })
        .collect();
    Ok(McmcResult {
        variables: variables.iter().map(|v| v.name.clone()).collect(),
        map_dag,
        map_score,
        most_frequent_dag,
        most_frequent_count,
        edge_posterior,
        score_trace,
        acceptance_rate: accepted as f64 / proposals as f64,
        proposals,
        accepted,
        samples,
        distinct_dags,
        top_dags,
    })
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
