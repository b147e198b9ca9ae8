//! Hill climbing: local optimality, constraints, and exhaustive search on four nodes.

use bayesnet::{Constraints, Dag, HillClimbConfig, Score, hill_climb};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// All graphs one legal arc change away.
fn neighbours(d: &Dag) -> Vec<Dag> {
    let n = d.n();
    let mut out = Vec::new();
    for i in 0..n {
        for j in 0..n {
            if i == j {
                continue;
            }
            let mut g = d.clone();
            if d.has_arc(i, j) {
                g.remove_arc(i, j);
                out.push(g.clone());
                if g.add_arc(j, i).is_ok() {
                    out.push(g);
                }
            } else if !d.has_arc(j, i) && g.add_arc(i, j).is_ok() {
                out.push(g);
            }
        }
    }
    out
}

#[test]
fn finds_local_optima_and_with_kicks_the_global_one() {
    let all = crate::common::all_dags(4);
    let (mut plain_hits, mut kicked_hits) = (0, 0);
    for seed in 0..20 {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let net = crate::common::random_network(&mut rng, 4, 3, 2);
        let data = crate::common::sample(&net, 300, seed + 50);
        for score in [Score::Bic, Score::Bdeu { ess: 1.0 }] {
            let best = all
                .iter()
                .map(|g| score.log_marginal_likelihood(g, &data).unwrap())
                .fold(f64::NEG_INFINITY, f64::max);
            for kicks in [false, true] {
                let config = HillClimbConfig {
                    score,
                    max_tabu_steps: if kicks { 10 } else { 0 },
                    kick_rounds: if kicks { 50 } else { 0 },
                    ..HillClimbConfig::default()
                };
                let r = hill_climb(&data, &config).unwrap();
                let s = score.log_marginal_likelihood(&r.dag, &data).unwrap();
                assert!((s - r.score).abs() < 1e-9);
                // A local optimum: no single legal change improves it.
                for g in neighbours(&r.dag) {
                    assert!(score.log_marginal_likelihood(&g, &data).unwrap() <= s + 1e-9);
                }
                assert!(s <= best + 1e-9);
                if s >= best - 1e-9 {
                    if kicks {
                        kicked_hits += 1;
                    } else {
                        plain_hits += 1;
                    }
                }
            }
        }
    }
    println!("global optimum: plain greedy {plain_hits}/40, with kicks {kicked_hits}/40");
    assert!(kicked_hits >= 38, "with kicks: {kicked_hits} of 40");
    assert!(kicked_hits >= plain_hits);
}

#[test]
fn respects_constraints() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let net = crate::common::random_network(&mut rng, 6, 3, 3);
    let data = crate::common::sample(&net, 500, 4);
    let names: Vec<String> = data
        .variable_names()
        .iter()
        .map(|s| s.to_string())
        .collect();
    let config = HillClimbConfig {
        score: Score::Bic,
        constraints: Constraints {
            root_nodes: vec![names[0].clone()],
            forbidden_arcs: vec![(names[1].clone(), names[2].clone())],
            required_arcs: vec![(names[4].clone(), names[5].clone())],
            max_parents: Some(2),
        },
        ..HillClimbConfig::default()
    };
    let r = hill_climb(&data, &config).unwrap();
    assert!(r.dag.parents(0).is_empty());
    assert!(!r.dag.has_arc(1, 2));
    assert!(r.dag.has_arc(4, 5));
    assert!((0..6).all(|j| r.dag.parents(j).len() <= 2));
    // Deterministic.
    assert_eq!(hill_climb(&data, &config).unwrap(), r);
}

#[test]
fn recovers_a_strong_structure_up_to_equivalence() {
    // With plenty of data from a network with strong dependencies, the learned
    // graph is in the true graph's equivalence class.
    use bayesnet::{Cpt, Network, Variable};
    let tf = ["t", "f"];
    let vars: Vec<Variable> = ["A", "B", "C", "D"]
        .iter()
        .map(|n| Variable::new(*n, tf))
        .collect();
    // A -> C <- B, C -> D.
    let net = Network::new(
        vars,
        vec![
            Cpt::new(vec![], vec![0.4, 0.6]),
            Cpt::new(vec![], vec![0.7, 0.3]),
            Cpt::new(vec![0, 1], vec![0.95, 0.05, 0.3, 0.7, 0.2, 0.8, 0.02, 0.98]),
            Cpt::new(vec![2], vec![0.9, 0.1, 0.15, 0.85]),
        ],
    )
    .unwrap();
    let data = crate::common::sample(&net, 5_000, 1);
    let r = hill_climb(&data, &HillClimbConfig::default()).unwrap();
    assert_eq!(r.dag.cpdag_shd(net.dag()).unwrap(), 0, "{:?}", r.dag.arcs());
}

#[test]
#[cfg_attr(debug_assertions, ignore = "slow: run with --release")]
fn alarm_structure_is_recovered_from_5000_rows() {
    // The quality bar (CPDAG SHD <= 17 from the true network) on
    // several independent samples, and a score at least that of the truth.
    let path = crate::common::fixture("alarm.bif");
    let net = bayesnet::Network::from_path(path).unwrap();
    for seed in [2, 5, 9] {
        let data = crate::common::sample(&net, 5_000, seed);
        let config = HillClimbConfig::default();
        let r = hill_climb(&data, &config).unwrap();
        let shd = r.dag.cpdag_shd(net.dag()).unwrap();
        let truth = config
            .score
            .log_marginal_likelihood(net.dag(), &data)
            .unwrap();
        println!(
            "seed {seed}: SHD {shd}, score {:.1} (true network {truth:.1})",
            r.score
        );
        assert!(shd <= 17, "seed {seed}: SHD {shd}");
        assert!(r.score >= truth - 1.0, "seed {seed}: {} < {truth}", r.score);
        // Plain tabu search is worse: the kicks are what gets there.
        let plain = hill_climb(
            &data,
            &HillClimbConfig {
                kick_rounds: 0,
                ..config.clone()
            },
        )
        .unwrap();
        assert!(plain.score < r.score);
    }
}
