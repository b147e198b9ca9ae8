//! Structure MCMC against the exact posterior over all DAGs of small problems.

use bayesnet::{
    Constraints, Dag, Dataset, McmcConfig, Network, Score, StructurePrior, Variable, mcmc,
};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// A small data set from a chain-like network, weak enough that the posterior
/// spreads over several structures.
fn data(n: usize, rows: usize, seed: u64) -> Dataset {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let net: Network = crate::common::random_network(&mut rng, n, 2, 2);
    crate::common::sample(&net, rows, seed + 100)
}

/// Exact posterior over the DAGs accepted by `allowed`, with `log_prior`.
fn exact_dag_posterior(
    data: &Dataset,
    score: Score,
    allowed: impl Fn(&Dag) -> bool,
    log_prior: impl Fn(&Dag) -> f64,
) -> Vec<(Dag, f64)> {
    let dags: Vec<Dag> = crate::common::all_dags(data.n_vars())
        .into_iter()
        .filter(|d| allowed(d))
        .collect();
    let logs: Vec<f64> = dags
        .iter()
        .map(|d| score.log_marginal_likelihood(d, data).unwrap() + log_prior(d))
        .collect();
    let max = logs.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    let w: Vec<f64> = logs.iter().map(|l| (l - max).exp()).collect();
    let z: f64 = w.iter().sum();
    dags.into_iter().zip(w).map(|(d, wi)| (d, wi / z)).collect()
}

/// Total variation distance between sampled graph frequencies and the exact posterior.
fn total_variation(r: &bayesnet::McmcResult, exact: &[(Dag, f64)]) -> f64 {
    assert!(
        r.top_dags.len() == r.distinct_dags,
        "the histogram must be complete"
    );
    let mut tv = 0.0;
    for (d, p) in exact {
        let f = r
            .top_dags
            .iter()
            .find(|(g, _)| g == d)
            .map_or(0.0, |(_, c)| *c as f64 / r.samples as f64);
        tv += (f - p).abs();
    }
    tv / 2.0
}

/// Exact edge posteriors over the DAGs accepted by `allowed`, with `log_prior`.
fn exact_edge_posterior(
    data: &Dataset,
    score: Score,
    allowed: impl Fn(&Dag) -> bool,
    log_prior: impl Fn(&Dag) -> f64,
) -> (Vec<Vec<f64>>, Dag) {
    let n = data.n_vars();
    let posterior = exact_dag_posterior(data, score, allowed, log_prior);
    let mut post = vec![vec![0.0; n]; n];
    for (d, p) in &posterior {
        for (i, j) in d.arcs() {
            post[i][j] += p;
        }
    }
    let best = posterior
        .iter()
        .max_by(|a, b| a.1.total_cmp(&b.1))
        .unwrap()
        .0
        .clone();
    (post, best)
}

fn assert_posteriors_close(mc: &[Vec<f64>], exact: &[Vec<f64>], tol: f64) {
    for i in 0..exact.len() {
        for j in 0..exact.len() {
            assert!(
                (mc[i][j] - exact[i][j]).abs() <= tol,
                "arc {i}->{j}: MCMC {} vs exact {}\nMCMC {mc:?}\nexact {exact:?}",
                mc[i][j],
                exact[i][j]
            );
        }
    }
}

#[test]
fn three_variables_match_the_exact_posterior_over_all_25_dags() {
    let d = data(3, 40, 1);
    let score = Score::Bdeu { ess: 1.0 };
    let (exact, best) = exact_edge_posterior(&d, score, |_| true, |_| 0.0);
    // The posterior must be spread for the test to mean something.
    assert!(
        exact.iter().flatten().any(|&p| p > 0.15 && p < 0.85),
        "{exact:?}"
    );
    let config = McmcConfig {
        steps: 150_000,
        burn_in: 1_000,
        thin: 1,
        score,
        top_dags: 25,
        trace: true,
        ..McmcConfig::default()
    };
    let r = mcmc(&d, &config, &mut ChaCha8Rng::seed_from_u64(2)).unwrap();
    assert_posteriors_close(&r.edge_posterior, &exact, 0.02);
    let tv = total_variation(&r, &exact_dag_posterior(&d, score, |_| true, |_| 0.0));
    assert!(tv < 0.02, "total variation {tv}");
    assert_eq!(r.samples, 150_000);
    assert_eq!(r.score_trace.len(), 151_000);
    assert!(r.acceptance_rate > 0.0 && r.acceptance_rate < 1.0);
    // The MAP graph visited is a maximiser (score-equivalent DAGs tie).
    let best_score = score.log_marginal_likelihood(&best, &d).unwrap();
    assert!((r.map_score - best_score).abs() < 1e-9);
    assert!((score.log_marginal_likelihood(&r.map_dag, &d).unwrap() - best_score).abs() < 1e-9);
    assert!(r.distinct_dags <= 25 && r.distinct_dags >= 10);
}

#[test]
fn constraints_and_arc_prior_give_the_restricted_posterior() {
    let d = data(3, 30, 4);
    let names = d.variable_names();
    let (x0, x1, x2) = (
        names[0].to_string(),
        names[1].to_string(),
        names[2].to_string(),
    );
    let score = Score::K2;
    let constraints = Constraints {
        root_nodes: vec![],
        forbidden_arcs: vec![(x2.clone(), x0.clone())],
        required_arcs: vec![(x0.clone(), x1.clone())],
        max_parents: Some(1),
    };
    let prior = StructurePrior::ArcProbabilities {
        default: 0.3,
        arcs: vec![(x1.clone(), x2.clone(), 0.8)],
    };
    let allowed =
        |g: &Dag| !g.has_arc(2, 0) && g.has_arc(0, 1) && (0..3).all(|j| g.parents(j).len() <= 1);
    let log_prior = |g: &Dag| {
        g.arcs()
            .iter()
            .map(|&(i, j)| {
                let p: f64 = if (i, j) == (1, 2) { 0.8 } else { 0.3 };
                (p / (1.0 - p)).ln()
            })
            .sum::<f64>()
    };
    let (exact, _) = exact_edge_posterior(&d, score, allowed, log_prior);
    let config = McmcConfig {
        steps: 120_000,
        burn_in: 500,
        thin: 3,
        score,
        prior,
        constraints,
        init: None,
        top_dags: 25,
        trace: false,
    };
    let r = mcmc(&d, &config, &mut ChaCha8Rng::seed_from_u64(9)).unwrap();
    assert_eq!(r.samples, 40_000);
    assert_eq!(r.edge_posterior[0][1], 1.0);
    assert_eq!(r.edge_posterior[2][0], 0.0);
    assert_posteriors_close(&r.edge_posterior, &exact, 0.025);
    let tv = total_variation(&r, &exact_dag_posterior(&d, score, allowed, log_prior));
    assert!(tv < 0.025, "total variation {tv}");
}

#[test]
fn root_nodes_get_no_parents() {
    let d = data(4, 200, 7);
    let roots = vec![
        d.variable_names()[0].to_string(),
        d.variable_names()[3].to_string(),
    ];
    let config = McmcConfig {
        steps: 5_000,
        burn_in: 100,
        constraints: Constraints {
            root_nodes: roots,
            ..Constraints::default()
        },
        ..McmcConfig::default()
    };
    let r = mcmc(&d, &config, &mut ChaCha8Rng::seed_from_u64(1)).unwrap();
    for i in 0..4 {
        assert_eq!(r.edge_posterior[i][0], 0.0);
        assert_eq!(r.edge_posterior[i][3], 0.0);
    }
    assert!(r.map_dag.parents(0).is_empty() && r.map_dag.parents(3).is_empty());
}

#[test]
fn runs_are_deterministic_given_the_seed() {
    let d = data(4, 100, 3);
    let config = McmcConfig {
        steps: 3_000,
        burn_in: 200,
        thin: 2,
        trace: true,
        ..McmcConfig::default()
    };
    let a = mcmc(&d, &config, &mut ChaCha8Rng::seed_from_u64(5)).unwrap();
    let b = mcmc(&d, &config, &mut ChaCha8Rng::seed_from_u64(5)).unwrap();
    let c = mcmc(&d, &config, &mut ChaCha8Rng::seed_from_u64(6)).unwrap();
    assert_eq!(a, b);
    assert_ne!(a.score_trace, c.score_trace);
    assert_eq!(a.score_trace.len(), 3_200 / 2);
    // Without the trace the same chain reports the same everything else.
    let untraced = mcmc(
        &d,
        &McmcConfig {
            trace: false,
            ..config.clone()
        },
        &mut ChaCha8Rng::seed_from_u64(5),
    )
    .unwrap();
    assert!(untraced.score_trace.is_empty());
    assert_eq!(
        bayesnet::McmcResult {
            score_trace: a.score_trace.clone(),
            ..untraced
        },
        a
    );
    assert_eq!(
        serde_json::to_string(&a).unwrap(),
        serde_json::to_string(&b).unwrap()
    );
    let back: bayesnet::McmcResult =
        serde_json::from_str(&serde_json::to_string(&a).unwrap()).unwrap();
    assert_eq!(back, a);
}

#[test]
fn bad_configurations_are_reported() {
    let d = data(3, 20, 1);
    let names: Vec<String> = d.variable_names().iter().map(|s| s.to_string()).collect();
    let run = |c: McmcConfig| mcmc(&d, &c, &mut ChaCha8Rng::seed_from_u64(0));
    let base = McmcConfig {
        steps: 10,
        burn_in: 0,
        ..McmcConfig::default()
    };
    let cases: Vec<(McmcConfig, &str)> = vec![
        (
            McmcConfig {
                thin: 0,
                ..base.clone()
            },
            "thin",
        ),
        (
            McmcConfig {
                steps: 0,
                ..base.clone()
            },
            "steps",
        ),
        (
            McmcConfig {
                score: Score::Bdeu { ess: 0.0 },
                ..base.clone()
            },
            "ess",
        ),
        (
            McmcConfig {
                constraints: Constraints {
                    root_nodes: vec!["Nope".into()],
                    ..Constraints::default()
                },
                ..base.clone()
            },
            "Nope",
        ),
        (
            McmcConfig {
                constraints: Constraints {
                    root_nodes: vec![names[1].clone()],
                    required_arcs: vec![(names[0].clone(), names[1].clone())],
                    ..Constraints::default()
                },
                ..base.clone()
            },
            "root node",
        ),
        (
            McmcConfig {
                constraints: Constraints {
                    required_arcs: vec![
                        (names[0].clone(), names[1].clone()),
                        (names[1].clone(), names[0].clone()),
                    ],
                    ..Constraints::default()
                },
                ..base.clone()
            },
            "cycle",
        ),
        (
            McmcConfig {
                init: Some(vec![(names[0].clone(), names[1].clone())]),
                constraints: Constraints {
                    forbidden_arcs: vec![(names[0].clone(), names[1].clone())],
                    ..Constraints::default()
                },
                ..base.clone()
            },
            "forbidden",
        ),
        (
            McmcConfig {
                prior: StructurePrior::ArcProbabilities {
                    default: 1.0,
                    arcs: vec![],
                },
                ..base.clone()
            },
            "strictly between",
        ),
    ];
    for (config, needle) in cases {
        let msg = run(config).unwrap_err().to_string();
        assert!(msg.contains(needle), "{needle}: {msg}");
    }
    // Configs read from JSON/YAML with unknown fields are refused.
    assert!(serde_json::from_str::<McmcConfig>(r#"{"stepz": 3}"#).is_err());
    let c: McmcConfig = serde_json::from_str(
        r#"{"steps": 100, "score": {"kind": "k2"}, "constraints": {"root_nodes": ["X0"], "forbidden_arcs": [["X1", "X2"]]}}"#,
    )
    .unwrap();
    assert_eq!(c.burn_in, 2_000);
    assert_eq!(
        c.constraints.forbidden_arcs,
        vec![("X1".to_string(), "X2".to_string())]
    );
}

#[test]
fn a_fully_constrained_space_just_stays() {
    // Every arc required or impossible: the chain has no legal move.
    let vars = vec![
        Variable::new("A", ["x", "y"]),
        Variable::new("B", ["x", "y"]),
    ];
    let d = Dataset::from_rows(vars, &[vec![0, 1], vec![1, 1]]).unwrap();
    let config = McmcConfig {
        steps: 50,
        burn_in: 0,
        constraints: Constraints {
            required_arcs: vec![("A".into(), "B".into())],
            ..Constraints::default()
        },
        ..McmcConfig::default()
    };
    let r = mcmc(&d, &config, &mut ChaCha8Rng::seed_from_u64(0)).unwrap();
    assert_eq!(r.accepted, 0);
    assert_eq!(r.edge_posterior[0][1], 1.0);
    assert_eq!(r.most_frequent_count, 50);
}

#[test]
#[cfg_attr(debug_assertions, ignore = "slow statistical test: run with --release")]
fn four_variables_match_the_exact_posterior_over_all_543_dags() {
    let d = data(4, 60, 21);
    let score = Score::Bdeu { ess: 2.0 };
    let (exact, _) = exact_edge_posterior(&d, score, |_| true, |_| 0.0);
    let config = McmcConfig {
        steps: 1_000_000,
        burn_in: 5_000,
        thin: 1,
        score,
        top_dags: 543,
        ..McmcConfig::default()
    };
    let r = mcmc(&d, &config, &mut ChaCha8Rng::seed_from_u64(22)).unwrap();
    assert_posteriors_close(&r.edge_posterior, &exact, 0.015);
    let tv = total_variation(&r, &exact_dag_posterior(&d, score, |_| true, |_| 0.0));
    println!("total variation over 543 DAGs: {tv:.4}");
    assert!(tv < 0.02, "total variation {tv}");
}
