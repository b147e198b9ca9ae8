//! Directed acyclic graphs over variable indices (parent sets kept sorted), and
//! their Markov-equivalence classes: the CPDAG (essential graph) and the
//! structural Hamming distance between CPDAGs used to compare learned structures.

use serde::{Deserialize, Serialize};

use crate::dataset::{Variable, find_variable};
use crate::error::{Error, Result};

/// A DAG over nodes `0..n`; `parents(j)` is sorted ascending.
#[derive(Clone, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(try_from = "DagFile", into = "DagFile")]
pub struct Dag {
    parents: Vec<Vec<usize>>,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct DagFile {
    parents: Vec<Vec<usize>>,
}

impl TryFrom<DagFile> for Dag {
    type Error = Error;
    fn try_from(f: DagFile) -> Result<Self> {
        Dag::from_parents(f.parents)
    }
}

impl From<Dag> for DagFile {
    fn from(d: Dag) -> Self {
        DagFile { parents: d.parents }
    }
}

impl Dag {
    /// The graph with `n` nodes and no arcs.
    pub fn empty(n: usize) -> Self {
        Dag {
            parents: vec![Vec::new(); n],
        }
    }

    /// Builds a DAG from parent lists (`parents[j]` = parents of `j`, any order).
    pub fn from_parents(mut parents: Vec<Vec<usize>>) -> Result<Self> {
        let n = parents.len();
        for (j, ps) in parents.iter_mut().enumerate() {
            ps.sort_unstable();
            for w in ps.windows(2) {
                if w[0] == w[1] {
                    return Err(Error::InvalidDag(format!(
                        "node {j} lists parent {} twice",
                        w[0]
                    )));
                }
            }
            if let Some(&p) = ps.iter().find(|&&p| p >= n) {
                return Err(Error::InvalidDag(format!(
                    "node {j} has parent {p}, but there are only {n} nodes"
                )));
            }
            if ps.contains(&j) {
                return Err(Error::InvalidDag(format!("node {j} is its own parent")));
            }
        }
        let dag = Dag { parents };
        if dag.topological_order_checked().is_none() {
            return Err(Error::Cycle(
                "the parent lists contain a directed cycle".into(),
            ));
        }
        Ok(dag)
    }

    /// Builds a DAG with `n` nodes from arcs `(from, to)`.
    pub fn from_arcs(n: usize, arcs: &[(usize, usize)]) -> Result<Self> {
        let mut parents = vec![Vec::new(); n];
        for &(from, to) in arcs {
            if from >= n || to >= n {
                return Err(Error::InvalidDag(format!(
                    "arc {from} -> {to} names a node outside 0..{n}"
                )));
            }
            if !parents[to].contains(&from) {
                parents[to].push(from);
            }
        }
        Dag::from_parents(parents)
    }

    /// Builds a DAG over `variables` from arcs given by variable names.
    pub fn from_named_arcs<A: AsRef<str>, B: AsRef<str>>(
        variables: &[Variable],
        arcs: &[(A, B)],
    ) -> Result<Self> {
        let mut idx = Vec::with_capacity(arcs.len());
        for (a, b) in arcs {
            let ctx = format!(" in arc {} -> {}", a.as_ref(), b.as_ref());
            idx.push((
                find_variable(variables, a.as_ref(), &ctx)?,
                find_variable(variables, b.as_ref(), &ctx)?,
            ));
        }
        Dag::from_arcs(variables.len(), &idx).map_err(|e| match e {
            Error::Cycle(_) => Error::Cycle(format!(
                "the arcs {} contain a directed cycle",
                arcs.iter()
                    .map(|(a, b)| format!("{}->{}", a.as_ref(), b.as_ref()))
                    .collect::<Vec<_>>()
                    .join(", ")
            )),
            other => other,
        })
    }

    /// Number of nodes.
    pub fn n(&self) -> usize {
        self.parents.len()
    }

    /// Parents of `j`, ascending.
    pub fn parents(&self, j: usize) -> &[usize] {
        &self.parents[j]
    }

    /// All parent lists.
    pub fn parent_lists(&self) -> &[Vec<usize>] {
        &self.parents
    }

    /// Children of `i`, ascending.
    pub fn children(&self, i: usize) -> Vec<usize> {
        (0..self.n())
            .filter(|&j| self.parents[j].binary_search(&i).is_ok())
            .collect()
    }

    /// Whether the arc `from -> to` is present.
    pub fn has_arc(&self, from: usize, to: usize) -> bool {
        to < self.n() && self.parents[to].binary_search(&from).is_ok()
    }

    /// All arcs `(from, to)`, sorted.
    pub fn arcs(&self) -> Vec<(usize, usize)> {
        let mut arcs: Vec<(usize, usize)> = self
            .parents
            .iter()
            .enumerate()
            .flat_map(|(j, ps)| ps.iter().map(move |&i| (i, j)))
            .collect();
        arcs.sort_unstable();
        arcs
    }

    /// Number of arcs.
    pub fn n_arcs(&self) -> usize {
        self.parents.iter().map(Vec::len).sum()
    }

    /// Whether there is a directed path `from -> ... -> to` (a node reaches itself).
    pub fn has_path(&self, from: usize, to: usize) -> bool {
        if from == to {
            return true;
        }
        // Walk backwards from `to` through parents.
        let mut seen = vec![false; self.n()];
        let mut stack = vec![to];
        seen[to] = true;
        while let Some(v) = stack.pop() {
            for &p in &self.parents[v] {
                if p == from {
                    return true;
                }
                if !seen[p] {
                    seen[p] = true;
                    stack.push(p);
                }
            }
        }
        false
    }

    /// Adds `from -> to` (no-op if present); fails if it would create a cycle.
    pub fn add_arc(&mut self, from: usize, to: usize) -> Result<()> {
        let n = self.n();
        if from >= n || to >= n {
            return Err(Error::InvalidDag(format!(
                "arc {from} -> {to} names a node outside 0..{n}"
            )));
        }
        if from == to {
            return Err(Error::InvalidDag(format!("self-loop on node {from}")));
        }
        if self.has_arc(from, to) {
            return Ok(());
        }
        if self.has_path(to, from) {
            return Err(Error::Cycle(format!(
                "adding {from} -> {to} would close a cycle (there is a path {to} -> ... -> {from})"
            )));
        }
        let ps = &mut self.parents[to];
        let pos = ps.binary_search(&from).unwrap_err();
        ps.insert(pos, from);
        Ok(())
    }

    /// Removes `from -> to`; returns whether it was present.
    pub fn remove_arc(&mut self, from: usize, to: usize) -> bool {
        if to >= self.n() {
            return false;
        }
        match self.parents[to].binary_search(&from) {
            Ok(pos) => {
                self.parents[to].remove(pos);
                true
            }
            Err(_) => false,
        }
    }

    /// A topological order (parents before children; among ready nodes the
    /// smallest index first, so the order is canonical).
    pub fn topological_order(&self) -> Vec<usize> {
        self.topological_order_checked()
            .expect("a Dag is acyclic by construction")
    }

    fn topological_order_checked(&self) -> Option<Vec<usize>> {
        let n = self.n();
        let mut indegree: Vec<usize> = self.parents.iter().map(Vec::len).collect();
        let mut children = vec![Vec::new(); n];
        for (j, ps) in self.parents.iter().enumerate() {
            for &p in ps {
                children[p].push(j);
            }
        }
        let mut ready: std::collections::BinaryHeap<std::cmp::Reverse<usize>> = (0..n)
            .filter(|&j| indegree[j] == 0)
            .map(std::cmp::Reverse)
            .collect();
        let mut order = Vec::with_capacity(n);
        while let Some(std::cmp::Reverse(v)) = ready.pop() {
            order.push(v);
            for &c in &children[v] {
                indegree[c] -= 1;
                if indegree[c] == 0 {
                    ready.push(std::cmp::Reverse(c));
                }
            }
        }
        (order.len() == n).then_some(order)
    }

    /// Arcs as `(from, to)` variable names.
    pub fn to_named_arcs(&self, variables: &[Variable]) -> Vec<(String, String)> {
        self.arcs()
            .into_iter()
            .map(|(i, j)| (variables[i].name.clone(), variables[j].name.clone()))
            .collect()
    }

    /// Graphviz DOT text of the graph with the given node names.
    pub fn to_dot(&self, names: &[&str]) -> String {
        crate::dot::dag_to_dot(self, names, None)
    }

    /// The completed partially directed graph (essential graph) of this DAG's
    /// Markov-equivalence class.
    pub fn cpdag(&self) -> Cpdag {
        Cpdag::of(self)
    }

    /// Structural Hamming distance between the CPDAGs of `self` and `other`:
    /// the number of node pairs whose edge differs (missing, extra, or marked
    /// differently: undirected versus directed, or opposite directions).
    pub fn cpdag_shd(&self, other: &Dag) -> Result<usize> {
        if self.n() != other.n() {
            return Err(Error::InvalidDag(format!(
                "cannot compare graphs with {} and {} nodes",
                self.n(),
                other.n()
            )));
        }
        Ok(self.cpdag().shd(&other.cpdag()))
    }
}

/// The mark on the edge between an ordered pair of nodes `(a, b)` in a CPDAG.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EdgeMark {
    None,
    /// `a -> b`, compelled.
    Forward,
    /// `b -> a`, compelled.
    Backward,
    /// `a - b`, reversible within the equivalence class.
    Undirected,
}

/// A completed partially directed acyclic graph.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Cpdag {
    n: usize,
    /// `directed[a * n + b]`: a compelled arc `a -> b`.
    directed: Vec<bool>,
    /// `undirected[a * n + b]` (symmetric): a reversible edge.
    undirected: Vec<bool>,
}

impl Cpdag {
    fn of(dag: &Dag) -> Cpdag {
        let n = dag.n();
        let mut g = Cpdag {
            n,
            directed: vec![false; n * n],
            undirected: vec![false; n * n],
        };
        for (j, ps) in dag.parents.iter().enumerate() {
            for &i in ps {
                g.undirected[i * n + j] = true;
                g.undirected[j * n + i] = true;
            }
        }
        // Orient v-structures a -> c <- b with a, b non-adjacent.
        for (c, ps) in dag.parents.iter().enumerate() {
            for (x, &a) in ps.iter().enumerate() {
                for &b in &ps[x + 1..] {
                    if !g.adjacent(a, b) {
                        g.orient(a, c);
                        g.orient(b, c);
                    }
                }
            }
        }
        // Meek's rules 1-3 until nothing changes (they suffice for the pattern of a DAG).
        loop {
            let mut changed = false;
            for a in 0..n {
                for b in 0..n {
                    if !g.undirected[a * n + b] {
                        continue;
                    }
                    if g.meek_orients(a, b) {
                        g.orient(a, b);
                        changed = true;
                    }
                }
            }
            if !changed {
                break;
            }
        }
        g
    }

    fn adjacent(&self, a: usize, b: usize) -> bool {
        let n = self.n;
        self.directed[a * n + b] || self.directed[b * n + a] || self.undirected[a * n + b]
    }

    fn orient(&mut self, a: usize, b: usize) {
        let n = self.n;
        self.undirected[a * n + b] = false;
        self.undirected[b * n + a] = false;
        self.directed[a * n + b] = true;
    }

    /// Whether one of Meek's rules 1-3 orients the undirected edge `a - b` as `a -> b`.
    fn meek_orients(&self, a: usize, b: usize) -> bool {
        let n = self.n;
        let dir = |x: usize, y: usize| self.directed[x * n + y];
        let und = |x: usize, y: usize| self.undirected[x * n + y];
        // R1: c -> a - b, c and b non-adjacent.
        if (0..n).any(|c| dir(c, a) && !self.adjacent(c, b)) {
            return true;
        }
        // R2: a -> c -> b.
        if (0..n).any(|c| dir(a, c) && dir(c, b)) {
            return true;
        }
        // R3: a - c -> b, a - d -> b, c and d non-adjacent.
        let cs: Vec<usize> = (0..n).filter(|&c| und(a, c) && dir(c, b)).collect();
        for (x, &c) in cs.iter().enumerate() {
            for &d in &cs[x + 1..] {
                if !self.adjacent(c, d) {
                    return true;
                }
            }
        }
        false
    }

    /// Number of nodes.
    pub fn n(&self) -> usize {
        self.n
    }

    /// The mark between `a` and `b`.
    pub fn mark(&self, a: usize, b: usize) -> EdgeMark {
        let n = self.n;
        if self.directed[a * n + b] {
            EdgeMark::Forward
        } else if self.directed[b * n + a] {
            EdgeMark::Backward
        } else if self.undirected[a * n + b] {
            EdgeMark::Undirected
        } else {
            EdgeMark::None
        }
    }

    /// Compelled arcs `(from, to)`, sorted.
    pub fn directed_arcs(&self) -> Vec<(usize, usize)> {
        let n = self.n;
        (0..n * n)
            .filter(|&k| self.directed[k])
            .map(|k| (k / n, k % n))
            .collect()
    }

    /// Reversible edges `(a, b)` with `a < b`, sorted.
    pub fn undirected_edges(&self) -> Vec<(usize, usize)> {
        let n = self.n;
        (0..n * n)
            .filter(|&k| self.undirected[k] && k / n < k % n)
            .map(|k| (k / n, k % n))
            .collect()
    }

    /// Structural Hamming distance to another CPDAG over the same nodes.
    pub fn shd(&self, other: &Cpdag) -> usize {
        let n = self.n.min(other.n);
        let mut d = 0;
        for a in 0..n {
            for b in a + 1..n {
                if self.mark(a, b) != other.mark(a, b) {
                    d += 1;
                }
            }
        }
        d
    }
}
