//! Exact inference per query on the relevant part of the network only, as the
//! lazy engines do (Madsen & Jensen's lazy propagation; Shachter's Bayes-ball):
//!
//! 1. **Barren nodes** go: only the ancestors of the target and of the evidence
//!    can change `P(target, evidence)`, so every other CPT sums to one and is
//!    dropped.
//! 2. **d-separation**: in the moral graph of that ancestral set, with the
//!    evidence variables instantiated (removed), the CPTs split into connected
//!    components. Only the target's component shapes its posterior; the others
//!    contribute a constant factor to `P(evidence)` and are summed on their own,
//!    and a component that holds no evidence CPT sums to exactly one and is
//!    skipped.
//! 3. **Variable elimination** on each component with the CPTs kept factored
//!    (evidence applied to each CPT first). The order is chosen per component by
//!    greedy min-fill and greedy min-weight, keeping the one whose intermediate
//!    tables are smaller in total. Before any table is allocated the largest
//!    one is checked against [`MAX_FACTOR_CELLS`]; a query that would need more
//!    is refused naming the factor's variables and its size.
//!
//! Sums run in a fixed order (elimination order, then row-major), so answers
//! are deterministic. A factor whose largest entry falls below `2^-600` is
//! rescaled and the scale carried in logs, so `log P(evidence)` cannot
//! underflow.

use crate::error::{Error, Result, join_names};
use crate::jtree::Evidence;
use crate::network::Network;

/// Largest intermediate table (cells of `f64`, 512 MiB) a query may allocate.
pub const MAX_FACTOR_CELLS: usize = 1 << 26;

/// What one query needs: the variables kept after pruning, split in components.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Relevance {
    /// Ancestors of the target and the evidence (the non-barren variables), sorted.
    pub ancestral: Vec<usize>,
    /// The CPTs (by child variable) in the target's component, sorted; these
    /// alone determine the target's posterior.
    pub requisite: Vec<usize>,
    /// CPTs of the other components that hold evidence (needed for
    /// `P(evidence)` only), one sorted list per component.
    pub evidence_only: Vec<Vec<usize>>,
}

/// One query's answer.
#[derive(Clone, Debug, PartialEq)]
pub struct Answer {
    /// `P(target | evidence)`.
    pub posterior: Vec<f64>,
    /// Natural log of `P(evidence)`; 0 without evidence.
    pub log_evidence: f64,
}

/// Per-query pruned variable elimination on a network (borrowed; nothing is
/// compiled, so building one is free).
#[derive(Clone, Debug)]
pub struct PrunedInference<'a> {
    net: &'a Network,
    cards: Vec<usize>,
}

/// A table over `vars` (row-major in that order, last fastest).
#[derive(Clone, Debug)]
struct Factor {
    vars: Vec<usize>,
    values: Vec<f64>,
}

/// Log2 of the rescaling threshold.
const TINY_LOG2: i32 = -600;

impl<'a> PrunedInference<'a> {
    pub fn new(net: &'a Network) -> Self {
        let cards = net.variables().iter().map(|v| v.cardinality()).collect();
        PrunedInference { net, cards }
    }

    pub fn network(&self) -> &Network {
        self.net
    }

    fn check(&self, target: usize, evidence: &Evidence) -> Result<()> {
        let n = self.cards.len();
        if target >= n {
            return Err(Error::IndexOutOfRange {
                what: "target variable",
                index: target,
                len: n,
            });
        }
        for &(v, s) in evidence.items() {
            if v >= n {
                return Err(Error::IndexOutOfRange {
                    what: "evidence variable",
                    index: v,
                    len: n,
                });
            }
            if s >= self.cards[v] {
                return Err(Error::IndexOutOfRange {
                    what: "evidence state",
                    index: s,
                    len: self.cards[v],
                });
            }
        }
        Ok(())
    }

    fn impossible(&self, evidence: &Evidence) -> Error {
        Error::ImpossibleEvidence {
            evidence: evidence.describe(self.net.variables()),
        }
    }

    /// The pruning of one query (see the module documentation).
    pub fn relevance(&self, target: usize, evidence: &Evidence) -> Result<Relevance> {
        self.check(target, evidence)?;
        let n = self.cards.len();
        // Ancestral set of target ∪ evidence.
        let mut in_anc = vec![false; n];
        let mut stack: Vec<usize> = evidence.items().iter().map(|&(v, _)| v).collect();
        stack.push(target);
        while let Some(v) = stack.pop() {
            if in_anc[v] {
                continue;
            }
            in_anc[v] = true;
            stack.extend(
                self.net
                    .cpt(v)
                    .parents()
                    .iter()
                    .copied()
                    .filter(|&p| !in_anc[p]),
            );
        }
        let ancestral: Vec<usize> = (0..n).filter(|&v| in_anc[v]).collect();
        // Components: union-find over the free (non-evidence) variables of each CPT.
        let mut parent: Vec<usize> = (0..n).collect();
        fn find(p: &mut [usize], x: usize) -> usize {
            let mut r = x;
            while p[r] != r {
                r = p[r];
            }
            let mut y = x;
            while p[y] != r {
                let next = p[y];
                p[y] = r;
                y = next;
            }
            r
        }
        let free = |v: usize| evidence.get(v).is_none();
        for &c in &ancestral {
            let mut first: Option<usize> = None;
            for v in self.family(c).filter(|&v| free(v)) {
                match first {
                    None => first = Some(v),
                    Some(f) => {
                        let (a, b) = (find(&mut parent, f), find(&mut parent, v));
                        if a != b {
                            parent[a.max(b)] = a.min(b);
                        }
                    }
                }
            }
        }
        // Group CPTs by the component of their free variables; CPTs with no free
        // variable are constants (kept with the target's component when it is
        // observed, or as their own group).
        let target_root = if free(target) {
            Some(find(&mut parent, target))
        } else {
            None
        };
        let mut requisite = Vec::new();
        let mut groups: Vec<(usize, Vec<usize>, bool)> = Vec::new(); // (root, cpts, has evidence)
        let mut constants = Vec::new();
        for &c in &ancestral {
            let root = self
                .family(c)
                .find(|&v| free(v))
                .map(|v| find(&mut parent, v));
            match root {
                None => constants.push(c),
                Some(r) if Some(r) == target_root => requisite.push(c),
                Some(r) => {
                    let has_ev = !free(c) || self.net.cpt(c).parents().iter().any(|&p| !free(p));
                    match groups.iter_mut().find(|g| g.0 == r) {
                        Some(g) => {
                            g.1.push(c);
                            g.2 |= has_ev;
                        }
                        None => groups.push((r, vec![c], has_ev)),
                    }
                }
            }
        }
        let mut evidence_only: Vec<Vec<usize>> =
            groups.into_iter().filter(|g| g.2).map(|g| g.1).collect();
        if !constants.is_empty() {
            if target_root.is_none() {
                requisite.extend(constants);
                requisite.sort_unstable();
            } else {
                evidence_only.push(constants);
            }
        }
        Ok(Relevance {
            ancestral,
            requisite,
            evidence_only,
        })
    }

    fn family(&self, c: usize) -> impl Iterator<Item = usize> + '_ {
        self.net.cpt(c).parents().iter().copied().chain([c])
    }

    /// `P(target | evidence)` and `log P(evidence)`.
    pub fn query(&self, target: usize, evidence: &Evidence) -> Result<Answer> {
        let rel = self.relevance(target, evidence)?;
        let mut log_evidence = 0.0;
        for group in &rel.evidence_only {
            let (table, scale) = self.eliminate(group, None, evidence, target)?;
            let z = table[0];
            if !(z > 0.0 && z.is_finite()) {
                return Err(self.impossible(evidence));
            }
            log_evidence += libm::log(z) + scale;
        }
        let keep = evidence.get(target).is_none().then_some(target);
        let (mut table, scale) = self.eliminate(&rel.requisite, keep, evidence, target)?;
        let z: f64 = table.iter().sum();
        if !(z > 0.0 && z.is_finite()) {
            return Err(self.impossible(evidence));
        }
        log_evidence += libm::log(z) + scale;
        let posterior = match evidence.get(target) {
            Some(s) => {
                let mut p = vec![0.0; self.cards[target]];
                p[s] = 1.0;
                p
            }
            None => {
                table.iter_mut().for_each(|p| *p /= z);
                table
            }
        };
        if evidence.is_empty() {
            log_evidence = 0.0;
        }
        Ok(Answer {
            posterior,
            log_evidence,
        })
    }

    /// The CPT of `c` with the evidence applied, over its free variables (in
    /// table order).
    fn restricted(&self, c: usize, evidence: &Evidence) -> Factor {
        let cpt = self.net.cpt(c);
        let fam: Vec<usize> = self.family(c).collect();
        let mut strides = vec![1usize; fam.len()];
        for k in (0..fam.len().saturating_sub(1)).rev() {
            strides[k] = strides[k + 1] * self.cards[fam[k + 1]];
        }
        let mut offset = 0;
        let mut vars = Vec::new();
        let mut fstrides = Vec::new();
        for (k, &v) in fam.iter().enumerate() {
            match evidence.get(v) {
                Some(s) => offset += s * strides[k],
                None => {
                    vars.push(v);
                    fstrides.push(strides[k]);
                }
            }
        }
        if vars.len() == fam.len() {
            return Factor {
                vars,
                values: cpt.values().to_vec(),
            };
        }
        let fcards: Vec<usize> = vars.iter().map(|&v| self.cards[v]).collect();
        let size: usize = fcards.iter().product();
        let mut values = Vec::with_capacity(size);
        let mut counter = vec![0usize; vars.len()];
        let mut idx = offset;
        let src = cpt.values();
        for _ in 0..size {
            values.push(src[idx]);
            for k in (0..vars.len()).rev() {
                counter[k] += 1;
                idx += fstrides[k];
                if counter[k] < fcards[k] {
                    break;
                }
                idx -= fstrides[k] * fcards[k];
                counter[k] = 0;
            }
        }
        Factor { vars, values }
    }

    /// Eliminates every free variable of the CPTs `cpts` except `keep`; returns
    /// the table over `keep` (or a single cell) and its log scale.
    fn eliminate(
        &self,
        cpts: &[usize],
        keep: Option<usize>,
        evidence: &Evidence,
        target: usize,
    ) -> Result<(Vec<f64>, f64)> {
        let factors: Vec<Factor> = cpts.iter().map(|&c| self.restricted(c, evidence)).collect();
        // Local indices of the free variables.
        let mut vars: Vec<usize> = factors
            .iter()
            .flat_map(|f| f.vars.iter().copied())
            .collect();
        vars.sort_unstable();
        vars.dedup();
        let order = self.order(&vars, &factors, keep, evidence, target)?;
        let n = self.cards.len();
        let mut pos = vec![usize::MAX; n];
        for (k, &v) in order.iter().enumerate() {
            pos[v] = k;
        }
        let bucket_of = |f: &Factor| f.vars.iter().map(|&v| pos[v]).min().unwrap_or(usize::MAX);
        let mut buckets: Vec<Vec<Factor>> = vec![Vec::new(); order.len()];
        let mut rest: Vec<Factor> = Vec::new();
        for f in factors {
            match bucket_of(&f) {
                usize::MAX => rest.push(f),
                b => buckets[b].push(f),
            }
        }
        let mut log_scale = 0.0;
        for k in 0..order.len() {
            let fs = std::mem::take(&mut buckets[k]);
            let mut out = sum_out(&fs, order[k], &self.cards);
            log_scale += rescale(&mut out.values);
            match bucket_of(&out) {
                usize::MAX => rest.push(out),
                b => buckets[b].push(out),
            }
        }
        let size = keep.map_or(1, |t| self.cards[t]);
        let mut table = vec![1.0; size];
        for f in &rest {
            if f.vars.is_empty() {
                table.iter_mut().for_each(|t| *t *= f.values[0]);
            } else {
                for (t, v) in table.iter_mut().zip(&f.values) {
                    *t *= v;
                }
            }
        }
        log_scale += rescale(&mut table);
        Ok((table, log_scale))
    }

    /// Elimination order for `vars` minus `keep`: greedy min-fill and greedy
    /// min-weight, the one with the smaller total of intermediate table sizes.
    fn order(
        &self,
        vars: &[usize],
        factors: &[Factor],
        keep: Option<usize>,
        evidence: &Evidence,
        target: usize,
    ) -> Result<Vec<usize>> {
        let m = vars.len();
        let local = |v: usize| vars.binary_search(&v).expect("variable of the component");
        let words = m.div_ceil(64).max(1);
        let mut adj = vec![0u64; m * words];
        for f in factors {
            for &a in &f.vars {
                let la = local(a);
                for &b in &f.vars {
                    let lb = local(b);
                    if la != lb {
                        adj[la * words + lb / 64] |= 1 << (lb % 64);
                    }
                }
            }
        }
        let logc: Vec<f64> = vars.iter().map(|&v| (self.cards[v] as f64).ln()).collect();
        let kept = keep.map(local);
        let mut best: Option<(f64, f64, Vec<usize>, Vec<usize>)> = None;
        for heuristic in [Heuristic::MinFill, Heuristic::MinWeight] {
            let (order, total, max_log, max_clique) =
                greedy(&adj, words, m, &logc, kept, heuristic);
            let better = match &best {
                None => true,
                Some((t, ml, _, _)) => {
                    let fits = max_log <= (MAX_FACTOR_CELLS as f64).ln() + 1e-9;
                    let best_fits = *ml <= (MAX_FACTOR_CELLS as f64).ln() + 1e-9;
                    (fits && !best_fits) || (fits == best_fits && total < *t)
                }
            };
            if better {
                best = Some((total, max_log, order, max_clique));
            }
        }
        let (_, max_log, order, max_clique) = best.expect("two heuristics ran");
        if max_log > (MAX_FACTOR_CELLS as f64).ln() + 1e-9 {
            let names = self.net.variables();
            let clique: Vec<&str> = max_clique
                .iter()
                .map(|&l| names[vars[l]].name.as_str())
                .collect();
            let cells: f64 = max_clique
                .iter()
                .map(|&l| self.cards[vars[l]] as f64)
                .product();
            return Err(Error::TooLarge(format!(
                "exact inference of '{}' given {{{}}} needs a factor over {} variables ({}) of {:.0} cells, more than the limit of {MAX_FACTOR_CELLS} cells ({} MiB); this holds for the best of the min-fill and min-weight orders on the pruned network",
                names[target].name,
                evidence.describe(names),
                clique.len(),
                join_names(&clique),
                cells,
                (MAX_FACTOR_CELLS * 8) >> 20,
            )));
        }
        Ok(order.into_iter().map(|l| vars[l]).collect())
    }
}

#[derive(Clone, Copy)]
enum Heuristic {
    MinFill,
    MinWeight,
}

/// Greedy elimination on the bitset graph; returns the order (local indices),
/// the total of the table sizes `sum exp(weight)`, the largest log weight and
/// that clique (eliminated variable and its neighbours).
fn greedy(
    adj0: &[u64],
    words: usize,
    m: usize,
    logc: &[f64],
    keep: Option<usize>,
    heuristic: Heuristic,
) -> (Vec<usize>, f64, f64, Vec<usize>) {
    let mut adj = adj0.to_vec();
    let row = |adj: &[u64], v: usize| -> Vec<usize> {
        let mut out = Vec::new();
        for w in 0..words {
            let mut bits = adj[v * words + w];
            while bits != 0 {
                out.push(w * 64 + bits.trailing_zeros() as usize);
                bits &= bits - 1;
            }
        }
        out
    };
    let score = |adj: &[u64], v: usize| -> (f64, f64) {
        let nb = row(adj, v);
        let weight = logc[v] + nb.iter().map(|&u| logc[u]).sum::<f64>();
        let mut within = 0u32;
        for &a in &nb {
            for w in 0..words {
                within += (adj[a * words + w] & adj[v * words + w]).count_ones();
            }
        }
        let d = nb.len() as f64;
        let fill = d * (d - 1.0) / 2.0 - f64::from(within) / 2.0;
        match heuristic {
            Heuristic::MinFill => (fill, weight),
            Heuristic::MinWeight => (weight, fill),
        }
    };
    let mut scores: Vec<(f64, f64)> = (0..m).map(|v| score(&adj, v)).collect();
    let mut done = vec![false; m];
    if let Some(k) = keep {
        done[k] = true;
    }
    let mut order = Vec::with_capacity(m);
    let mut total = 0.0;
    let mut max_log = f64::NEG_INFINITY;
    let mut max_clique = Vec::new();
    for _ in 0..m - usize::from(keep.is_some()) {
        let mut best: Option<usize> = None;
        for (v, score) in scores.iter().enumerate() {
            if !done[v] && best.is_none_or(|b| *score < scores[b]) {
                best = Some(v);
            }
        }
        let v = best.expect("a variable remains");
        let nb = row(&adj, v);
        let weight = logc[v] + nb.iter().map(|&u| logc[u]).sum::<f64>();
        total += weight.exp();
        if weight > max_log {
            max_log = weight;
            max_clique = nb.iter().copied().chain([v]).collect();
            max_clique.sort_unstable();
        }
        for &a in &nb {
            for &b in &nb {
                if a != b {
                    adj[a * words + b / 64] |= 1 << (b % 64);
                }
            }
            adj[a * words + v / 64] &= !(1 << (v % 64));
        }
        for w in 0..words {
            adj[v * words + w] = 0;
        }
        done[v] = true;
        order.push(v);
        // Scores change for the neighbours and their neighbours.
        let mut touched = vec![false; m];
        for &a in &nb {
            touched[a] = true;
            for b in row(&adj, a) {
                touched[b] = true;
            }
        }
        for (u, s) in scores.iter_mut().enumerate() {
            if touched[u] && !done[u] {
                *s = score(&adj, u);
            }
        }
    }
    (order, total, max_log, max_clique)
}

/// Multiplies `fs` and sums `x` out. The result's variables are the union
/// minus `x`, ascending.
fn sum_out(fs: &[Factor], x: usize, cards: &[usize]) -> Factor {
    let mut out_vars: Vec<usize> = fs
        .iter()
        .flat_map(|f| f.vars.iter().copied())
        .filter(|&v| v != x)
        .collect();
    out_vars.sort_unstable();
    out_vars.dedup();
    let ocards: Vec<usize> = out_vars.iter().map(|&v| cards[v]).collect();
    let size: usize = ocards.iter().product();
    let cx = cards[x];
    // Strides of each factor for the output variables and for x.
    let nf = fs.len();
    let mut st = vec![0usize; nf * out_vars.len()];
    let mut sx = vec![0usize; nf];
    for (f, fac) in fs.iter().enumerate() {
        let mut stride = 1;
        for &v in fac.vars.iter().rev() {
            if v == x {
                sx[f] = stride;
            } else {
                let k = out_vars.binary_search(&v).expect("output holds it");
                st[f * out_vars.len() + k] = stride;
            }
            stride *= cards[v];
        }
    }
    let nv = out_vars.len();
    let mut values = Vec::with_capacity(size);
    let mut idx = vec![0usize; nf];
    let mut counter = vec![0usize; nv];
    for _ in 0..size {
        let mut sum = 0.0;
        for s in 0..cx {
            let mut p = 1.0;
            for ((fac, &i), &sxf) in fs.iter().zip(&idx).zip(&sx) {
                p *= fac.values[i + s * sxf];
            }
            sum += p;
        }
        values.push(sum);
        for k in (0..nv).rev() {
            counter[k] += 1;
            for (f, i) in idx.iter_mut().enumerate() {
                *i += st[f * nv + k];
            }
            if counter[k] < ocards[k] {
                break;
            }
            for (f, i) in idx.iter_mut().enumerate() {
                *i -= st[f * nv + k] * ocards[k];
            }
            counter[k] = 0;
        }
    }
    Factor {
        vars: out_vars,
        values,
    }
}

/// Divides by a power of two when the largest entry is tiny; returns the log
/// of the factor taken out.
fn rescale(values: &mut [f64]) -> f64 {
    let max = values.iter().fold(0.0f64, |m, &v| m.max(v));
    if max > 0.0 && max < 2f64.powi(TINY_LOG2) {
        let e = libm::frexp(max).1;
        values.iter_mut().for_each(|v| *v = libm::ldexp(*v, -e));
        f64::from(e) * std::f64::consts::LN_2
    } else {
        0.0
    }
}
