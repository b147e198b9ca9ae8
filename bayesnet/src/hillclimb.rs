//! Greedy hill climbing over DAGs with a tabu list: at each step take the best
//! legal single-arc move (add, delete, reverse) whose result was not visited
//! recently; once no move improves, keep taking the best non-tabu move for up
//! to `max_tabu_steps` steps in the hope of escaping the local optimum, and
//! return the best graph seen.

use std::collections::VecDeque;

use serde::{Deserialize, Serialize};

use crate::dag::Dag;
use crate::dataset::Dataset;
use crate::error::Result;
use crate::score::{FamilyScoreCache, Score};
use crate::search::{Constraints, Move, Resolved, SearchState, StructurePrior};

/// Settings of a hill-climbing search (the same constraints as MCMC).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct HillClimbConfig {
    pub score: Score,
    pub prior: StructurePrior,
    pub constraints: Constraints,
    /// Starting graph as arcs `[from, to]`; default: the required arcs only.
    pub init: Option<Vec<(String, String)>>,
    /// How many recently visited graphs may not be revisited.
    pub tabu_length: usize,
    /// How many steps without improving the best score are allowed (0: plain greedy).
    pub max_tabu_steps: usize,
    /// Upper bound on the number of moves taken.
    pub max_iterations: usize,
}

impl Default for HillClimbConfig {
    /// bnlearn's `tabu` defaults (tabu list 10, 10 non-improving steps), BDeu ESS 1.
    fn default() -> Self {
        HillClimbConfig {
            score: Score::Bdeu { ess: 1.0 },
            prior: StructurePrior::Uniform,
            constraints: Constraints::default(),
            init: None,
            tabu_length: 10,
            max_tabu_steps: 10,
            max_iterations: 1_000_000,
        }
    }
}

/// The outcome of hill climbing.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HillClimbResult {
    /// Variable names, the index order of `dag`.
    pub variables: Vec<String>,
    /// The best graph found.
    pub dag: Dag,
    /// Its score, `ln p(data | G) + ln prior(G)` (prior up to a constant).
    pub score: f64,
    /// Moves taken.
    pub iterations: usize,
    /// Family scores computed (cache misses).
    pub families_scored: u64,
}

/// Improvements smaller than this are treated as ties (rounding noise).
const MIN_IMPROVEMENT: f64 = 1e-9;

/// Runs hill climbing with tabu on `data`. Deterministic (no randomness).
pub fn hill_climb(data: &Dataset, config: &HillClimbConfig) -> Result<HillClimbResult> {
    let mut cache = FamilyScoreCache::new(data, config.score)?;
    let variables = data.variables();
    let n = variables.len();
    let c = Resolved::new(variables, &config.constraints, &config.prior)?;
    let init = c.initial_dag(variables, config.init.as_deref())?;
    let mut state = SearchState::from_dag(&init);
    let zobrist: Vec<u64> = (0..n * n).map(|k| splitmix(k as u64)).collect();

    let mut family = vec![0.0; n];
    for (j, f) in family.iter_mut().enumerate() {
        *f = cache.family_score(j, state.parents(j))? + c.family_prior(j, state.parents(j));
    }
    let mut hash = 0u64;
    state.for_each_arc(|i, j| hash ^= zobrist[i * n + j]);

    let mut best_score: f64 = family.iter().sum();
    let mut best_dag = init;
    let mut tabu: VecDeque<u64> = VecDeque::new();
    if config.tabu_length > 0 {
        tabu.push_back(hash);
    }
    let mut stale_steps = 0;
    let mut iterations = 0;

    while iterations < config.max_iterations {
        // Best non-tabu move; candidates in slot order, so ties go to the first.
        let mut choice: Option<(Move, f64, f64, Option<f64>, u64)> = None;
        for slot in 0..state.slot_count() {
            let Some(mv) = state.slot_move(slot) else {
                continue;
            };
            if !state.legal(&c, mv) {
                continue;
            }
            let (delta, fa, fb, new_hash) = match mv {
                Move::Add(i, j) => {
                    let f = cache.family_score_with(j, state.parents(j), i)?
                        + c.family_prior(j, state.parents(j))
                        + c.arc_log_odds(i, j);
                    (f - family[j], f, None, hash ^ zobrist[i * n + j])
                }
                Move::Delete(i, j) => {
                    let f = cache.family_score_without(j, state.parents(j), i)?
                        + c.family_prior(j, state.parents(j))
                        - c.arc_log_odds(i, j);
                    (f - family[j], f, None, hash ^ zobrist[i * n + j])
                }
                Move::Reverse(i, j) => {
                    let fj = cache.family_score_without(j, state.parents(j), i)?
                        + c.family_prior(j, state.parents(j))
                        - c.arc_log_odds(i, j);
                    let fi = cache.family_score_with(i, state.parents(i), j)?
                        + c.family_prior(i, state.parents(i))
                        + c.arc_log_odds(j, i);
                    (
                        fj - family[j] + fi - family[i],
                        fj,
                        Some(fi),
                        hash ^ zobrist[i * n + j] ^ zobrist[j * n + i],
                    )
                }
            };
            if choice.as_ref().is_some_and(|ch| delta <= ch.1) {
                continue;
            }
            if tabu.contains(&new_hash) {
                continue;
            }
            choice = Some((mv, delta, fa, fb, new_hash));
        }
        let Some((mv, delta, fa, fb, new_hash)) = choice else {
            break;
        };
        if delta <= MIN_IMPROVEMENT {
            if stale_steps >= config.max_tabu_steps {
                break;
            }
            stale_steps += 1;
        }
        state.apply(mv);
        iterations += 1;
        match mv {
            Move::Add(_, j) | Move::Delete(_, j) => family[j] = fa,
            Move::Reverse(i, j) => {
                family[j] = fa;
                family[i] = fb.expect("reversal changes two families");
            }
        }
        hash = new_hash;
        if config.tabu_length > 0 {
            tabu.push_back(hash);
            while tabu.len() > config.tabu_length {
                tabu.pop_front();
            }
        }
        let current: f64 = family.iter().sum();
        if current > best_score + MIN_IMPROVEMENT {
            best_score = current;
            best_dag = state.to_dag();
            stale_steps = 0;
        }
    }
    Ok(HillClimbResult {
        variables: variables.iter().map(|v| v.name.clone()).collect(),
        dag: best_dag,
        score: best_score,
        iterations,
        families_scored: cache.stats().1,
    })
}

/// SplitMix64: fixed pseudo-random keys for Zobrist hashing of graphs.
fn splitmix(x: u64) -> u64 {
    let mut z = x.wrapping_add(1).wrapping_mul(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}
