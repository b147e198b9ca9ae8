//! Dirichlet parameter learning, online update, sampling and JSON round trips.

use bayesnet::{Cpt, Dag, Dataset, Network, Prior, Variable};
use proptest::prelude::*;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn toy_data() -> Dataset {
    let vars = vec![
        Variable::new("A", ["a0", "a1"]),
        Variable::new("B", ["b0", "b1", "b2"]),
    ];
    let rows: Vec<Vec<usize>> = vec![vec![0, 0], vec![0, 0], vec![0, 2], vec![1, 1], vec![0, 1]];
    Dataset::from_rows(vars, &rows).unwrap()
}

#[test]
fn fit_is_the_dirichlet_posterior_mean() {
    let data = toy_data();
    let dag = Dag::from_arcs(2, &[(0, 1)]).unwrap();
    // BDeu ESS 1: A has q = 1, r = 2 -> a = 1/2; B has q = 2, r = 3 -> a = 1/6.
    let net = Network::fit(&dag, &data, Prior::Bdeu { ess: 1.0 }).unwrap();
    let a = net.cpt(0).values();
    assert!((a[0] - (4.0 + 0.5) / (5.0 + 1.0)).abs() < 1e-15);
    assert!((a[1] - (1.0 + 0.5) / (5.0 + 1.0)).abs() < 1e-15);
    let b = net.cpt(1).values();
    let sixth = 1.0 / 6.0;
    // Row A = a0: counts (2, 1, 1), N = 4, a_ij = 1/2.
    assert!((b[0] - (2.0 + sixth) / 4.5).abs() < 1e-15);
    assert!((b[1] - (1.0 + sixth) / 4.5).abs() < 1e-15);
    // Row A = a1: counts (0, 1, 0).
    assert!((b[3] - sixth / 1.5).abs() < 1e-15);
    assert!((b[4] - (1.0 + sixth) / 1.5).abs() < 1e-15);
    assert_eq!(net.counts(1).unwrap(), &[2, 1, 1, 0, 1, 0]);

    let k2 = Network::fit(&dag, &data, Prior::K2).unwrap();
    assert!((k2.cpt(1).values()[0] - 3.0 / 7.0).abs() < 1e-15);
    // Unobserved parent configurations get the prior mean (uniform).
    let empty = Dataset::empty(data.variables().to_vec()).unwrap();
    let u = Network::fit(&dag, &empty, Prior::Bdeu { ess: 1.0 }).unwrap();
    for &v in u.cpt(1).values() {
        assert!((v - 1.0 / 3.0).abs() < 1e-15);
    }
    assert!(Network::fit(&dag, &data, Prior::Bdeu { ess: -1.0 }).is_err());
}

#[test]
fn network_validation_rejects_bad_tables() {
    let vars = vec![
        Variable::new("A", ["x", "y"]),
        Variable::new("B", ["x", "y"]),
    ];
    let ok = || {
        vec![
            Cpt::new(vec![], vec![0.5, 0.5]),
            Cpt::new(vec![0], vec![1.0, 0.0, 0.3, 0.7]),
        ]
    };
    assert!(Network::new(vars.clone(), ok()).is_ok());
    let mut c = ok();
    c[1] = Cpt::new(vec![0], vec![1.0, 0.0, 0.3]);
    assert!(
        Network::new(vars.clone(), c)
            .unwrap_err()
            .to_string()
            .contains("shape")
    );
    let mut c = ok();
    c[1] = Cpt::new(vec![0], vec![1.0, 0.0, 0.3, 0.6]);
    let msg = Network::new(vars.clone(), c).unwrap_err().to_string();
    assert!(msg.contains("A=y") && msg.contains("sum"), "{msg}");
    let mut c = ok();
    c[0] = Cpt::new(vec![1], vec![0.5, 0.5, 0.5, 0.5]);
    assert!(
        Network::new(vars.clone(), c)
            .unwrap_err()
            .to_string()
            .contains("cycle")
    );
    let mut c = ok();
    c[0] = Cpt::new(vec![], vec![1.5, -0.5]);
    assert!(Network::new(vars, c).is_err());
}

#[test]
fn update_without_counts_is_an_error() {
    let net = Network::fit(&Dag::empty(2), &toy_data(), Prior::K2)
        .unwrap()
        .without_counts();
    assert!(net.clone().update(&toy_data()).is_err());
    assert!(net.counts(0).is_none());
}

#[test]
fn json_round_trip_is_exact() {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let net = crate::common::random_network(&mut rng, 6, 3, 3);
    let back = Network::from_json(&net.to_json()).unwrap();
    assert_eq!(back, net);
    let data = crate::common::sample(&net, 300, 2);
    let learned = Network::fit(net.dag(), &data, Prior::Bdeu { ess: 1.0 }).unwrap();
    let text = learned.to_json();
    let back = Network::from_json(&text).unwrap();
    assert_eq!(back, learned);
    assert_eq!(back.to_json(), text);
    // Corrupted documents give errors, not panics.
    assert!(Network::from_json(&text.replacen("\"prior\"", "\"priors\"", 1)).is_err());
    assert!(Network::from_json("{}").is_err());
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    assert!(v["cpts"][0]["table"].is_array() && v["prior"]["kind"] == "bdeu");
}

#[test]
fn sampling_reproduces_the_distribution() {
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let net = crate::common::random_network(&mut rng, 4, 3, 2);
    let joint = crate::common::brute_force_joint(&net);
    let data = crate::common::sample(&net, 40_000, 3);
    let cards: Vec<usize> = net.variables().iter().map(|v| v.cardinality()).collect();
    let mut freq = vec![0.0; joint.len()];
    for r in 0..data.n_rows() {
        let mut x = 0;
        for (v, &c) in cards.iter().enumerate() {
            x = x * c + data.value(r, v);
        }
        freq[x] += 1.0 / data.n_rows() as f64;
    }
    for (f, p) in freq.iter().zip(&joint) {
        // Five standard errors.
        let se = (p * (1.0 - p) / 40_000.0).sqrt();
        assert!((f - p).abs() <= 5.0 * se + 1e-12, "{f} vs {p}");
        if *p == 0.0 {
            assert_eq!(*f, 0.0, "zero-probability states are never sampled");
        }
    }
    // Same seed, same data.
    assert_eq!(
        crate::common::sample(&net, 100, 3),
        crate::common::sample(&net, 100, 3)
    );
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]
    #[test]
    fn online_update_equals_batch_fit_on_the_union(seed in 0u64..10_000, split in 0usize..=80, ess in 0.1f64..20.0, k2 in any::<bool>()) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let net = crate::common::random_network(&mut rng, 5, 3, 3);
        let data = crate::common::sample(&net, 80, seed + 1);
        let first: Vec<usize> = (0..split).collect();
        let second: Vec<usize> = (split..80).collect();
        let prior = if k2 { Prior::K2 } else { Prior::Bdeu { ess } };
        let mut online = Network::fit(net.dag(), &data.select_rows(&first).unwrap(), prior).unwrap();
        // The second part arrives with its columns in another order.
        let names: Vec<&str> = data.variable_names().into_iter().rev().collect();
        let later = data.select_rows(&second).unwrap().select_variables(&names).unwrap();
        online.update(&later).unwrap();
        let batch = Network::fit(net.dag(), &data, prior).unwrap();
        prop_assert_eq!(online, batch);
    }
}
