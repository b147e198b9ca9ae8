//! Exact inference by the junction tree algorithm: moralize the DAG,
//! triangulate it by greedy elimination (min-fill or min-weight), keep the
//! maximal elimination cliques, join them by a maximum-weight spanning tree on
//! separator sizes, and pass Shafer-Shenoy messages. A compiled tree is reused
//! across queries: the messages of the evidence-free network are computed once,
//! so a query only recomputes the messages on the paths between the target's
//! clique and the cliques holding evidence. Messages are normalised as they go
//! and their log scales summed, so the probability of the evidence cannot
//! underflow; evidence of probability zero is an error, never NaN.

use serde::{Deserialize, Serialize};

use crate::dataset::{Variable, find_variable};
use crate::error::{Error, Result, join_names};
use crate::network::Network;

/// Elimination heuristic for triangulation (ties: smallest variable index).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Triangulation {
    /// Eliminate the variable whose neighbours need the fewest fill-in edges.
    #[default]
    MinFill,
    /// Eliminate the variable whose clique (it and its neighbours) has the
    /// smallest table.
    MinWeight,
}

/// Largest clique table the compiler accepts.
pub const MAX_CLIQUE_CELLS: usize = 1 << 26;

/// Hard evidence: observed states of some variables, by index.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Evidence {
    /// `(variable, state)` pairs, sorted by variable, each variable once.
    items: Vec<(usize, usize)>,
}

impl Evidence {
    /// No evidence.
    pub fn none() -> Self {
        Evidence::default()
    }

    /// Evidence from `(variable index, state index)` pairs. A variable given
    /// twice is an error; ranges are checked when a query uses it.
    pub fn from_indices(pairs: &[(usize, usize)]) -> Result<Self> {
        let mut e = Evidence::none();
        for &(v, s) in pairs {
            e.insert(v, s)?;
        }
        Ok(e)
    }

    /// Evidence from `(variable name, state name)` pairs.
    pub fn from_names<A: AsRef<str>, B: AsRef<str>>(
        variables: &[Variable],
        pairs: &[(A, B)],
    ) -> Result<Self> {
        let mut e = Evidence::none();
        for (name, state) in pairs {
            let v = find_variable(variables, name.as_ref(), " in evidence")?;
            let s = variables[v].require_state(state.as_ref(), " in evidence")?;
            e.insert(v, s).map_err(|_| {
                Error::InvalidConfig(format!(
                    "evidence: variable '{}' is given more than once",
                    name.as_ref()
                ))
            })?;
        }
        Ok(e)
    }

    /// Parses `VAR=state,VAR=state,...` (spaces around items allowed; an
    /// empty string is no evidence).
    pub fn parse(variables: &[Variable], text: &str) -> Result<Self> {
        let mut pairs = Vec::new();
        for item in text.split(',').map(str::trim).filter(|s| !s.is_empty()) {
            let Some((name, state)) = item.split_once('=') else {
                return Err(Error::InvalidConfig(format!(
                    "evidence item '{item}' is not of the form VARIABLE=state"
                )));
            };
            pairs.push((name.trim(), state.trim()));
        }
        Evidence::from_names(variables, &pairs)
    }

    /// Adds `variable = state`; fails if the variable already has evidence.
    pub fn insert(&mut self, variable: usize, state: usize) -> Result<()> {
        match self.items.binary_search_by_key(&variable, |&(v, _)| v) {
            Ok(_) => Err(Error::InvalidConfig(format!(
                "evidence: variable {variable} is given more than once"
            ))),
            Err(pos) => {
                self.items.insert(pos, (variable, state));
                Ok(())
            }
        }
    }

    /// The observed state of `variable`, if any.
    pub fn get(&self, variable: usize) -> Option<usize> {
        self.items
            .binary_search_by_key(&variable, |&(v, _)| v)
            .ok()
            .map(|k| self.items[k].1)
    }

    /// `(variable, state)` pairs, sorted by variable.
    pub fn items(&self) -> &[(usize, usize)] {
        &self.items
    }

    pub fn is_empty(&self) -> bool {
        self.items.is_empty()
    }

    pub fn len(&self) -> usize {
        self.items.len()
    }

    /// `A=a, B=b` with names.
    pub fn describe(&self, variables: &[Variable]) -> String {
        let parts: Vec<String> = self
            .items
            .iter()
            .map(|&(v, s)| match variables.get(v) {
                Some(var) => format!(
                    "{}={}",
                    var.name,
                    var.states.get(s).map_or("?", String::as_str)
                ),
                None => format!("#{v}={s}"),
            })
            .collect();
        join_names(&parts)
    }
}

/// A variable given by index or by name.
#[derive(Clone, Copy, Debug)]
pub enum VarRef<'a> {
    Index(usize),
    Name(&'a str),
}

impl From<usize> for VarRef<'_> {
    fn from(i: usize) -> Self {
        VarRef::Index(i)
    }
}

impl<'a> From<&'a str> for VarRef<'a> {
    fn from(s: &'a str) -> Self {
        VarRef::Name(s)
    }
}

impl<'a> From<&'a String> for VarRef<'a> {
    fn from(s: &'a String) -> Self {
        VarRef::Name(s)
    }
}

/// One clique: sorted variables, row-major table (last variable fastest).
#[derive(Clone, Debug)]
struct Clique {
    vars: Vec<usize>,
    cards: Vec<usize>,
    strides: Vec<usize>,
    /// Product of the CPTs assigned to this clique.
    base: Vec<f64>,
}

impl Clique {
    fn size(&self) -> usize {
        self.base.len()
    }

    fn position(&self, var: usize) -> Option<usize> {
        self.vars.binary_search(&var).ok()
    }

    /// Zeroes every entry where `vars[pos] != state`.
    fn restrict(&self, pot: &mut [f64], pos: usize, state: usize) {
        let stride = self.strides[pos];
        let card = self.cards[pos];
        let block = stride * card;
        for chunk in pot.chunks_exact_mut(block) {
            for s in 0..card {
                if s != state {
                    chunk[s * stride..(s + 1) * stride].fill(0.0);
                }
            }
        }
    }

    /// Sums `pot` onto the variable at `pos`.
    fn marginal(&self, pot: &[f64], pos: usize) -> Vec<f64> {
        let stride = self.strides[pos];
        let card = self.cards[pos];
        let mut out = vec![0.0; card];
        for chunk in pot.chunks_exact(stride * card) {
            for (s, o) in out.iter_mut().enumerate() {
                *o += chunk[s * stride..(s + 1) * stride].iter().sum::<f64>();
            }
        }
        out
    }
}

/// A tree edge with its separator and the entry maps of both ends.
#[derive(Clone, Debug)]
struct TreeEdge {
    ends: [usize; 2],
    sep_size: usize,
    /// `maps[k][x]`: separator entry of entry `x` of clique `ends[k]`.
    maps: [Vec<u32>; 2],
}

/// A normalised message; the true message is `values * exp(log_scale)`.
#[derive(Clone, Debug)]
struct Message {
    values: Vec<f64>,
    log_scale: f64,
}

/// The moral graph as an adjacency matrix: each family is made a clique.
fn moral_graph(net: &Network) -> Vec<Vec<bool>> {
    let n = net.variables().len();
    let mut adj = vec![vec![false; n]; n];
    for j in 0..n {
        let fam: Vec<usize> = net.cpt(j).parents().iter().copied().chain([j]).collect();
        connect_all(&mut adj, &fam);
    }
    adj
}

/// Joins every two distinct vertices of `vs`.
fn connect_all(adj: &mut [Vec<bool>], vs: &[usize]) {
    for &a in vs {
        for &b in vs {
            if a != b {
                adj[a][b] = true;
            }
        }
    }
}

/// Greedy elimination on the moral graph `adj`; each eliminated variable yields a clique
/// (sorted), in elimination order.
fn eliminate(
    mut adj: Vec<Vec<bool>>,
    cards: &[usize],
    heuristic: Triangulation,
) -> Vec<Vec<usize>> {
    let n = cards.len();
    let mut eliminated = vec![false; n];
    let mut elim_cliques: Vec<Vec<usize>> = Vec::with_capacity(n);
    for _ in 0..n {
        let mut best: Option<(usize, (u128, u128))> = None;
        for v in (0..n).filter(|&v| !eliminated[v]) {
            let key = elimination_key(&adj, &eliminated, cards, v, heuristic);
            if best.is_none_or(|(_, k)| key < k) {
                best = Some((v, key));
            }
        }
        let (v, _) = best.expect("a variable remains");
        let nbrs: Vec<usize> = (0..n).filter(|&u| !eliminated[u] && adj[v][u]).collect();
        connect_all(&mut adj, &nbrs);
        let mut clique = nbrs;
        clique.push(v);
        clique.sort_unstable();
        eliminated[v] = true;
        elim_cliques.push(clique);
    }
    elim_cliques
}

/// How good a choice `v` is to eliminate next (smaller is better): (fill-in edges, clique
/// weight) for min-fill, the other way round for min-weight.
fn elimination_key(
    adj: &[Vec<bool>],
    eliminated: &[bool],
    cards: &[usize],
    v: usize,
    heuristic: Triangulation,
) -> (u128, u128) {
    let n = cards.len();
    let nbrs: Vec<usize> = (0..n).filter(|&u| !eliminated[u] && adj[v][u]).collect();
    let mut fill = 0u128;
    for (x, &a) in nbrs.iter().enumerate() {
        for &b in &nbrs[x + 1..] {
            if !adj[a][b] {
                fill += 1;
            }
        }
    }
    let weight = nbrs
        .iter()
        .fold(cards[v] as u128, |w, &u| w.saturating_mul(cards[u] as u128));
    match heuristic {
        Triangulation::MinFill => (fill, weight),
        Triangulation::MinWeight => (weight, fill),
    }
}

/// The maximal cliques among the elimination cliques, in elimination order.
fn maximal_cliques(elim_cliques: &[Vec<usize>]) -> Vec<Vec<usize>> {
    let mut clique_vars: Vec<Vec<usize>> = Vec::new();
    for (k, c) in elim_cliques.iter().enumerate() {
        let contained = elim_cliques
            .iter()
            .enumerate()
            .any(|(m, d)| m != k && is_subset(c, d) && (c.len() < d.len() || m < k));
        if !contained {
            clique_vars.push(c.clone());
        }
    }
    clique_vars
}

/// A clique over `vars` with a table of ones, or an error when the table is too large.
fn new_clique(vars: Vec<usize>, cards: &[usize], variables: &[Variable]) -> Result<Clique> {
    let ccards: Vec<usize> = vars.iter().map(|&v| cards[v]).collect();
    let size = ccards
        .iter()
        .try_fold(1usize, |s, &c| {
            s.checked_mul(c).filter(|&s| s <= MAX_CLIQUE_CELLS)
        })
        .ok_or_else(|| {
            Error::TooLarge(format!(
                "a junction-tree clique over {} needs more than {MAX_CLIQUE_CELLS} table cells",
                join_names(
                    &vars
                        .iter()
                        .map(|&v| variables[v].name.as_str())
                        .collect::<Vec<_>>()
                )
            ))
        })?;
    let mut strides = vec![1; vars.len()];
    for k in (0..vars.len().saturating_sub(1)).rev() {
        strides[k] = strides[k + 1] * ccards[k + 1];
    }
    Ok(Clique {
        vars,
        cards: ccards,
        strides,
        base: vec![1.0; size],
    })
}

/// The root of `x` in a union-find forest, compressing the path.
fn find_root(comp: &mut [usize], x: usize) -> usize {
    let mut r = x;
    while comp[r] != r {
        r = comp[r];
    }
    let mut y = x;
    while comp[y] != r {
        let next = comp[y];
        comp[y] = r;
        y = next;
    }
    r
}

/// Maximum-weight spanning tree on separator sizes (Kruskal; ties by index): the tree
/// edges and, per clique, its `(neighbour, edge)` pairs.
fn spanning_tree(cliques: &[Clique], cards: &[usize]) -> (Vec<TreeEdge>, Vec<Vec<(usize, usize)>>) {
    let k = cliques.len();
    let mut candidates: Vec<(usize, usize, usize)> = Vec::new();
    for a in 0..k {
        for b in a + 1..k {
            let w = intersection(&cliques[a].vars, &cliques[b].vars).len();
            candidates.push((w, a, b));
        }
    }
    candidates.sort_by(|x, y| y.0.cmp(&x.0).then(x.1.cmp(&y.1)).then(x.2.cmp(&y.2)));
    let mut comp: Vec<usize> = (0..k).collect();
    let mut edges = Vec::with_capacity(k.saturating_sub(1));
    let mut adjacency = vec![Vec::new(); k];
    for (_, a, b) in candidates {
        let (ra, rb) = (find_root(&mut comp, a), find_root(&mut comp, b));
        if ra == rb {
            continue;
        }
        comp[ra] = rb;
        let sep = intersection(&cliques[a].vars, &cliques[b].vars);
        let sep_cards: Vec<usize> = sep.iter().map(|&v| cards[v]).collect();
        let sep_size = sep_cards.iter().product::<usize>();
        let maps = [
            entry_map(&cliques[a], &sep, &sep_cards),
            entry_map(&cliques[b], &sep, &sep_cards),
        ];
        let e = edges.len();
        edges.push(TreeEdge {
            ends: [a, b],
            sep_size,
            maps,
        });
        adjacency[a].push((b, e));
        adjacency[b].push((a, e));
    }
    (edges, adjacency)
}

/// A compiled junction tree for one network.
#[derive(Clone, Debug)]
pub struct JunctionTree {
    variables: Vec<Variable>,
    cliques: Vec<Clique>,
    edges: Vec<TreeEdge>,
    /// Per clique: `(neighbour, edge)`.
    adjacency: Vec<Vec<(usize, usize)>>,
    /// Per variable: the smallest clique containing it.
    home: Vec<usize>,
    /// Evidence-free messages, index `2 * edge + k` for the message sent by `ends[k]`.
    prior_messages: Vec<Message>,
}

impl JunctionTree {
    /// Compiles with the min-fill heuristic.
    pub fn compile(net: &Network) -> Result<Self> {
        Self::compile_with(net, Triangulation::MinFill)
    }

    /// Compiles with the given triangulation heuristic.
    pub fn compile_with(net: &Network, heuristic: Triangulation) -> Result<Self> {
        let variables = net.variables().to_vec();
        let cards: Vec<usize> = variables.iter().map(Variable::cardinality).collect();
        let elim_cliques = eliminate(moral_graph(net), &cards, heuristic);
        let mut cliques = maximal_cliques(&elim_cliques)
            .into_iter()
            .map(|vars| new_clique(vars, &cards, &variables))
            .collect::<Result<Vec<_>>>()?;
        // Assign each CPT to the smallest clique holding its family.
        for j in 0..variables.len() {
            let mut fam: Vec<usize> = net.cpt(j).parents().iter().copied().chain([j]).collect();
            fam.sort_unstable();
            let target = (0..cliques.len())
                .filter(|&c| is_subset(&fam, &cliques[c].vars))
                .min_by_key(|&c| (cliques[c].size(), c))
                .expect("triangulation keeps every family inside a clique");
            multiply_cpt(&mut cliques[target], net, j);
        }
        let home: Vec<usize> = (0..variables.len())
            .map(|v| {
                (0..cliques.len())
                    .filter(|&c| cliques[c].position(v).is_some())
                    .min_by_key(|&c| (cliques[c].size(), c))
                    .expect("every variable is in a clique")
            })
            .collect();
        let (edges, adjacency) = spanning_tree(&cliques, &cards);
        let mut tree = JunctionTree {
            variables,
            cliques,
            edges,
            adjacency,
            home,
            prior_messages: Vec::new(),
        };
        tree.prior_messages = tree.all_messages(&Evidence::none()).map_err(|_| {
            Error::InvalidNetwork("the network gives probability zero to everything".into())
        })?;
        Ok(tree)
    }

    /// The network's variables.
    pub fn variables(&self) -> &[Variable] {
        &self.variables
    }

    /// Variables of each clique (sorted).
    pub fn cliques(&self) -> Vec<Vec<usize>> {
        self.cliques.iter().map(|c| c.vars.clone()).collect()
    }

    /// Tree edges as clique index pairs.
    pub fn tree_edges(&self) -> Vec<(usize, usize)> {
        self.edges.iter().map(|e| (e.ends[0], e.ends[1])).collect()
    }

    /// Total number of clique table cells.
    pub fn total_cells(&self) -> usize {
        self.cliques.iter().map(Clique::size).sum()
    }

    fn resolve(&self, var: VarRef<'_>) -> Result<usize> {
        match var {
            VarRef::Index(i) if i < self.variables.len() => Ok(i),
            VarRef::Index(i) => Err(Error::IndexOutOfRange {
                what: "variable",
                index: i,
                len: self.variables.len(),
            }),
            VarRef::Name(name) => find_variable(&self.variables, name, ""),
        }
    }

    fn check_evidence(&self, evidence: &Evidence) -> Result<()> {
        for &(v, s) in evidence.items() {
            if v >= self.variables.len() {
                return Err(Error::IndexOutOfRange {
                    what: "evidence variable",
                    index: v,
                    len: self.variables.len(),
                });
            }
            if s >= self.variables[v].cardinality() {
                return Err(Error::IndexOutOfRange {
                    what: "evidence state",
                    index: s,
                    len: self.variables[v].cardinality(),
                });
            }
        }
        Ok(())
    }

    fn impossible(&self, evidence: &Evidence) -> Error {
        Error::ImpossibleEvidence {
            evidence: evidence.describe(&self.variables),
        }
    }

    /// Posterior marginal `P(var | evidence)`.
    pub fn posterior<'a>(
        &self,
        evidence: &Evidence,
        var: impl Into<VarRef<'a>>,
    ) -> Result<Vec<f64>> {
        let v = self.resolve(var.into())?;
        self.check_evidence(evidence)?;
        let root = self.home[v];
        let (pot, _) = self.collect(root, evidence)?;
        let c = &self.cliques[root];
        let mut m = c.marginal(&pot, c.position(v).expect("home holds the variable"));
        normalise(&mut m).ok_or_else(|| self.impossible(evidence))?;
        Ok(m)
    }

    /// Natural log of the probability of the evidence (0 for no evidence).
    /// Zero-probability evidence is an error.
    pub fn log_evidence(&self, evidence: &Evidence) -> Result<f64> {
        self.check_evidence(evidence)?;
        let Some(&(v, _)) = evidence.items().first() else {
            return Ok(0.0);
        };
        let (pot, log_scale) = self.collect(self.home[v], evidence)?;
        let z: f64 = pot.iter().sum();
        if z > 0.0 {
            Ok(libm::log(z) + log_scale)
        } else {
            Err(self.impossible(evidence))
        }
    }

    /// Probability of the evidence (0 when it is impossible).
    pub fn evidence_probability(&self, evidence: &Evidence) -> Result<f64> {
        match self.log_evidence(evidence) {
            Ok(l) => Ok(libm::exp(l)),
            Err(Error::ImpossibleEvidence { .. }) => Ok(0.0),
            Err(e) => Err(e),
        }
    }

    /// Posterior marginals of all variables (one full two-pass propagation).
    pub fn posteriors(&self, evidence: &Evidence) -> Result<Vec<Vec<f64>>> {
        self.check_evidence(evidence)?;
        let messages = self.all_messages(evidence)?;
        let mut beliefs: Vec<Option<Vec<f64>>> = vec![None; self.cliques.len()];
        let mut out = Vec::with_capacity(self.variables.len());
        for v in 0..self.variables.len() {
            let c = self.home[v];
            if beliefs[c].is_none() {
                let mut pot = self.evidence_potential(c, evidence);
                for &(_, e) in &self.adjacency[c] {
                    let k = self.sender_index(e, c);
                    self.absorb(&mut pot, c, e, &messages[2 * e + k].values);
                }
                beliefs[c] = Some(pot);
            }
            let clique = &self.cliques[c];
            let pot = beliefs[c].as_ref().expect("just computed");
            let mut m = clique.marginal(pot, clique.position(v).expect("home holds the variable"));
            normalise(&mut m).ok_or_else(|| self.impossible(evidence))?;
            out.push(m);
        }
        Ok(out)
    }

    /// Joint posterior of a few variables, row-major over `vars` in the given
    /// order (last fastest). Variables sharing a clique are read from it; others
    /// by the chain rule with one propagation per configuration of the earlier
    /// variables, so keep the set small.
    pub fn joint<'a, V: Into<VarRef<'a>> + Copy>(
        &self,
        evidence: &Evidence,
        vars: &[V],
    ) -> Result<Vec<f64>> {
        self.check_evidence(evidence)?;
        let idx: Vec<usize> = vars
            .iter()
            .map(|&v| self.resolve(v.into()))
            .collect::<Result<_>>()?;
        for (k, v) in idx.iter().enumerate() {
            if idx[..k].contains(v) {
                return Err(Error::InvalidConfig(format!(
                    "joint: variable '{}' is listed twice",
                    self.variables[*v].name
                )));
            }
        }
        // Make sure the evidence itself is possible (also for an empty query).
        if !evidence.is_empty() {
            self.log_evidence(evidence)?;
        }
        let mut out = self.joint_rec(evidence, &idx)?;
        normalise(&mut out).ok_or_else(|| self.impossible(evidence))?;
        Ok(out)
    }

    fn joint_rec(&self, evidence: &Evidence, vars: &[usize]) -> Result<Vec<f64>> {
        if vars.is_empty() {
            return Ok(vec![1.0]);
        }
        let mut sorted = vars.to_vec();
        sorted.sort_unstable();
        if let Some(root) = (0..self.cliques.len())
            .filter(|&c| is_subset(&sorted, &self.cliques[c].vars))
            .min_by_key(|&c| (self.cliques[c].size(), c))
        {
            let (pot, _) = self.collect(root, evidence)?;
            let clique = &self.cliques[root];
            let positions: Vec<usize> = vars
                .iter()
                .map(|&v| clique.position(v).expect("clique holds the variables"))
                .collect();
            let out_cards: Vec<usize> = vars
                .iter()
                .map(|&v| self.variables[v].cardinality())
                .collect();
            let mut out = vec![0.0; out_cards.iter().product()];
            for (x, &p) in pot.iter().enumerate() {
                let mut o = 0;
                for (k, &pos) in positions.iter().enumerate() {
                    o = o * out_cards[k] + (x / clique.strides[pos]) % clique.cards[pos];
                }
                out[o] += p;
            }
            normalise(&mut out).ok_or_else(|| self.impossible(evidence))?;
            return Ok(out);
        }
        // Chain rule: P(v0, rest | e) = P(v0 | e) P(rest | e, v0).
        let v0 = vars[0];
        let first = match evidence.get(v0) {
            Some(s) => {
                let mut d = vec![0.0; self.variables[v0].cardinality()];
                d[s] = 1.0;
                d
            }
            None => self.posterior(evidence, v0)?,
        };
        let rest_size: usize = vars[1..]
            .iter()
            .map(|&v| self.variables[v].cardinality())
            .product();
        let mut out = Vec::with_capacity(first.len() * rest_size);
        for (s, &p) in first.iter().enumerate() {
            if p == 0.0 {
                out.extend(std::iter::repeat_n(0.0, rest_size));
                continue;
            }
            let mut e = evidence.clone();
            if evidence.get(v0).is_none() {
                e.insert(v0, s)?;
            }
            let rest = self.joint_rec(&e, &vars[1..])?;
            out.extend(rest.iter().map(|&r| p * r));
        }
        Ok(out)
    }

    /// Base potential of clique `c` with the evidence homed there applied.
    fn evidence_potential(&self, c: usize, evidence: &Evidence) -> Vec<f64> {
        let clique = &self.cliques[c];
        let mut pot = clique.base.clone();
        for &(v, s) in evidence.items() {
            if self.home[v] == c {
                clique.restrict(&mut pot, clique.position(v).expect("home holds it"), s);
            }
        }
        pot
    }

    /// Which end of edge `e` is clique `c` (0 or 1).
    fn end_index(&self, e: usize, c: usize) -> usize {
        if self.edges[e].ends[0] == c { 0 } else { 1 }
    }

    /// Index (0 or 1) of the sender of the message on edge `e` that arrives at `c`.
    fn sender_index(&self, e: usize, c: usize) -> usize {
        1 - self.end_index(e, c)
    }

    /// `pot *= message` through edge `e` at clique `c`.
    fn absorb(&self, pot: &mut [f64], c: usize, e: usize, message: &[f64]) {
        let map = &self.edges[e].maps[self.end_index(e, c)];
        for (p, &m) in pot.iter_mut().zip(map) {
            *p *= message[m as usize];
        }
    }

    /// The message clique `c` sends over `e`, from its potential (which already
    /// holds evidence and all other incoming messages) and their summed scales.
    fn send(&self, pot: &[f64], c: usize, e: usize, in_scale: f64) -> Option<Message> {
        let edge = &self.edges[e];
        let map = &edge.maps[self.end_index(e, c)];
        let mut values = vec![0.0; edge.sep_size];
        for (&p, &m) in pot.iter().zip(map) {
            values[m as usize] += p;
        }
        let z = normalise(&mut values)?;
        Some(Message {
            values,
            log_scale: libm::log(z) + in_scale,
        })
    }

    /// Collects evidence towards `root`: returns the root's potential times all
    /// incoming messages (normalised) and the summed log scale of those messages.
    /// Subtrees without evidence use the precomputed evidence-free messages.
    fn collect(&self, root: usize, evidence: &Evidence) -> Result<(Vec<f64>, f64)> {
        let k = self.cliques.len();
        let mut has_evidence = vec![false; k];
        for &(v, _) in evidence.items() {
            has_evidence[self.home[v]] = true;
        }
        // Pre-order from the root, with the edge to each clique's parent.
        let mut order: Vec<(usize, usize)> = Vec::with_capacity(k);
        order.push((root, usize::MAX));
        let mut head = 0;
        while head < order.len() {
            let (c, pe) = order[head];
            head += 1;
            for &(nb, e) in &self.adjacency[c] {
                if e != pe {
                    order.push((nb, e));
                }
            }
        }
        for &(c, pe) in order.iter().rev() {
            if has_evidence[c] && pe != usize::MAX {
                let parent = self.edges[pe].ends[1 - self.end_index(pe, c)];
                has_evidence[parent] = true;
            }
        }
        let mut sent: Vec<Option<Message>> = vec![None; k];
        for &(c, pe) in order.iter().rev() {
            if c != root && !has_evidence[c] {
                continue;
            }
            let mut pot = self.evidence_potential(c, evidence);
            let mut scale = 0.0;
            for &(nb, e) in &self.adjacency[c] {
                if e == pe {
                    continue;
                }
                let msg = match &sent[nb] {
                    Some(m) => m,
                    None => &self.prior_messages[2 * e + self.sender_index(e, c)],
                };
                self.absorb(&mut pot, c, e, &msg.values);
                scale += msg.log_scale;
            }
            if c == root {
                return Ok((pot, scale));
            }
            sent[c] = Some(
                self.send(&pot, c, pe, scale)
                    .ok_or_else(|| self.impossible(evidence))?,
            );
        }
        unreachable!("the root is visited last")
    }

    /// All messages in both directions over every edge (two passes from clique 0).
    fn all_messages(&self, evidence: &Evidence) -> Result<Vec<Message>> {
        let k = self.cliques.len();
        let mut messages: Vec<Option<Message>> = vec![None; 2 * self.edges.len()];
        if k == 0 {
            return Ok(Vec::new());
        }
        let mut order: Vec<(usize, usize)> = vec![(0, usize::MAX)];
        let mut head = 0;
        while head < order.len() {
            let (c, pe) = order[head];
            head += 1;
            for &(nb, e) in &self.adjacency[c] {
                if e != pe {
                    order.push((nb, e));
                }
            }
        }
        // Sends c's message over `out` using every other incoming message.
        let compute = |messages: &[Option<Message>], c: usize, out: usize| -> Result<Message> {
            let mut pot = self.evidence_potential(c, evidence);
            let mut scale = 0.0;
            for &(_, e) in &self.adjacency[c] {
                if e == out {
                    continue;
                }
                let m = messages[2 * e + self.sender_index(e, c)]
                    .as_ref()
                    .expect("incoming message computed earlier");
                self.absorb(&mut pot, c, e, &m.values);
                scale += m.log_scale;
            }
            self.send(&pot, c, out, scale)
                .ok_or_else(|| self.impossible(evidence))
        };
        for &(c, pe) in order.iter().rev() {
            if pe != usize::MAX {
                let m = compute(&messages, c, pe)?;
                messages[2 * pe + self.end_index(pe, c)] = Some(m);
            }
        }
        for &(c, pe) in &order {
            for &(_, e) in &self.adjacency[c] {
                if e != pe {
                    let m = compute(&messages, c, e)?;
                    messages[2 * e + self.end_index(e, c)] = Some(m);
                }
            }
        }
        Ok(messages
            .into_iter()
            .map(|m| m.expect("every message computed"))
            .collect())
    }
}

/// Divides by the sum; returns the sum, or `None` if it is not positive.
fn normalise(values: &mut [f64]) -> Option<f64> {
    let z: f64 = values.iter().sum();
    if z > 0.0 && z.is_finite() {
        values.iter_mut().for_each(|v| *v /= z);
        Some(z)
    } else {
        None
    }
}

fn is_subset(small: &[usize], big: &[usize]) -> bool {
    small.iter().all(|v| big.binary_search(v).is_ok())
}

fn intersection(a: &[usize], b: &[usize]) -> Vec<usize> {
    a.iter()
        .copied()
        .filter(|v| b.binary_search(v).is_ok())
        .collect()
}

/// For each entry of `clique`: the index of its restriction to `sep` (row-major).
fn entry_map(clique: &Clique, sep: &[usize], sep_cards: &[usize]) -> Vec<u32> {
    let positions: Vec<usize> = sep
        .iter()
        .map(|&v| clique.position(v).expect("separator inside clique"))
        .collect();
    (0..clique.size())
        .map(|x| {
            let mut s = 0;
            for (k, &pos) in positions.iter().enumerate() {
                s = s * sep_cards[k] + (x / clique.strides[pos]) % clique.cards[pos];
            }
            s as u32
        })
        .collect()
}

/// Multiplies the CPT of `j` into the clique's base potential.
fn multiply_cpt(clique: &mut Clique, net: &Network, j: usize) {
    let cpt = net.cpt(j);
    let vars = net.variables();
    let r = vars[j].cardinality();
    // Position in the clique of each CPT parent, and of the child.
    let parent_pos: Vec<usize> = cpt
        .parents()
        .iter()
        .map(|&p| clique.position(p).expect("family inside clique"))
        .collect();
    let child_pos = clique.position(j).expect("family inside clique");
    for x in 0..clique.size() {
        let mut cfg = 0;
        for (k, &pos) in parent_pos.iter().enumerate() {
            let p = cpt.parents()[k];
            cfg = cfg * vars[p].cardinality() + (x / clique.strides[pos]) % clique.cards[pos];
        }
        let s = (x / clique.strides[child_pos]) % clique.cards[child_pos];
        clique.base[x] *= cpt.values()[cfg * r + s];
    }
}
