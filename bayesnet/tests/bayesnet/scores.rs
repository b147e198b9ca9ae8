//! Scores against direct evaluation of their formulas, with counts gathered
//! row by row into a map (a different path from the library's counting).

use std::collections::BTreeMap;

use bayesnet::{Dag, Dataset, FamilyScoreCache, Score, Variable, family_counts};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Counts N_ijk keyed by (parent states, child state).
fn counts(data: &Dataset, child: usize, parents: &[usize]) -> BTreeMap<(Vec<usize>, usize), u64> {
    let mut m = BTreeMap::new();
    for r in 0..data.n_rows() {
        let key: Vec<usize> = parents.iter().map(|&p| data.value(r, p)).collect();
        *m.entry((key, data.value(r, child))).or_insert(0) += 1;
    }
    m
}

fn lgamma(x: f64) -> f64 {
    libm::lgamma(x)
}

/// BD score over *all* parent configurations and child states, zero counts included.
fn direct_bd(data: &Dataset, child: usize, parents: &[usize], a_ijk: f64) -> f64 {
    let cards = data.cardinalities();
    let r = cards[child];
    let q: usize = parents.iter().map(|&p| cards[p]).product();
    let c = counts(data, child, parents);
    let mut total = 0.0;
    for j in 0..q {
        let mut cfg = vec![0; parents.len()];
        let mut rest = j;
        for k in (0..parents.len()).rev() {
            cfg[k] = rest % cards[parents[k]];
            rest /= cards[parents[k]];
        }
        let n_ijk: Vec<f64> = (0..r)
            .map(|k| *c.get(&(cfg.clone(), k)).unwrap_or(&0) as f64)
            .collect();
        let n_ij: f64 = n_ijk.iter().sum();
        let a_ij = a_ijk * r as f64;
        total += lgamma(a_ij) - lgamma(a_ij + n_ij);
        for &n in &n_ijk {
            total += lgamma(a_ijk + n) - lgamma(a_ijk);
        }
    }
    total
}

fn direct_bic(data: &Dataset, child: usize, parents: &[usize]) -> f64 {
    let cards = data.cardinalities();
    let q: usize = parents.iter().map(|&p| cards[p]).product();
    let c = counts(data, child, parents);
    let mut n_ij: BTreeMap<Vec<usize>, u64> = BTreeMap::new();
    for ((cfg, _), &n) in &c {
        *n_ij.entry(cfg.clone()).or_insert(0) += n;
    }
    let ll: f64 = c
        .iter()
        .map(|((cfg, _), &n)| n as f64 * (n as f64 / n_ij[cfg] as f64).ln())
        .sum();
    ll - 0.5 * (data.n_rows() as f64).ln() * q as f64 * (cards[child] as f64 - 1.0)
}

fn random_data(rng: &mut ChaCha8Rng, n_vars: usize, rows: usize) -> Dataset {
    let vars: Vec<Variable> = (0..n_vars)
        .map(|i| {
            let c = rng.random_range(2..=4);
            Variable::new(format!("V{i}"), (0..c).map(|s| format!("{s}")))
        })
        .collect();
    let cols = vars
        .iter()
        .map(|v| {
            (0..rows)
                .map(|_| rng.random_range(0..v.cardinality()) as u8)
                .collect()
        })
        .collect();
    Dataset::from_columns(vars, cols).unwrap()
}

#[test]
fn family_scores_equal_the_formulas() {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    for case in 0..60 {
        let rows = [0, 1, 7, 50, 300][case % 5];
        let data = random_data(&mut rng, 6, rows);
        let child = rng.random_range(0..6);
        let mut parents: Vec<usize> = (0..6)
            .filter(|&p| p != child && rng.random_bool(0.4))
            .collect();
        parents.truncate(4);
        let cards = data.cardinalities();
        let q: usize = parents.iter().map(|&p| cards[p]).product();
        let r = cards[child];
        for ess in [0.5, 1.0, 10.0] {
            let s = Score::Bdeu { ess }
                .family_score(&data, child, &parents)
                .unwrap();
            let d = direct_bd(&data, child, &parents, ess / (q * r) as f64);
            assert!((s - d).abs() < 1e-9 * d.abs().max(1.0), "BDeu {s} vs {d}");
        }
        let s = Score::K2.family_score(&data, child, &parents).unwrap();
        let d = direct_bd(&data, child, &parents, 1.0);
        assert!((s - d).abs() < 1e-9 * d.abs().max(1.0), "K2 {s} vs {d}");
        if rows > 0 {
            let s = Score::Bic.family_score(&data, child, &parents).unwrap();
            let d = direct_bic(&data, child, &parents);
            assert!((s - d).abs() < 1e-9 * d.abs().max(1.0), "BIC {s} vs {d}");
        }
    }
}

#[test]
fn large_families_use_the_sparse_path_correctly() {
    // 8 parents of 4 states: 4^8 * 4 cells > the dense limit, so counts are sorted.
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let vars: Vec<Variable> = (0..9)
        .map(|i| Variable::new(format!("V{i}"), ["a", "b", "c", "d"]))
        .collect();
    let cols = vars
        .iter()
        .map(|_| (0..200).map(|_| rng.random_range(0..4u8)).collect())
        .collect();
    let data = Dataset::from_columns(vars, cols).unwrap();
    let parents: Vec<usize> = (1..9).collect();
    let s = Score::Bdeu { ess: 1.0 }
        .family_score(&data, 0, &parents)
        .unwrap();
    let d = direct_bd(&data, 0, &parents, 1.0 / (4f64.powi(8) * 4.0));
    assert!((s - d).abs() < 1e-8 * d.abs(), "{s} vs {d}");
}

#[test]
fn dag_score_is_the_sum_of_families_and_cache_agrees() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let data = random_data(&mut rng, 5, 120);
    let dag = Dag::from_arcs(5, &[(0, 1), (0, 2), (1, 3), (2, 3), (4, 3)]).unwrap();
    for score in [Score::Bdeu { ess: 1.0 }, Score::K2, Score::Bic] {
        let total = score.log_marginal_likelihood(&dag, &data).unwrap();
        let sum: f64 = (0..5)
            .map(|j| score.family_score(&data, j, dag.parents(j)).unwrap())
            .sum();
        assert!((total - sum).abs() < 1e-12);
        let mut cache = FamilyScoreCache::new(&data, score).unwrap();
        assert_eq!(cache.dag_score(&dag).unwrap(), total);
        assert_eq!(cache.dag_score(&dag).unwrap(), total);
        assert_eq!(cache.stats(), (5, 5));
        let with = cache.family_score_with(3, &[1, 2], 0).unwrap();
        assert_eq!(with, score.family_score(&data, 3, &[0, 1, 2]).unwrap());
        let without = cache.family_score_without(3, &[1, 2, 4], 2).unwrap();
        assert_eq!(without, score.family_score(&data, 3, &[1, 4]).unwrap());
    }
}

#[test]
fn bdeu_is_score_equivalent() {
    // Markov-equivalent DAGs (a->b->c vs a<-b<-c vs a<-b->c) get the same BDeu score.
    let mut rng = ChaCha8Rng::seed_from_u64(8);
    let data = random_data(&mut rng, 3, 200);
    let s = Score::Bdeu { ess: 3.0 };
    let g1 = Dag::from_arcs(3, &[(0, 1), (1, 2)]).unwrap();
    let g2 = Dag::from_arcs(3, &[(1, 0), (2, 1)]).unwrap();
    let g3 = Dag::from_arcs(3, &[(1, 0), (1, 2)]).unwrap();
    let v = Dag::from_arcs(3, &[(0, 1), (2, 1)]).unwrap();
    let a = s.log_marginal_likelihood(&g1, &data).unwrap();
    assert!((a - s.log_marginal_likelihood(&g2, &data).unwrap()).abs() < 1e-9);
    assert!((a - s.log_marginal_likelihood(&g3, &data).unwrap()).abs() < 1e-9);
    assert!((a - s.log_marginal_likelihood(&v, &data).unwrap()).abs() > 1e-6);
}

#[test]
fn family_counts_follow_the_cpt_layout() {
    let vars = vec![
        Variable::new("A", ["a0", "a1"]),
        Variable::new("B", ["b0", "b1", "b2"]),
        Variable::new("C", ["c0", "c1"]),
    ];
    let rows = vec![vec![1, 2, 0], vec![1, 2, 1], vec![0, 0, 1], vec![1, 2, 1]];
    let data = Dataset::from_rows(vars, &rows).unwrap();
    // Parents (B, A): configuration index = b * 2 + a, child C fastest.
    let c = family_counts(&data, 2, &[1, 0]).unwrap();
    assert_eq!(c.len(), 12);
    assert_eq!(c[(2 * 2 + 1) * 2], 1);
    assert_eq!(c[(2 * 2 + 1) * 2 + 1], 2);
    assert_eq!(c[1], 1);
    assert_eq!(c.iter().sum::<u64>(), 4);
}

#[test]
fn invalid_scores_and_families_are_errors() {
    let data = Dataset::from_rows(vec![Variable::new("A", ["x", "y"])], &[vec![0]]).unwrap();
    assert!(
        Score::Bdeu { ess: 0.0 }
            .family_score(&data, 0, &[])
            .is_err()
    );
    assert!(
        Score::Bdeu { ess: f64::NAN }
            .family_score(&data, 0, &[])
            .is_err()
    );
    assert!(Score::K2.family_score(&data, 1, &[]).is_err());
    assert!(Score::K2.family_score(&data, 0, &[0]).is_err());
    assert!(
        Score::K2
            .log_marginal_likelihood(&Dag::empty(2), &data)
            .is_err()
    );
    let s: Score = serde_json::from_str(r#"{"kind":"bdeu","ess":1.0}"#).unwrap();
    assert_eq!(s, Score::Bdeu { ess: 1.0 });
    assert_eq!(
        serde_json::from_str::<Score>(r#"{"kind":"bic"}"#).unwrap(),
        Score::Bic
    );
    assert!(serde_json::from_str::<Score>(r#"{"kind":"bde"}"#).is_err());
}
