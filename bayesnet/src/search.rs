//! What the two structure searches (MCMC and hill climbing) share: the
//! user-facing constraints and structure prior (by variable name), their
//! resolution to index form, and a search state that applies single-arc moves
//! (add, delete, reverse) while keeping descendant sets, so that acyclicity and
//! legality checks and neighbourhood counts are a few bit operations.

use serde::{Deserialize, Serialize};

use crate::bits::{BitRows, ones};
use crate::dag::Dag;
use crate::dataset::{Variable, find_variable};
use crate::error::{Error, Result};

/// Constraints on the structures a search may visit, by variable name.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Constraints {
    /// Variables that may have no parents (e.g. actions and object features).
    pub root_nodes: Vec<String>,
    /// Arcs `[from, to]` that may never be present.
    pub forbidden_arcs: Vec<(String, String)>,
    /// Arcs `[from, to]` that must always be present (never deleted or reversed).
    pub required_arcs: Vec<(String, String)>,
    /// Largest allowed parent set, if any.
    pub max_parents: Option<usize>,
}

/// Prior over structures.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum StructurePrior {
    /// Every DAG equally likely (BNT's default).
    #[default]
    Uniform,
    /// Independent arcs: arc `a -> b` is present with probability `p` (from
    /// `arcs` when listed there, else `default`), `0 < p < 1`, so
    /// `ln prior(G) = sum over arcs of ln(p / (1 - p))` plus a constant.
    /// `default: 0.5` with no `arcs` is the uniform prior.
    ArcProbabilities {
        default: f64,
        #[serde(default)]
        arcs: Vec<(String, String, f64)>,
    },
}

/// Constraints and prior in index form.
pub(crate) struct Resolved {
    pub n: usize,
    pub root: Vec<bool>,
    /// Row `j`, bit `i`: arc `i -> j` forbidden.
    pub forbidden: BitRows,
    /// Row `j`, bit `i`: arc `i -> j` required.
    pub required: BitRows,
    pub n_required: usize,
    pub max_parents: usize,
    /// `log_odds[i * n + j]`: prior log odds of arc `i -> j` (empty for uniform).
    pub log_odds: Vec<f64>,
    /// Mask of the valid bit positions `0..n` in a row.
    pub valid: Vec<u64>,
}

impl Resolved {
    pub fn new(
        variables: &[Variable],
        constraints: &Constraints,
        prior: &StructurePrior,
    ) -> Result<Self> {
        let n = variables.len();
        let mut root = vec![false; n];
        for name in &constraints.root_nodes {
            root[find_variable(variables, name, " in constraints.root_nodes")?] = true;
        }
        let arc = |a: &str, b: &str, field: &str| -> Result<(usize, usize)> {
            let ctx = format!(" in {field} ({a} -> {b})");
            let i = find_variable(variables, a, &ctx)?;
            let j = find_variable(variables, b, &ctx)?;
            if i == j {
                return Err(Error::InvalidConfig(format!(
                    "{field}: arc {a} -> {b} is a self-loop"
                )));
            }
            Ok((i, j))
        };
        let mut forbidden = BitRows::new(n);
        for (a, b) in &constraints.forbidden_arcs {
            let (i, j) = arc(a, b, "constraints.forbidden_arcs")?;
            forbidden.set(j, i);
        }
        let mut required = BitRows::new(n);
        let mut required_arcs = Vec::new();
        for (a, b) in &constraints.required_arcs {
            let (i, j) = arc(a, b, "constraints.required_arcs")?;
            if root[j] {
                return Err(Error::InvalidConfig(format!(
                    "constraints: arc {a} -> {b} is required but {b} is a root node"
                )));
            }
            if forbidden.get(j, i) {
                return Err(Error::InvalidConfig(format!(
                    "constraints: arc {a} -> {b} is both required and forbidden"
                )));
            }
            if !required.get(j, i) {
                required.set(j, i);
                required_arcs.push((i, j));
            }
        }
        if Dag::from_arcs(n, &required_arcs).is_err() {
            return Err(Error::InvalidConfig(
                "constraints.required_arcs contain a directed cycle".into(),
            ));
        }
        let max_parents = constraints.max_parents.unwrap_or(usize::MAX);
        for (j, v) in variables.iter().enumerate() {
            let k = required.row_count(j);
            if k > max_parents {
                return Err(Error::InvalidConfig(format!(
                    "constraints: '{}' has {k} required parents but max_parents is {max_parents}",
                    v.name
                )));
            }
        }
        let log_odds = match prior {
            StructurePrior::Uniform => Vec::new(),
            StructurePrior::ArcProbabilities { default, arcs } => {
                let check = |p: f64, what: &str| -> Result<f64> {
                    if p.is_finite() && p > 0.0 && p < 1.0 {
                        Ok(libm::log(p / (1.0 - p)))
                    } else {
                        Err(Error::InvalidConfig(format!(
                            "prior: {what} probability must lie strictly between 0 and 1, got {p} \
                             (use constraints.forbidden_arcs or required_arcs for 0 and 1)"
                        )))
                    }
                };
                let d = check(*default, "the default arc")?;
                let mut lo = vec![d; n * n];
                for (a, b, p) in arcs {
                    let (i, j) = arc(a, b, "prior.arcs")?;
                    lo[i * n + j] = check(*p, &format!("the {a} -> {b} arc"))?;
                }
                lo
            }
        };
        let words = forbidden.words();
        let mut valid = vec![0u64; words];
        for b in 0..n {
            valid[b / 64] |= 1 << (b % 64);
        }
        Ok(Resolved {
            n,
            root,
            forbidden,
            required,
            n_required: required_arcs.len(),
            max_parents,
            log_odds,
            valid,
        })
    }

    /// Prior log odds of arc `i -> j` (0 under the uniform prior).
    #[inline]
    pub fn arc_log_odds(&self, i: usize, j: usize) -> f64 {
        if self.log_odds.is_empty() {
            0.0
        } else {
            self.log_odds[i * self.n + j]
        }
    }

    /// Prior log term of a family.
    pub fn family_prior(&self, j: usize, parents: &[usize]) -> f64 {
        parents.iter().map(|&i| self.arc_log_odds(i, j)).sum()
    }

    /// The starting DAG: `init` (checked against the constraints) or the
    /// required arcs alone.
    pub fn initial_dag(
        &self,
        variables: &[Variable],
        init: Option<&[(String, String)]>,
    ) -> Result<Dag> {
        let Some(arcs) = init else {
            let mut parents = vec![Vec::new(); self.n];
            for (j, ps) in parents.iter_mut().enumerate() {
                ps.extend(self.required.row_ones(j));
            }
            return Dag::from_parents(parents);
        };
        let dag = Dag::from_named_arcs(variables, arcs)?;
        for j in 0..self.n {
            let name = &variables[j].name;
            if self.root[j] && !dag.parents(j).is_empty() {
                return Err(Error::InvalidConfig(format!(
                    "init: '{name}' is a root node but has parents"
                )));
            }
            if dag.parents(j).len() > self.max_parents {
                return Err(Error::InvalidConfig(format!(
                    "init: '{name}' has {} parents, more than max_parents = {}",
                    dag.parents(j).len(),
                    self.max_parents
                )));
            }
            for &i in dag.parents(j) {
                if self.forbidden.get(j, i) {
                    return Err(Error::InvalidConfig(format!(
                        "init: arc {} -> {name} is forbidden",
                        variables[i].name
                    )));
                }
            }
            for i in self.required.row_ones(j) {
                if !dag.has_arc(i, j) {
                    return Err(Error::InvalidConfig(format!(
                        "init: required arc {} -> {name} is missing",
                        variables[i].name
                    )));
                }
            }
        }
        Ok(dag)
    }
}

/// A single-arc change.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Move {
    Add(usize, usize),
    Delete(usize, usize),
    Reverse(usize, usize),
}

/// The current graph of a search, with parent, child and descendant bitsets.
#[derive(Clone)]
pub(crate) struct SearchState {
    n: usize,
    /// Row `j`, bit `i`: arc `i -> j`.
    pa: BitRows,
    /// Row `i`, bit `j`: arc `i -> j`.
    ch: BitRows,
    /// Row `i`: `i` and all its descendants.
    desc: BitRows,
    parents: Vec<Vec<usize>>,
    n_arcs: usize,
    order: Vec<usize>,
    indegree: Vec<usize>,
}

impl SearchState {
    pub fn from_dag(dag: &Dag) -> Self {
        let n = dag.n();
        let mut s = SearchState {
            n,
            pa: BitRows::new(n),
            ch: BitRows::new(n),
            desc: BitRows::new(n),
            parents: vec![Vec::new(); n],
            n_arcs: 0,
            order: Vec::with_capacity(n),
            indegree: vec![0; n],
        };
        for (i, j) in dag.arcs() {
            s.set_arc(i, j);
        }
        s.recompute_desc();
        s
    }

    pub fn to_dag(&self) -> Dag {
        Dag::from_parents(self.parents.clone()).expect("search states stay acyclic")
    }

    pub fn parents(&self, j: usize) -> &[usize] {
        &self.parents[j]
    }

    /// The parent bit matrix, a fingerprint of the graph.
    pub fn fingerprint(&self) -> &[u64] {
        self.pa.raw()
    }

    /// Arcs `(i, j)` in order of `j`, then `i`.
    pub fn for_each_arc(&self, mut f: impl FnMut(usize, usize)) {
        for j in 0..self.n {
            for &i in &self.parents[j] {
                f(i, j);
            }
        }
    }

    fn set_arc(&mut self, i: usize, j: usize) {
        self.pa.set(j, i);
        self.ch.set(i, j);
        let ps = &mut self.parents[j];
        let pos = ps.partition_point(|&p| p < i);
        ps.insert(pos, i);
        self.n_arcs += 1;
    }

    fn unset_arc(&mut self, i: usize, j: usize) {
        self.pa.clear(j, i);
        self.ch.clear(i, j);
        let ps = &mut self.parents[j];
        let pos = ps.partition_point(|&p| p < i);
        ps.remove(pos);
        self.n_arcs -= 1;
    }

    /// Descendant sets from scratch, children before parents.
    fn recompute_desc(&mut self) {
        let n = self.n;
        self.order.clear();
        for j in 0..n {
            self.indegree[j] = self.parents[j].len();
            if self.indegree[j] == 0 {
                self.order.push(j);
            }
        }
        let mut head = 0;
        while head < self.order.len() {
            let v = self.order[head];
            head += 1;
            for c in ones(self.ch.row(v)) {
                self.indegree[c] -= 1;
                if self.indegree[c] == 0 {
                    self.order.push(c);
                }
            }
        }
        debug_assert_eq!(self.order.len(), n);
        self.desc.clear_all();
        for k in (0..n).rev() {
            let v = self.order[k];
            self.desc.set(v, v);
            let w = self.desc.words();
            for word in 0..w {
                let mut bits = self.ch.row(v)[word];
                while bits != 0 {
                    let c = word * 64 + bits.trailing_zeros() as usize;
                    bits &= bits - 1;
                    self.desc.or_row_into(v, c);
                }
            }
        }
    }

    /// Adding `i -> j`: everything that reaches `i` now reaches `desc(j)`.
    fn add_desc(&mut self, i: usize, j: usize) {
        for a in 0..self.n {
            if self.desc.get(a, i) {
                self.desc.or_row_into(a, j);
            }
        }
    }

    #[inline]
    pub fn legal_add(&self, c: &Resolved, i: usize, j: usize) -> bool {
        i != j
            && !self.pa.get(j, i)
            && !c.root[j]
            && !c.forbidden.get(j, i)
            && self.parents[j].len() < c.max_parents
            && !self.desc.get(j, i)
    }

    #[inline]
    pub fn legal_delete(&self, c: &Resolved, i: usize, j: usize) -> bool {
        self.pa.get(j, i) && !c.required.get(j, i)
    }

    #[inline]
    pub fn legal_reverse(&self, c: &Resolved, i: usize, j: usize) -> bool {
        if !self.pa.get(j, i)
            || c.required.get(j, i)
            || c.root[i]
            || c.forbidden.get(i, j)
            || self.parents[i].len() >= c.max_parents
        {
            return false;
        }
        // No other path i -> ... -> j: no other parent of j descends from i.
        let w = self.pa.words();
        let pj = self.pa.row(j);
        let di = self.desc.row(i);
        for k in 0..w {
            let mut other = pj[k] & di[k];
            if k == i / 64 {
                other &= !(1 << (i % 64));
            }
            if other != 0 {
                return false;
            }
        }
        true
    }

    pub fn legal(&self, c: &Resolved, mv: Move) -> bool {
        match mv {
            Move::Add(i, j) => self.legal_add(c, i, j),
            Move::Delete(i, j) => self.legal_delete(c, i, j),
            Move::Reverse(i, j) => self.legal_reverse(c, i, j),
        }
    }

    /// Number of legal moves from the current graph.
    pub fn count_neighbours(&self, c: &Resolved) -> usize {
        let w = self.pa.words();
        let mut adds = 0;
        for j in 0..self.n {
            if c.root[j] || self.parents[j].len() >= c.max_parents {
                continue;
            }
            let (pj, dj, fj) = (self.pa.row(j), self.desc.row(j), c.forbidden.row(j));
            for k in 0..w {
                adds += (c.valid[k] & !pj[k] & !dj[k] & !fj[k]).count_ones() as usize;
            }
        }
        let deletes = self.n_arcs - c.n_required;
        let mut reverses = 0;
        for j in 0..self.n {
            for &i in &self.parents[j] {
                if self.legal_reverse(c, i, j) {
                    reverses += 1;
                }
            }
        }
        adds + deletes + reverses
    }

    /// Number of slots of the uniform proposal space (see `slot_move`).
    pub fn slot_count(&self) -> u64 {
        2 * self.n as u64 * (self.n as u64).saturating_sub(1)
    }

    /// The move of a proposal slot: ordered pair `(i, j)`, `i != j`, and a bit.
    /// With an arc `i -> j`, bit 0 deletes and bit 1 reverses it; without, bit 0
    /// adds it and bit 1 is no move. Every legal move has exactly one slot, so a
    /// uniform slot that is legal is a uniform legal move.
    pub fn slot_move(&self, slot: u64) -> Option<Move> {
        let n1 = self.n as u64 - 1;
        let pair = slot / 2;
        let bit = slot % 2;
        let i = (pair / n1) as usize;
        let jj = (pair % n1) as usize;
        let j = if jj >= i { jj + 1 } else { jj };
        if self.pa.get(j, i) {
            Some(if bit == 0 {
                Move::Delete(i, j)
            } else {
                Move::Reverse(i, j)
            })
        } else if bit == 0 {
            Some(Move::Add(i, j))
        } else {
            None
        }
    }

    /// Applies a legal move, keeping descendant sets current.
    pub fn apply(&mut self, mv: Move) {
        match mv {
            Move::Add(i, j) => {
                self.set_arc(i, j);
                self.add_desc(i, j);
            }
            Move::Delete(i, j) => {
                self.unset_arc(i, j);
                self.recompute_desc();
            }
            Move::Reverse(i, j) => {
                self.unset_arc(i, j);
                self.set_arc(j, i);
                self.recompute_desc();
            }
        }
    }

    /// Undoes `mv` (just applied) given the descendant sets saved before it.
    pub fn undo(&mut self, mv: Move, saved_desc: &BitRows) {
        match mv {
            Move::Add(i, j) => self.unset_arc(i, j),
            Move::Delete(i, j) => self.set_arc(i, j),
            Move::Reverse(i, j) => {
                self.unset_arc(j, i);
                self.set_arc(i, j);
            }
        }
        self.desc.copy_from(saved_desc);
    }

    pub fn desc(&self) -> &BitRows {
        &self.desc
    }
}
