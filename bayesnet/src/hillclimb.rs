//! Greedy hill climbing over DAGs with a tabu list, optionally iterated: at
//! each step take the best legal single-arc move (add, delete, reverse) whose
//! result was not visited recently; once no move improves, keep taking the
//! best non-tabu move for up to `max_tabu_steps` steps to escape the local
//! optimum. Iterated local search then "kicks" the best graph (reverses all
//! arcs at a node, clears a node, or reverses one arc) and climbs again,
//! keeping the first improvement, until no kick improves.
//! Everything is deterministic: no randomness is used.
//!
//! Move scores come from a table of "toggle" deltas, the change of a family's
//! score when one parent is added or removed; a move only invalidates the
//! columns of the families it changes, so a step costs O(n) score lookups plus
//! O(n^2) bit tests for legality.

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
    /// Rounds of iterated local search. Each round tries kicks of the best
    /// graph in a fixed order (reverse all arcs out of a node, or into it;
    /// remove all arcs at a node; reverse one arc), climbing again after each,
    /// until one leads to a better graph; the search ends when a round finds
    /// none. 0: a single climb.
    pub kick_rounds: usize,
    /// Upper bound on the number of moves of one climb.
    pub max_iterations: usize,
}

impl Default for HillClimbConfig {
    /// BDeu ESS 1, bnlearn's `tabu` defaults (list of 10, 10 non-improving
    /// steps), and up to 50 rounds of kicks.
    fn default() -> Self {
        HillClimbConfig {
            score: Score::Bdeu { ess: 1.0 },
            prior: StructurePrior::Uniform,
            constraints: Constraints::default(),
            init: None,
            tabu_length: 10,
            max_tabu_steps: 10,
            kick_rounds: 50,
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
    /// Moves taken, over all climbs.
    pub iterations: usize,
    /// Climbs run (1 + kicks tried).
    pub climbs: usize,
    /// Family scores computed (cache misses).
    pub families_scored: u64,
}

/// Improvements smaller than this are treated as ties (rounding noise).
const MIN_IMPROVEMENT: f64 = 1e-9;

/// Runs hill climbing (with tabu and kicks) on `data`. Deterministic.
pub fn hill_climb(data: &Dataset, config: &HillClimbConfig) -> Result<HillClimbResult> {
    let mut cache = FamilyScoreCache::new(data, config.score)?;
    let variables = data.variables();
    let c = Resolved::new(variables, &config.constraints, &config.prior)?;
    let init = c.initial_dag(variables, config.init.as_deref())?;
    let mut climber = Climber::new(&c);
    let (mut best_dag, mut best_score) = climber.climb(&mut cache, &init, config)?;
    let mut climbs = 1;
    for _ in 0..config.kick_rounds {
        let mut improved = false;
        for kick in kicks(&best_dag) {
            let Some(kicked) = kick.apply(&best_dag, &c) else {
                continue;
            };
            climbs += 1;
            let (dag, score) = climber.climb(&mut cache, &kicked, config)?;
            if score > best_score + MIN_IMPROVEMENT {
                best_dag = dag;
                best_score = score;
                improved = true;
                break;
            }
        }
        if !improved {
            break;
        }
    }
    Ok(HillClimbResult {
        variables: variables.iter().map(|v| v.name.clone()).collect(),
        dag: best_dag,
        score: best_score,
        iterations: climber.iterations,
        climbs,
        families_scored: cache.stats().1,
    })
}

/// A perturbation of a local optimum. Single-arc moves cannot turn a chain
/// learned in the wrong direction around (every intermediate graph scores
/// worse), so the larger kicks change all arcs at one node at once.
#[derive(Clone, Copy, Debug)]
enum Kick {
    /// Reverse every arc out of the node (it becomes a collider).
    FlipOut(usize),
    /// Reverse every arc into the node.
    FlipIn(usize),
    /// Remove every arc at the node, to be reinserted by the climb.
    Clear(usize),
    /// Reverse one arc.
    Reverse(usize, usize),
}

/// Kicks in the order they are tried: node flips, node clears, arc reversals.
fn kicks(dag: &Dag) -> Vec<Kick> {
    let n = dag.n();
    let mut out = Vec::with_capacity(3 * n + dag.n_arcs());
    for v in 0..n {
        out.push(Kick::FlipOut(v));
        out.push(Kick::FlipIn(v));
    }
    out.extend((0..n).map(Kick::Clear));
    out.extend(dag.arcs().into_iter().map(|(i, j)| Kick::Reverse(i, j)));
    out
}

impl Kick {
    /// The kicked graph, or `None` if the kick changes nothing or would break
    /// acyclicity or a constraint.
    fn apply(self, dag: &Dag, c: &Resolved) -> Option<Dag> {
        let arcs = dag.arcs();
        let (remove, reverse): (Vec<(usize, usize)>, bool) = match self {
            Kick::FlipOut(v) => (arcs.into_iter().filter(|&(a, _)| a == v).collect(), true),
            Kick::FlipIn(v) => (arcs.into_iter().filter(|&(_, b)| b == v).collect(), true),
            Kick::Clear(v) => (
                arcs.into_iter()
                    .filter(|&(a, b)| (a == v || b == v) && !c.required.get(b, a))
                    .collect(),
                false,
            ),
            Kick::Reverse(i, j) => (vec![(i, j)], true),
        };
        if remove.is_empty() || remove.iter().any(|&(a, b)| c.required.get(b, a)) {
            return None;
        }
        let mut kicked = dag.clone();
        for &(a, b) in &remove {
            kicked.remove_arc(a, b);
        }
        if reverse {
            for &(a, b) in &remove {
                if !kick_allowed(c, &kicked, b, a) || kicked.add_arc(b, a).is_err() {
                    return None;
                }
            }
        }
        Some(kicked)
    }
}

/// Whether adding `from -> to` to `dag` keeps the constraints.
fn kick_allowed(c: &Resolved, dag: &Dag, from: usize, to: usize) -> bool {
    !c.root[to] && !c.forbidden.get(to, from) && dag.parents(to).len() < c.max_parents
}

/// Reusable buffers of the climb.
struct Climber<'c> {
    c: &'c Resolved,
    n: usize,
    zobrist: Vec<u64>,
    /// `toggle[j * n + i]`: change of family `j`'s score when parent `i` is
    /// added (if absent) or removed (if present), prior included.
    toggle: Vec<f64>,
    family: Vec<f64>,
    iterations: usize,
}

impl<'c> Climber<'c> {
    fn new(c: &'c Resolved) -> Self {
        let n = c.n;
        Climber {
            c,
            n,
            zobrist: (0..n * n).map(|k| splitmix(k as u64)).collect(),
            toggle: vec![0.0; n * n],
            family: vec![0.0; n],
            iterations: 0,
        }
    }

    fn family_score(
        &self,
        cache: &mut FamilyScoreCache<'_>,
        j: usize,
        parents: &[usize],
    ) -> Result<f64> {
        Ok(cache.family_score(j, parents)? + self.c.family_prior(j, parents))
    }

    /// Recomputes the family score of `j` and its column of toggle deltas.
    fn refresh(
        &mut self,
        cache: &mut FamilyScoreCache<'_>,
        state: &SearchState,
        j: usize,
    ) -> Result<()> {
        let ps = state.parents(j);
        let base = self.family_score(cache, j, ps)?;
        self.family[j] = base;
        for i in 0..self.n {
            if i == j {
                continue;
            }
            let present = ps.binary_search(&i).is_ok();
            let other = if present {
                cache.family_score_without(j, ps, i)? + self.c.family_prior(j, ps)
                    - self.c.arc_log_odds(i, j)
            } else {
                if ps.len() >= self.c.max_parents || self.c.root[j] || self.c.forbidden.get(j, i) {
                    // Never a legal addition: skip the scoring.
                    self.toggle[j * self.n + i] = f64::NEG_INFINITY;
                    continue;
                }
                cache.family_score_with(j, ps, i)?
                    + self.c.family_prior(j, ps)
                    + self.c.arc_log_odds(i, j)
            };
            self.toggle[j * self.n + i] = other - base;
        }
        Ok(())
    }

    /// One tabu climb from `start`; returns the best graph seen and its score.
    fn climb(
        &mut self,
        cache: &mut FamilyScoreCache<'_>,
        start: &Dag,
        config: &HillClimbConfig,
    ) -> Result<(Dag, f64)> {
        let n = self.n;
        let mut state = SearchState::from_dag(start);
        for j in 0..n {
            self.refresh(cache, &state, j)?;
        }
        let mut hash = 0u64;
        state.for_each_arc(|i, j| hash ^= self.zobrist[i * n + j]);
        let mut best_score: f64 = self.family.iter().sum();
        let mut best_dag = start.clone();
        let mut tabu: VecDeque<u64> = VecDeque::new();
        if config.tabu_length > 0 {
            tabu.push_back(hash);
        }
        let mut stale_steps = 0;
        let mut steps = 0;
        while steps < config.max_iterations {
            // Best non-tabu move; candidates in slot order, so ties go to the first.
            let mut choice: Option<(Move, f64, u64)> = None;
            for slot in 0..state.slot_count() {
                let Some(mv) = state.slot_move(slot) else {
                    continue;
                };
                let (delta, new_hash) = match mv {
                    Move::Add(i, j) | Move::Delete(i, j) => {
                        (self.toggle[j * n + i], hash ^ self.zobrist[i * n + j])
                    }
                    Move::Reverse(i, j) => (
                        self.toggle[j * n + i] + self.toggle[i * n + j],
                        hash ^ self.zobrist[i * n + j] ^ self.zobrist[j * n + i],
                    ),
                };
                if choice.as_ref().is_some_and(|ch| delta <= ch.1) || delta == f64::NEG_INFINITY {
                    continue;
                }
                if !state.legal(self.c, mv) || tabu.contains(&new_hash) {
                    continue;
                }
                choice = Some((mv, delta, new_hash));
            }
            let Some((mv, delta, new_hash)) = choice else {
                break;
            };
            if delta <= MIN_IMPROVEMENT {
                if stale_steps >= config.max_tabu_steps {
                    break;
                }
                stale_steps += 1;
            }
            state.apply(mv);
            steps += 1;
            match mv {
                Move::Add(_, j) | Move::Delete(_, j) => self.refresh(cache, &state, j)?,
                Move::Reverse(i, j) => {
                    self.refresh(cache, &state, j)?;
                    self.refresh(cache, &state, i)?;
                }
            }
            hash = new_hash;
            if config.tabu_length > 0 {
                tabu.push_back(hash);
                while tabu.len() > config.tabu_length {
                    tabu.pop_front();
                }
            }
            let current: f64 = self.family.iter().sum();
            if current > best_score + MIN_IMPROVEMENT {
                best_score = current;
                best_dag = state.to_dag();
                stale_steps = 0;
            }
        }
        self.iterations += steps;
        Ok((best_dag, best_score))
    }
}

/// SplitMix64: fixed pseudo-random keys for Zobrist hashing of graphs.
fn splitmix(x: u64) -> u64 {
    let mut z = x.wrapping_add(1).wrapping_mul(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}
