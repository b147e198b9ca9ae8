//! Test oracles shared by the integration tests: random networks, brute-force
//! enumeration of the joint distribution (written independently of the
//! library's inference code, from the documented CPT layout), enumeration of
//! all DAGs on a few nodes, and the committed fixtures.

use bayesnet::{Cpt, Dag, Dataset, Network, Variable};
use rand::RngExt;
use rand_chacha::ChaCha8Rng;

/// A random network: `n` variables with 2..=max_card states, a random DAG with
/// at most `max_parents` parents, CPT rows drawn at random with some exact
/// zeros (so that impossible evidence occurs). Parents in random table order.
pub fn random_network(
    rng: &mut ChaCha8Rng,
    n: usize,
    max_card: usize,
    max_parents: usize,
) -> Network {
    let variables: Vec<Variable> = (0..n)
        .map(|i| {
            let card = rng.random_range(2..=max_card);
            Variable::new(format!("X{i}"), (0..card).map(|s| format!("s{s}")))
        })
        .collect();
    // Random topological order; parents come from earlier nodes.
    let mut order: Vec<usize> = (0..n).collect();
    for i in (1..n).rev() {
        let j = rng.random_range(0..=i);
        order.swap(i, j);
    }
    let mut cpts: Vec<Option<Cpt>> = vec![None; n];
    for (pos, &v) in order.iter().enumerate() {
        let mut candidates: Vec<usize> = order[..pos].to_vec();
        let mut parents = Vec::new();
        while parents.len() < max_parents && !candidates.is_empty() && rng.random_bool(0.6) {
            let k = rng.random_range(0..candidates.len());
            parents.push(candidates.swap_remove(k));
        }
        let q: usize = parents
            .iter()
            .map(|&p| variables[p].cardinality())
            .product();
        let r = variables[v].cardinality();
        let mut values = Vec::with_capacity(q * r);
        for _ in 0..q {
            let mut row: Vec<f64> = (0..r)
                .map(|_| {
                    if rng.random_bool(0.15) {
                        0.0
                    } else {
                        rng.random::<f64>() + 0.01
                    }
                })
                .collect();
            if row.iter().all(|&x| x == 0.0) {
                row[0] = 1.0;
            }
            let z: f64 = row.iter().sum();
            row.iter_mut().for_each(|x| *x /= z);
            values.extend(row);
        }
        cpts[v] = Some(Cpt::new(parents, values));
    }
    Network::new(variables, cpts.into_iter().map(Option::unwrap).collect()).unwrap()
}

/// The full joint, row-major over variables 0..n (last fastest), computed
/// directly from the CPT tables.
pub fn brute_force_joint(net: &Network) -> Vec<f64> {
    let cards: Vec<usize> = net.variables().iter().map(|v| v.cardinality()).collect();
    let size: usize = cards.iter().product();
    let mut joint = Vec::with_capacity(size);
    let mut a = vec![0usize; cards.len()];
    for _ in 0..size {
        let mut p = 1.0;
        for j in 0..cards.len() {
            let cpt = net.cpt(j);
            let mut cfg = 0;
            for &par in cpt.parents() {
                cfg = cfg * cards[par] + a[par];
            }
            p *= cpt.values()[cfg * cards[j] + a[j]];
        }
        joint.push(p);
        // Odometer, last variable fastest.
        for k in (0..cards.len()).rev() {
            a[k] += 1;
            if a[k] < cards[k] {
                break;
            }
            a[k] = 0;
        }
    }
    joint
}

/// Decodes a joint index into an assignment (last variable fastest).
pub fn decode(mut index: usize, cards: &[usize]) -> Vec<usize> {
    let mut a = vec![0; cards.len()];
    for k in (0..cards.len()).rev() {
        a[k] = index % cards[k];
        index /= cards[k];
    }
    a
}

/// A joint state for evidence: half the time one drawn from `joint` (so possible), else
/// every variable's state drawn uniformly from its `cards` (possibly impossible).
pub fn reference_state(rng: &mut ChaCha8Rng, joint: &[f64], cards: &[usize]) -> Vec<usize> {
    if rng.random_bool(0.5) {
        let u: f64 = rng.random();
        let mut acc = 0.0;
        let mut idx = joint.len() - 1;
        for (x, &p) in joint.iter().enumerate() {
            acc += p;
            if u < acc {
                idx = x;
                break;
            }
        }
        decode(idx, cards)
    } else {
        cards.iter().map(|&c| rng.random_range(0..c)).collect()
    }
}

/// Agreement of probabilities computed two ways, up to rounding.
pub const TOL: f64 = 1e-12;

/// `a` and `b` agree entry by entry within [`TOL`].
pub fn assert_close(a: &[f64], b: &[f64], what: &str) {
    assert_eq!(a.len(), b.len(), "{what}: lengths");
    for (x, y) in a.iter().zip(b) {
        assert!((x - y).abs() <= TOL, "{what}: {a:?} vs {b:?}");
    }
}

/// Brute-force P(evidence) and P(vars | evidence) (row-major over vars, unnormalised
/// entries are divided by P(evidence) unless it is 0).
pub fn brute_force_query(
    net: &Network,
    joint: &[f64],
    evidence: &[(usize, usize)],
    vars: &[usize],
) -> (f64, Vec<f64>) {
    let cards: Vec<usize> = net.variables().iter().map(|v| v.cardinality()).collect();
    let out_size: usize = vars.iter().map(|&v| cards[v]).product();
    let mut out = vec![0.0; out_size];
    let mut pe = 0.0;
    for (x, &p) in joint.iter().enumerate() {
        let a = decode(x, &cards);
        if evidence.iter().all(|&(v, s)| a[v] == s) {
            pe += p;
            let mut o = 0;
            for &v in vars {
                o = o * cards[v] + a[v];
            }
            out[o] += p;
        }
    }
    if pe > 0.0 {
        out.iter_mut().for_each(|x| *x /= pe);
    }
    (pe, out)
}

/// All DAGs on `n` nodes (n <= 4), by enumerating adjacency matrices.
pub fn all_dags(n: usize) -> Vec<Dag> {
    let pairs: Vec<(usize, usize)> = (0..n)
        .flat_map(|i| (0..n).filter(move |&j| j != i).map(move |j| (i, j)))
        .collect();
    let mut out = Vec::new();
    for mask in 0u64..(1 << pairs.len()) {
        let arcs: Vec<(usize, usize)> = pairs
            .iter()
            .enumerate()
            .filter(|(k, _)| mask >> k & 1 == 1)
            .map(|(_, &a)| a)
            .collect();
        if let Ok(d) = Dag::from_arcs(n, &arcs) {
            out.push(d);
        }
    }
    out
}

/// Forward-samples a data set from a network.
pub fn sample(net: &Network, rows: usize, seed: u64) -> Dataset {
    use rand::SeedableRng;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    net.sample(rows, &mut rng)
}

/// Path of a committed fixture.
pub fn fixture(name: &str) -> std::path::PathBuf {
    std::path::PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/fixtures/")).join(name)
}
