//! Discrete Bayesian networks: variables, a DAG and one conditional probability
//! table (CPT) per variable. Parameters are learned as the Dirichlet posterior
//! mean (BDeu or K2 pseudo-counts, as BNT's `learn_params`); the counts are
//! kept so that an online update with new data equals batch learning on the
//! union. Networks (de)serialize to JSON and can be sampled.

use std::path::Path;

use serde::{Deserialize, Serialize};

use rand::RngExt;

use crate::dag::Dag;
use crate::dataset::{Dataset, Variable, find_variable, validate_variables};
use crate::error::{Error, Result, join_names};
use crate::score::family_counts;

/// Largest deviation of a CPT row sum from 1 accepted when building a network
/// (published networks are printed with a few digits; the bnlearn repository
/// files deviate by at most 3e-7).
pub const ROW_SUM_TOLERANCE: f64 = 1e-4;

/// Dirichlet pseudo-counts for parameter learning.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Prior {
    /// `a_ijk = ess / (q_i r_i)` (BNT's `dirichlet_weight` with BDeu type).
    Bdeu { ess: f64 },
    /// `a_ijk = 1`.
    K2,
}

impl Default for Prior {
    fn default() -> Self {
        Prior::Bdeu { ess: 1.0 }
    }
}

impl Prior {
    fn pseudo_count(&self, q: usize, r: usize) -> Result<f64> {
        match *self {
            Prior::Bdeu { ess } if ess.is_finite() && ess > 0.0 => Ok(ess / (q as f64 * r as f64)),
            Prior::Bdeu { ess } => Err(Error::InvalidConfig(format!(
                "prior.ess must be a positive finite number, got {ess}"
            ))),
            Prior::K2 => Ok(1.0),
        }
    }
}

/// The conditional distribution of one variable given its parents. Values are
/// a row-major array of shape `(card(parents[0]), ..., card(parents[k-1]),
/// card(child))`: one row per parent configuration (last parent fastest), the
/// child's state fastest. The parent order is the table's own (from a BIF file,
/// say); learned tables use ascending variable index.
#[derive(Clone, Debug, PartialEq)]
pub struct Cpt {
    parents: Vec<usize>,
    values: Vec<f64>,
}

impl Cpt {
    /// A table; checked against the variables when the network is built.
    pub fn new(parents: Vec<usize>, values: Vec<f64>) -> Self {
        Cpt { parents, values }
    }

    /// Parents in table order.
    pub fn parents(&self) -> &[usize] {
        &self.parents
    }

    /// All values (see the type's documentation for the layout).
    pub fn values(&self) -> &[f64] {
        &self.values
    }

    /// The distribution of the child for parent configuration `config`.
    pub(crate) fn row(&self, config: usize, child_card: usize) -> &[f64] {
        &self.values[config * child_card..(config + 1) * child_card]
    }
}

/// What parameter learning kept for online updates.
#[derive(Clone, Debug, PartialEq)]
struct Learning {
    prior: Prior,
    /// Counts per variable, in the layout of its CPT.
    counts: Vec<Vec<u64>>,
}

/// A discrete Bayesian network.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "NetworkFile", into = "NetworkFile")]
pub struct Network {
    variables: Vec<Variable>,
    dag: Dag,
    cpts: Vec<Cpt>,
    learning: Option<Learning>,
}

impl Network {
    /// Builds a network from variables and one CPT per variable (same order).
    /// Checks shapes, that values are finite and non-negative, that each row
    /// sums to 1 within [`ROW_SUM_TOLERANCE`], and that the graph is acyclic.
    pub fn new(variables: Vec<Variable>, cpts: Vec<Cpt>) -> Result<Self> {
        validate_variables(&variables)?;
        if cpts.len() != variables.len() {
            return Err(Error::InvalidNetwork(format!(
                "{} variables but {} CPTs",
                variables.len(),
                cpts.len()
            )));
        }
        let n = variables.len();
        let mut parent_lists = Vec::with_capacity(n);
        for (j, cpt) in cpts.iter().enumerate() {
            let name = &variables[j].name;
            let mut sorted = cpt.parents.clone();
            sorted.sort_unstable();
            if sorted.windows(2).any(|w| w[0] == w[1]) {
                return Err(Error::InvalidNetwork(format!(
                    "the CPT of '{name}' lists a parent twice"
                )));
            }
            if let Some(&p) = sorted.iter().find(|&&p| p >= n || p == j) {
                return Err(Error::InvalidNetwork(format!(
                    "the CPT of '{name}' has invalid parent index {p}"
                )));
            }
            let expected = table_size(&variables, j, &cpt.parents)?;
            if cpt.values.len() != expected {
                return Err(Error::InvalidNetwork(format!(
                    "the CPT of '{name}' has {} values; its shape needs {expected}",
                    cpt.values.len()
                )));
            }
            let r = variables[j].cardinality();
            for (config, row) in cpt.values.chunks_exact(r).enumerate() {
                let bad = row.iter().any(|v| !v.is_finite() || *v < 0.0);
                let sum: f64 = row.iter().sum();
                if bad || (sum - 1.0).abs() > ROW_SUM_TOLERANCE {
                    return Err(Error::InvalidNetwork(format!(
                        "the CPT of '{name}', row ({}): values {:?} {}",
                        describe_config(&variables, &cpt.parents, config),
                        row,
                        if bad {
                            "must be finite and non-negative".to_string()
                        } else {
                            format!("sum to {sum}, not 1")
                        }
                    )));
                }
            }
            parent_lists.push(sorted);
        }
        let cycle = find_cycle(&parent_lists);
        let dag = Dag::from_parents(parent_lists).map_err(|e| match e {
            Error::Cycle(_) => Error::InvalidNetwork(format!(
                "the CPTs' parents form a directed cycle: {}",
                cycle
                    .iter()
                    .map(|&v| variables[v].name.as_str())
                    .collect::<Vec<_>>()
                    .join(" -> ")
            )),
            other => other,
        })?;
        Ok(Network {
            variables,
            dag,
            cpts,
            learning: None,
        })
    }

    /// Learns the CPTs of `dag` from `data` as the Dirichlet posterior mean
    /// `(N_ijk + a_ijk) / (N_ij + a_ij)`; keeps the counts for [`Network::update`].
    pub fn fit(dag: &Dag, data: &Dataset, prior: Prior) -> Result<Self> {
        if dag.n() != data.n_vars() {
            return Err(Error::InvalidDag(format!(
                "the graph has {} nodes but the data set has {} variables",
                dag.n(),
                data.n_vars()
            )));
        }
        let variables = data.variables().to_vec();
        let mut counts = Vec::with_capacity(dag.n());
        let mut cpts = Vec::with_capacity(dag.n());
        for (j, var) in variables.iter().enumerate() {
            let parents = dag.parents(j).to_vec();
            let c = family_counts(data, j, &parents)?;
            cpts.push(Cpt::new(
                parents,
                posterior_mean(&c, var.cardinality(), prior)?,
            ));
            counts.push(c);
        }
        Ok(Network {
            variables,
            dag: dag.clone(),
            cpts,
            learning: Some(Learning { prior, counts }),
        })
    }

    /// Adds the counts of new observations and recomputes the CPTs; the result
    /// equals [`Network::fit`] on the union of all data. `data` must have the
    /// network's variables (any column order); states are matched by name.
    pub fn update(&mut self, data: &Dataset) -> Result<()> {
        let Some(learning) = &self.learning else {
            return Err(Error::InvalidNetwork(
                "this network has no counts (it was not learned from data), so it cannot be updated"
                    .into(),
            ));
        };
        let mut aligned = Dataset::empty(self.variables.clone())?;
        aligned.append(data)?;
        let mut new_counts = Vec::with_capacity(self.cpts.len());
        let mut new_values = Vec::with_capacity(self.cpts.len());
        for (j, cpt) in self.cpts.iter().enumerate() {
            let mut c = family_counts(&aligned, j, &cpt.parents)?;
            for (a, b) in c.iter_mut().zip(&learning.counts[j]) {
                *a += b;
            }
            new_values.push(posterior_mean(
                &c,
                self.variables[j].cardinality(),
                learning.prior,
            )?);
            new_counts.push(c);
        }
        for (cpt, v) in self.cpts.iter_mut().zip(new_values) {
            cpt.values = v;
        }
        if let Some(l) = &mut self.learning {
            l.counts = new_counts;
        }
        Ok(())
    }

    /// The variables, in index order.
    pub fn variables(&self) -> &[Variable] {
        &self.variables
    }

    /// Number of variables.
    pub fn n_vars(&self) -> usize {
        self.variables.len()
    }

    /// The graph (parents sorted by index).
    pub fn dag(&self) -> &Dag {
        &self.dag
    }

    /// The CPT of variable `j`.
    pub fn cpt(&self, j: usize) -> &Cpt {
        &self.cpts[j]
    }

    /// All CPTs, in variable order.
    pub fn cpts(&self) -> &[Cpt] {
        &self.cpts
    }

    /// Index of a variable by name, or an error listing the names.
    pub fn var_index(&self, name: &str) -> Result<usize> {
        find_variable(&self.variables, name, "")
    }

    /// The Dirichlet prior used for learning, if the network was learned.
    pub fn prior(&self) -> Option<Prior> {
        self.learning.as_ref().map(|l| l.prior)
    }

    /// The counts behind the CPT of `j` (same layout), if learned.
    pub fn counts(&self, j: usize) -> Option<&[u64]> {
        self.learning.as_ref().map(|l| l.counts[j].as_slice())
    }

    /// Drops the learning counts (the result can no longer be updated).
    pub fn without_counts(mut self) -> Self {
        self.learning = None;
        self
    }

    /// The child distribution of row `config` of the CPT of `j` (rows run over
    /// parent configurations in table order, last parent fastest), if both exist.
    pub fn cpt_row(&self, j: usize, config: usize) -> Option<&[f64]> {
        let r = self.variables.get(j)?.cardinality();
        self.cpts[j].values.get(config * r..(config + 1) * r)
    }

    /// Row index of the CPT of `j` for a full assignment of state indices.
    pub(crate) fn config_index(&self, j: usize, assignment: &[usize]) -> usize {
        let mut cfg = 0;
        for &p in &self.cpts[j].parents {
            cfg = cfg * self.variables[p].cardinality() + assignment[p];
        }
        cfg
    }

    /// Joint probability of a full assignment (one state index per variable).
    pub fn probability(&self, assignment: &[usize]) -> Result<f64> {
        self.check_assignment(assignment)?;
        let mut p = 1.0;
        for j in 0..self.n_vars() {
            let r = self.variables[j].cardinality();
            p *= self.cpts[j].values[self.config_index(j, assignment) * r + assignment[j]];
        }
        Ok(p)
    }

    fn check_assignment(&self, assignment: &[usize]) -> Result<()> {
        if assignment.len() != self.n_vars() {
            return Err(Error::InvalidData(format!(
                "an assignment needs {} values, got {}",
                self.n_vars(),
                assignment.len()
            )));
        }
        for (v, &s) in assignment.iter().enumerate() {
            if s >= self.variables[v].cardinality() {
                return Err(Error::IndexOutOfRange {
                    what: "state",
                    index: s,
                    len: self.variables[v].cardinality(),
                });
            }
        }
        Ok(())
    }

    /// Draws `n` independent rows by forward sampling (parents first).
    pub fn sample<R: rand::Rng + ?Sized>(&self, n: usize, rng: &mut R) -> Dataset {
        let order = self.dag.topological_order();
        let nv = self.n_vars();
        let mut columns = vec![Vec::with_capacity(n); nv];
        let mut row = vec![0usize; nv];
        for _ in 0..n {
            for &j in &order {
                let r = self.variables[j].cardinality();
                let probs = self.cpts[j].row(self.config_index(j, &row), r);
                row[j] = draw_state(probs, rng);
            }
            for (col, &s) in columns.iter_mut().zip(&row) {
                col.push(s as u8);
            }
        }
        Dataset::from_columns(self.variables.clone(), columns)
            .expect("sampled states are within range")
    }

    /// Pretty-printed JSON (see the README for the format).
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).expect("networks serialize")
    }

    /// Reads the JSON form written by [`Network::to_json`].
    pub fn from_json(text: &str) -> Result<Self> {
        serde_json::from_str(text).map_err(|source| Error::Json {
            origin: "network".into(),
            source,
        })
    }

    /// Reads a network from a `.json` or `.bif` file (other extensions: JSON if
    /// the text starts with `{`, else BIF).
    pub fn from_path(path: impl AsRef<Path>) -> Result<Self> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|source| Error::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let origin = path.display().to_string();
        let ext = path.extension().and_then(|e| e.to_str()).unwrap_or("");
        let json = match ext.to_ascii_lowercase().as_str() {
            "json" => true,
            "bif" => false,
            _ => text.trim_start().starts_with('{'),
        };
        if json {
            serde_json::from_str(&text).map_err(|source| Error::Json { origin, source })
        } else {
            crate::bif::parse_bif(&text, &origin)
        }
    }

    /// BIF text (pgmpy / bnlearn dialect).
    pub fn to_bif(&self) -> Result<String> {
        crate::bif::write_bif(self, "unknown")
    }

    /// Reads BIF text (pgmpy / bnlearn dialect).
    pub fn from_bif(text: &str) -> Result<Self> {
        crate::bif::parse_bif(text, "BIF input")
    }

    /// Graphviz DOT text of the network's graph.
    pub fn to_dot(&self) -> String {
        let names: Vec<&str> = self.variables.iter().map(|v| v.name.as_str()).collect();
        self.dag.to_dot(&names)
    }
}

/// Number of cells of the CPT of `j` with `parents`.
/// The most cells a CPT may have (16,777,216: 128 MiB of probabilities); a BIF row naming
/// 40 binary parents would ask for 2^41.
pub const MAX_CPT_CELLS: usize = 1 << 24;

/// A directed cycle in `parents` (node, its parent, ..., node), as parent -> child order;
/// empty if there is none.
fn find_cycle(parents: &[Vec<usize>]) -> Vec<usize> {
    // 0 unvisited, 1 on the stack, 2 done; iterative DFS along parent links.
    let n = parents.len();
    let mut state = vec![0u8; n];
    for start in 0..n {
        if state[start] != 0 {
            continue;
        }
        let mut stack: Vec<(usize, usize)> = vec![(start, 0)];
        state[start] = 1;
        while let Some(&mut (v, ref mut k)) = stack.last_mut() {
            if let Some(&p) = parents[v].get(*k) {
                *k += 1;
                if p >= n {
                    continue;
                }
                if state[p] == 1 {
                    // The stack from p to v, then p again: each is a child of the next.
                    let from = stack.iter().position(|&(u, _)| u == p).unwrap_or(0);
                    let mut cycle: Vec<usize> = stack[from..].iter().map(|&(u, _)| u).collect();
                    cycle.push(p);
                    cycle.reverse();
                    return cycle;
                }
                if state[p] == 0 {
                    state[p] = 1;
                    stack.push((p, 0));
                }
            } else {
                state[v] = 2;
                stack.pop();
            }
        }
    }
    Vec::new()
}

fn table_size(variables: &[Variable], j: usize, parents: &[usize]) -> Result<usize> {
    let mut size = variables[j].cardinality();
    for &p in parents {
        size = size
            .checked_mul(variables[p].cardinality())
            .filter(|&s| s <= MAX_CPT_CELLS)
            .ok_or_else(|| {
                Error::TooLarge(format!(
                    "the CPT of '{}' would have more than {MAX_CPT_CELLS} cells",
                    variables[j].name
                ))
            })?;
    }
    Ok(size)
}

/// "A=a, B=b" for row `config` of a table with these parents.
pub(crate) fn describe_config(variables: &[Variable], parents: &[usize], config: usize) -> String {
    let mut states = vec![0; parents.len()];
    let mut rest = config;
    for (k, &p) in parents.iter().enumerate().rev() {
        let c = variables[p].cardinality();
        states[k] = rest % c;
        rest /= c;
    }
    let parts: Vec<String> = parents
        .iter()
        .zip(&states)
        .map(|(&p, &s)| format!("{}={}", variables[p].name, variables[p].states[s]))
        .collect();
    join_names(&parts)
}

/// Posterior mean of each row from counts and a Dirichlet prior.
fn posterior_mean(counts: &[u64], r: usize, prior: Prior) -> Result<Vec<f64>> {
    let q = counts.len() / r;
    let a = prior.pseudo_count(q, r)?;
    let mut values = Vec::with_capacity(counts.len());
    for row in counts.chunks_exact(r) {
        let n_ij: u64 = row.iter().sum();
        let denom = n_ij as f64 + a * r as f64;
        values.extend(row.iter().map(|&c| (c as f64 + a) / denom));
    }
    Ok(values)
}

/// JSON form of a network: CPT rows as nested lists, parents by name.
#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct NetworkFile {
    variables: Vec<Variable>,
    cpts: Vec<CptFile>,
    /// Present when the network was learned (with `counts` in every CPT).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    prior: Option<Prior>,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct CptFile {
    variable: String,
    parents: Vec<String>,
    /// One row per parent configuration (last parent fastest).
    table: Vec<Vec<f64>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    counts: Option<Vec<Vec<u64>>>,
}

impl From<Network> for NetworkFile {
    fn from(net: Network) -> Self {
        let cpts = net
            .cpts
            .iter()
            .enumerate()
            .map(|(j, cpt)| {
                let r = net.variables[j].cardinality();
                CptFile {
                    variable: net.variables[j].name.clone(),
                    parents: cpt
                        .parents
                        .iter()
                        .map(|&p| net.variables[p].name.clone())
                        .collect(),
                    table: cpt.values.chunks_exact(r).map(<[f64]>::to_vec).collect(),
                    counts: net
                        .learning
                        .as_ref()
                        .map(|l| l.counts[j].chunks_exact(r).map(<[u64]>::to_vec).collect()),
                }
            })
            .collect();
        NetworkFile {
            prior: net.learning.as_ref().map(|l| l.prior),
            variables: net.variables,
            cpts,
        }
    }
}

impl TryFrom<NetworkFile> for Network {
    type Error = Error;
    fn try_from(f: NetworkFile) -> Result<Self> {
        validate_variables(&f.variables)?;
        let n = f.variables.len();
        let mut slots: Vec<Option<(Cpt, Option<Vec<u64>>)>> = vec![None; n];
        for c in f.cpts {
            let j = find_variable(&f.variables, &c.variable, " (CPT variable)")?;
            if slots[j].is_some() {
                return Err(Error::InvalidNetwork(format!(
                    "variable '{}' has two CPTs",
                    c.variable
                )));
            }
            let parents = c
                .parents
                .iter()
                .map(|p| {
                    find_variable(
                        &f.variables,
                        p,
                        &format!(" (parent in the CPT of '{}')", c.variable),
                    )
                })
                .collect::<Result<Vec<_>>>()?;
            let r = f.variables[j].cardinality();
            if let Some(row) = c.table.iter().find(|row| row.len() != r) {
                return Err(Error::InvalidNetwork(format!(
                    "the CPT of '{}' has a row of {} values; the variable has {r} states",
                    c.variable,
                    row.len()
                )));
            }
            let counts = match c.counts {
                Some(rows) => {
                    if rows.len() != c.table.len() || rows.iter().any(|row| row.len() != r) {
                        return Err(Error::InvalidNetwork(format!(
                            "the counts of '{}' do not have the shape of its table",
                            c.variable
                        )));
                    }
                    Some(rows.concat())
                }
                None => None,
            };
            slots[j] = Some((Cpt::new(parents, c.table.concat()), counts));
        }
        let mut cpts = Vec::with_capacity(n);
        let mut counts = Vec::with_capacity(n);
        for (j, slot) in slots.into_iter().enumerate() {
            let (cpt, c) = slot.ok_or_else(|| {
                Error::InvalidNetwork(format!("variable '{}' has no CPT", f.variables[j].name))
            })?;
            cpts.push(cpt);
            counts.push(c);
        }
        let mut net = Network::new(f.variables, cpts)?;
        match f.prior {
            Some(prior) => {
                let counts = counts
                    .into_iter()
                    .enumerate()
                    .map(|(j, c)| {
                        c.ok_or_else(|| {
                            Error::InvalidNetwork(format!(
                                "the network has a prior but the CPT of '{}' has no counts",
                                net.variables[j].name
                            ))
                        })
                    })
                    .collect::<Result<Vec<_>>>()?;
                prior.pseudo_count(1, 1)?;
                net.learning = Some(Learning { prior, counts });
            }
            None => {
                if counts.iter().any(Option::is_some) {
                    return Err(Error::InvalidNetwork(
                        "CPT counts are given but no prior; add \"prior\" to make the network updatable".into(),
                    ));
                }
            }
        }
        Ok(net)
    }
}

/// One state drawn from a CPT row by inverse CDF (one uniform number).
pub(crate) fn draw_state<R: rand::Rng + ?Sized>(probs: &[f64], rng: &mut R) -> usize {
    let u: f64 = rng.random();
    let mut acc = 0.0;
    let mut state = probs.len() - 1;
    for (k, &p) in probs.iter().enumerate() {
        acc += p;
        if u < acc {
            state = k;
            break;
        }
    }
    // Rounding can leave `acc` just below 1: never pick a zero-probability state.
    while probs[state] == 0.0 && state > 0 {
        state -= 1;
    }
    state
}
