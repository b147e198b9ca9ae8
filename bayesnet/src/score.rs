//! Decomposable structure scores (BDeu, K2, BIC): family counts from the data,
//! the score of one family (a node and its parent set), the score of a whole
//! DAG, and a cache of family scores for the structure searches.

use serde::{Deserialize, Serialize};

use crate::bits::FxHashMap;
use crate::dag::Dag;
use crate::dataset::Dataset;
use crate::error::{Error, Result};

/// A decomposable score: `score(G) = sum over nodes of family_score(node, parents)`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Score {
    /// Bayesian-Dirichlet log marginal likelihood with BDeu pseudo-counts
    /// `a_ijk = ess / (q_i r_i)` (BNT's default with `ess = 1`).
    Bdeu { ess: f64 },
    /// Cooper-Herskovits log marginal likelihood with all pseudo-counts 1.
    K2,
    /// Maximised log likelihood minus `0.5 ln(N) q_i (r_i - 1)` per family.
    Bic,
}

impl Default for Score {
    fn default() -> Self {
        Score::Bdeu { ess: 1.0 }
    }
}

impl Score {
    /// Checks the parameters (`ess` must be finite and positive).
    pub fn validate(&self) -> Result<()> {
        if let Score::Bdeu { ess } = *self
            && !(ess.is_finite() && ess > 0.0)
        {
            return Err(Error::InvalidConfig(format!(
                "score.ess must be a positive finite number, got {ess}"
            )));
        }
        Ok(())
    }

    /// Score of one family (`parents` in any order; the score does not depend on it).
    pub fn family_score(&self, data: &Dataset, child: usize, parents: &[usize]) -> Result<f64> {
        self.validate()?;
        check_family(data, child, parents)?;
        let mut counter = FamilyCounter::default();
        counter.score(self, data, child, parents)
    }

    /// Score of a whole DAG: for BDeu and K2 the log marginal likelihood
    /// `ln p(data | G)` (natural log); for BIC the BIC score. Families are added
    /// in node order.
    pub fn log_marginal_likelihood(&self, dag: &Dag, data: &Dataset) -> Result<f64> {
        self.validate()?;
        if dag.n() != data.n_vars() {
            return Err(Error::InvalidDag(format!(
                "the graph has {} nodes but the data set has {} variables",
                dag.n(),
                data.n_vars()
            )));
        }
        let mut counter = FamilyCounter::default();
        let mut total = 0.0;
        for j in 0..dag.n() {
            total += counter.score(self, data, j, dag.parents(j))?;
        }
        Ok(total)
    }
}

fn check_family(data: &Dataset, child: usize, parents: &[usize]) -> Result<()> {
    let n = data.n_vars();
    for &v in parents.iter().chain(std::iter::once(&child)) {
        if v >= n {
            return Err(Error::IndexOutOfRange {
                what: "variable",
                index: v,
                len: n,
            });
        }
    }
    if parents.contains(&child) {
        return Err(Error::InvalidDag(format!(
            "variable {child} cannot be its own parent"
        )));
    }
    Ok(())
}

/// Number of parent configurations, or an error if it overflows.
fn configurations(data: &Dataset, child: usize, parents: &[usize]) -> Result<(u64, u64)> {
    let mut q: u64 = 1;
    for &p in parents {
        q = q
            .checked_mul(data.variables()[p].cardinality() as u64)
            .ok_or_else(|| {
                Error::TooLarge(format!(
                    "the family of '{}' with {} parents has more than 2^64 parent configurations",
                    data.variables()[child].name,
                    parents.len()
                ))
            })?;
    }
    let r = data.variables()[child].cardinality() as u64;
    q.checked_mul(r).ok_or_else(|| {
        Error::TooLarge(format!(
            "the family of '{}' has more than 2^64 cells",
            data.variables()[child].name
        ))
    })?;
    Ok((q, r))
}

/// Dense count tables up to this many cells (or twice the rows, if larger);
/// beyond, counts are gathered by sorting the observed cells.
const DENSE_CELLS: u64 = 1 << 16;

/// Dense family counts in CPT layout: cell `cfg * r + k`, where `cfg` runs over
/// parent configurations in the given parent order with the last parent fastest.
pub fn family_counts(data: &Dataset, child: usize, parents: &[usize]) -> Result<Vec<u64>> {
    check_family(data, child, parents)?;
    let (q, r) = configurations(data, child, parents)?;
    let cells = usize::try_from(q * r)
        .ok()
        .filter(|&c| c <= 1 << 28)
        .ok_or_else(|| {
            Error::TooLarge(format!(
                "the CPT of '{}' would have {} cells",
                data.variables()[child].name,
                q * r
            ))
        })?;
    let mut counts = vec![0u64; cells];
    let child_col = data.column(child);
    for row in 0..data.n_rows() {
        let mut cfg = 0usize;
        for &p in parents {
            cfg = cfg * data.variables()[p].cardinality() + data.value(row, p);
        }
        counts[cfg * r as usize + child_col[row] as usize] += 1;
    }
    Ok(counts)
}

/// Scratch buffers for counting families quickly.
#[derive(Default)]
pub(crate) struct FamilyCounter {
    cfg: Vec<u64>,
    dense: Vec<u32>,
    cell_counts: Vec<u32>,
}

impl FamilyCounter {
    /// The family score; the caller has checked indices and the score.
    pub(crate) fn score(
        &mut self,
        score: &Score,
        data: &Dataset,
        child: usize,
        parents: &[usize],
    ) -> Result<f64> {
        let (q, r) = configurations(data, child, parents)?;
        let n_rows = data.n_rows();
        // Parent configuration of every row, last parent fastest.
        self.cfg.clear();
        self.cfg.resize(n_rows, 0);
        for &p in parents {
            let card = data.variables()[p].cardinality() as u64;
            for (c, &s) in self.cfg.iter_mut().zip(data.column(p)) {
                *c = *c * card + s as u64;
            }
        }
        let child_col = data.column(child);
        let r_us = r as usize;
        let mut acc = FamilyAccumulator::new(score, q, r, n_rows);
        if q * r <= DENSE_CELLS.max(2 * n_rows as u64) {
            let cells = (q * r) as usize;
            self.dense.clear();
            self.dense.resize(cells, 0);
            for (&c, &k) in self.cfg.iter().zip(child_col) {
                self.dense[c as usize * r_us + k as usize] += 1;
            }
            for row in self.dense.chunks_exact(r_us) {
                acc.add_configuration(row);
            }
        } else {
            for (c, &k) in self.cfg.iter_mut().zip(child_col) {
                *c = *c * r + k as u64;
            }
            self.cfg.sort_unstable();
            let mut i = 0;
            while i < self.cfg.len() {
                let config = self.cfg[i] / r;
                self.cell_counts.clear();
                self.cell_counts.resize(r_us, 0);
                while i < self.cfg.len() && self.cfg[i] / r == config {
                    self.cell_counts[(self.cfg[i] % r) as usize] += 1;
                    i += 1;
                }
                acc.add_configuration(&self.cell_counts);
            }
        }
        Ok(acc.finish())
    }
}

/// Accumulates a family score one parent configuration at a time, in order.
struct FamilyAccumulator {
    kind: Kind,
    total: f64,
}

enum Kind {
    Dirichlet {
        a_ij: f64,
        a_ijk: f64,
        lg_a_ij: f64,
        lg_a_ijk: f64,
    },
    Bic,
}

impl FamilyAccumulator {
    fn new(score: &Score, q: u64, r: u64, n_rows: usize) -> Self {
        let dirichlet = |a_ijk: f64| {
            let a_ij = a_ijk * r as f64;
            Kind::Dirichlet {
                a_ij,
                a_ijk,
                lg_a_ij: libm::lgamma(a_ij),
                lg_a_ijk: libm::lgamma(a_ijk),
            }
        };
        match *score {
            Score::Bdeu { ess } => FamilyAccumulator {
                kind: dirichlet(ess / (q as f64 * r as f64)),
                total: 0.0,
            },
            Score::K2 => FamilyAccumulator {
                kind: dirichlet(1.0),
                total: 0.0,
            },
            Score::Bic => {
                let penalty = if n_rows > 0 {
                    0.5 * libm::log(n_rows as f64) * q as f64 * (r as f64 - 1.0)
                } else {
                    0.0
                };
                FamilyAccumulator {
                    kind: Kind::Bic,
                    total: -penalty,
                }
            }
        }
    }

    /// Adds one parent configuration's child counts `N_ij1 .. N_ijr`.
    fn add_configuration(&mut self, counts: &[u32]) {
        let n_ij: u64 = counts.iter().map(|&c| c as u64).sum();
        if n_ij == 0 {
            return;
        }
        match self.kind {
            Kind::Dirichlet {
                a_ij,
                a_ijk,
                lg_a_ij,
                lg_a_ijk,
            } => {
                let mut s = lg_a_ij - libm::lgamma(a_ij + n_ij as f64);
                for &c in counts {
                    if c > 0 {
                        s += libm::lgamma(a_ijk + c as f64) - lg_a_ijk;
                    }
                }
                self.total += s;
            }
            Kind::Bic => {
                let ln_nij = libm::log(n_ij as f64);
                let mut s = 0.0;
                for &c in counts {
                    if c > 0 {
                        s += c as f64 * (libm::log(c as f64) - ln_nij);
                    }
                }
                self.total += s;
            }
        }
    }

    fn finish(self) -> f64 {
        self.total
    }
}

/// Family scores memoised by (child, parent set). Structure searches revisit
/// the same families constantly, so after a short warm-up almost every lookup
/// is a hit. The map is only looked up, never iterated, so its order cannot
/// reach any output.
pub struct FamilyScoreCache<'a> {
    data: &'a Dataset,
    score: Score,
    map: FxHashMap<Box<[u32]>, f64>,
    key: Vec<u32>,
    counter: FamilyCounter,
    hits: u64,
    misses: u64,
}

impl<'a> FamilyScoreCache<'a> {
    /// An empty cache for `score` on `data`.
    pub fn new(data: &'a Dataset, score: Score) -> Result<Self> {
        score.validate()?;
        Ok(FamilyScoreCache {
            data,
            score,
            map: FxHashMap::default(),
            key: Vec::new(),
            counter: FamilyCounter::default(),
            hits: 0,
            misses: 0,
        })
    }

    /// The data set scored.
    pub fn data(&self) -> &'a Dataset {
        self.data
    }

    /// The score used.
    pub fn score(&self) -> Score {
        self.score
    }

    /// Score of `child` with the parent set `parents` (sorted ascending).
    pub fn family_score(&mut self, child: usize, parents: &[usize]) -> Result<f64> {
        debug_assert!(parents.windows(2).all(|w| w[0] < w[1]));
        self.key.clear();
        self.key.push(child as u32);
        self.key.extend(parents.iter().map(|&p| p as u32));
        self.lookup_key()
    }

    /// Score of `child` with `parents` (sorted) plus `extra` (not in `parents`).
    pub fn family_score_with(
        &mut self,
        child: usize,
        parents: &[usize],
        extra: usize,
    ) -> Result<f64> {
        self.key.clear();
        self.key.push(child as u32);
        let pos = parents.partition_point(|&p| p < extra);
        self.key.extend(parents[..pos].iter().map(|&p| p as u32));
        self.key.push(extra as u32);
        self.key.extend(parents[pos..].iter().map(|&p| p as u32));
        self.lookup_key()
    }

    /// Score of `child` with `parents` (sorted) minus `removed`.
    pub fn family_score_without(
        &mut self,
        child: usize,
        parents: &[usize],
        removed: usize,
    ) -> Result<f64> {
        self.key.clear();
        self.key.push(child as u32);
        self.key
            .extend(parents.iter().filter(|&&p| p != removed).map(|&p| p as u32));
        self.lookup_key()
    }

    /// Looks up (or computes and stores) the family in `self.key`: child, then parents.
    fn lookup_key(&mut self) -> Result<f64> {
        if let Some(&s) = self.map.get(self.key.as_slice()) {
            self.hits += 1;
            return Ok(s);
        }
        let child = self.key[0] as usize;
        let parents: Vec<usize> = self.key[1..].iter().map(|&p| p as usize).collect();
        check_family(self.data, child, &parents)?;
        let s = self
            .counter
            .score(&self.score, self.data, child, &parents)?;
        self.misses += 1;
        self.map.insert(self.key.clone().into_boxed_slice(), s);
        Ok(s)
    }

    /// Score of a whole DAG from cached family scores.
    pub fn dag_score(&mut self, dag: &Dag) -> Result<f64> {
        let mut total = 0.0;
        for j in 0..dag.n() {
            total += self.family_score(j, dag.parents(j))?;
        }
        Ok(total)
    }

    /// (cache hits, cache misses) so far.
    pub fn stats(&self) -> (u64, u64) {
        (self.hits, self.misses)
    }
}
