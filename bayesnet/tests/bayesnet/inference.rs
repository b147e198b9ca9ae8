//! Junction-tree inference against brute-force enumeration of the joint.

use crate::common::{
    TOL, assert_close, brute_force_joint, brute_force_query, random_network, reference_state,
};
use bayesnet::{Cpt, Error, Evidence, JunctionTree, Network, Triangulation, Variable};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Random evidence on 0..=3 variables: half the time consistent with a
/// sampled joint state (so possible), else arbitrary (possibly impossible).
fn random_evidence(rng: &mut ChaCha8Rng, net: &Network, joint: &[f64]) -> Vec<(usize, usize)> {
    let n = net.n_vars();
    let cards: Vec<usize> = net.variables().iter().map(|v| v.cardinality()).collect();
    let k = rng.random_range(0..=3.min(n - 1));
    let mut vars: Vec<usize> = (0..n).collect();
    for i in (1..n).rev() {
        let j = rng.random_range(0..=i);
        vars.swap(i, j);
    }
    vars.truncate(k);
    let reference = reference_state(rng, joint, &cards);
    vars.iter().map(|&v| (v, reference[v])).collect()
}

#[test]
fn junction_tree_matches_brute_force_on_random_networks() {
    let mut rng = ChaCha8Rng::seed_from_u64(20070101);
    let mut impossible_seen = 0;
    let mut queries = 0;
    for net_index in 0..120 {
        let n = rng.random_range(3..=9);
        let max_card = if n <= 6 { 4 } else { 3 };
        let net = random_network(&mut rng, n, max_card, 3);
        let joint = brute_force_joint(&net);
        let heuristic = if net_index % 2 == 0 {
            Triangulation::MinFill
        } else {
            Triangulation::MinWeight
        };
        let tree = JunctionTree::compile_with(&net, heuristic).unwrap();
        for _ in 0..6 {
            let ev_pairs = random_evidence(&mut rng, &net, &joint);
            let evidence = Evidence::from_indices(&ev_pairs).unwrap();
            let (pe, _) = brute_force_query(&net, &joint, &ev_pairs, &[]);
            if pe == 0.0 {
                impossible_seen += 1;
                for v in 0..n {
                    assert!(matches!(
                        tree.posterior(&evidence, v),
                        Err(Error::ImpossibleEvidence { .. })
                    ));
                }
                assert!(matches!(
                    tree.log_evidence(&evidence),
                    Err(Error::ImpossibleEvidence { .. })
                ));
                assert_eq!(tree.evidence_probability(&evidence).unwrap(), 0.0);
                assert!(tree.posteriors(&evidence).is_err());
                continue;
            }
            let le = tree.log_evidence(&evidence).unwrap();
            let pj = le.exp();
            assert!(
                (pj - pe).abs() <= TOL * pe,
                "net {net_index}: P(e) {pj} vs {pe}"
            );
            let all = tree.posteriors(&evidence).unwrap();
            for (v, from_all) in all.iter().enumerate() {
                let (_, expected) = brute_force_query(&net, &joint, &ev_pairs, &[v]);
                assert_close(
                    &tree.posterior(&evidence, v).unwrap(),
                    &expected,
                    "posterior",
                );
                assert_close(from_all, &expected, "posteriors");
                queries += 1;
            }
            // Joint of two or three variables (some in one clique, some not).
            let a = rng.random_range(0..n);
            let b = (a + 1 + rng.random_range(0..n - 1)) % n;
            let (_, expected) = brute_force_query(&net, &joint, &ev_pairs, &[a, b]);
            assert_close(
                &tree.joint(&evidence, &[a, b]).unwrap(),
                &expected,
                "joint2",
            );
            let c = (0..n).find(|&c| c != a && c != b).unwrap();
            let (_, expected) = brute_force_query(&net, &joint, &ev_pairs, &[c, a, b]);
            assert_close(
                &tree.joint(&evidence, &[c, a, b]).unwrap(),
                &expected,
                "joint3",
            );
        }
    }
    assert!(
        impossible_seen > 10,
        "the test must exercise impossible evidence"
    );
    assert!(queries > 1000);
}

fn sprinkler() -> Network {
    // Cloudy -> Sprinkler, Cloudy -> Rain, {Sprinkler, Rain} -> WetGrass.
    let tf = ["t", "f"];
    let vars = vec![
        Variable::new("Cloudy", tf),
        Variable::new("Sprinkler", tf),
        Variable::new("Rain", tf),
        Variable::new("WetGrass", tf),
    ];
    let cpts = vec![
        Cpt::new(vec![], vec![0.5, 0.5]),
        Cpt::new(vec![0], vec![0.1, 0.9, 0.5, 0.5]),
        Cpt::new(vec![0], vec![0.8, 0.2, 0.2, 0.8]),
        // Parents in non-sorted order: Rain, Sprinkler.
        Cpt::new(vec![2, 1], vec![0.99, 0.01, 0.9, 0.1, 0.9, 0.1, 0.0, 1.0]),
    ];
    Network::new(vars, cpts).unwrap()
}

#[test]
fn textbook_sprinkler_posterior() {
    // P(Rain = t | WetGrass = t) = 0.7079 for this classic parameterisation.
    let net = sprinkler();
    let tree = JunctionTree::compile(&net).unwrap();
    let e = Evidence::parse(net.variables(), "WetGrass=t").unwrap();
    let p = tree.posterior(&e, "Rain").unwrap();
    let joint = brute_force_joint(&net);
    let (pe, expected) = brute_force_query(&net, &joint, &[(3, 0)], &[2]);
    assert_close(&p, &expected, "sprinkler");
    assert!((p[0] - 0.7079).abs() < 1e-4, "{p:?}");
    assert!((tree.log_evidence(&e).unwrap() - pe.ln()).abs() < 1e-12);
}

#[test]
fn evidence_errors_are_clear() {
    let net = sprinkler();
    let tree = JunctionTree::compile(&net).unwrap();
    let vars = net.variables();
    let msg = Evidence::parse(vars, "Rain=maybe").unwrap_err().to_string();
    assert!(
        msg.contains("maybe") && msg.contains("valid states: t, f"),
        "{msg}"
    );
    let msg = Evidence::parse(vars, "Snow=t").unwrap_err().to_string();
    assert!(msg.contains("Snow") && msg.contains("Cloudy"), "{msg}");
    assert!(Evidence::parse(vars, "Rain").is_err());
    assert!(Evidence::parse(vars, "Rain=t,Rain=f").is_err());
    assert!(Evidence::parse(vars, " ").unwrap().is_empty());
    // Out-of-range indices are caught at query time, not by panics.
    let e = Evidence::from_indices(&[(7, 0)]).unwrap();
    assert!(tree.posterior(&e, 0).is_err());
    let e = Evidence::from_indices(&[(0, 5)]).unwrap();
    assert!(tree.log_evidence(&e).is_err());
    assert!(tree.posterior(&Evidence::none(), 9).is_err());
    assert!(tree.posterior(&Evidence::none(), "Nope").is_err());
    // WetGrass = t is impossible when neither sprinkler nor rain.
    let e = Evidence::parse(vars, "Sprinkler=f, Rain=f, WetGrass=t").unwrap();
    let err = tree.posterior(&e, "Cloudy").unwrap_err();
    let msg = err.to_string();
    assert!(
        msg.contains("probability zero") && msg.contains("WetGrass=t"),
        "{msg}"
    );
    // The joint of a set is also refused.
    assert!(tree.joint(&e, &["Cloudy"]).is_err());
}

#[test]
fn posterior_of_an_observed_variable_is_degenerate() {
    let net = sprinkler();
    let tree = JunctionTree::compile(&net).unwrap();
    let e = Evidence::parse(net.variables(), "Rain=f").unwrap();
    assert_eq!(tree.posterior(&e, "Rain").unwrap(), vec![0.0, 1.0]);
    let j = tree.joint(&e, &["Rain", "Cloudy"]).unwrap();
    assert_eq!(j[0], 0.0);
    assert_eq!(j[1], 0.0);
    assert!((j[2] + j[3] - 1.0).abs() < 1e-15);
}

#[test]
fn disconnected_networks_and_single_variables() {
    let vars = vec![
        Variable::new("A", ["a0", "a1"]),
        Variable::new("B", ["b0", "b1", "b2"]),
    ];
    let net = Network::new(
        vars,
        vec![
            Cpt::new(vec![], vec![0.25, 0.75]),
            Cpt::new(vec![], vec![0.2, 0.3, 0.5]),
        ],
    )
    .unwrap();
    let tree = JunctionTree::compile(&net).unwrap();
    let e = Evidence::parse(net.variables(), "B=b2").unwrap();
    assert_close(&tree.posterior(&e, "A").unwrap(), &[0.25, 0.75], "indep");
    assert!((tree.log_evidence(&e).unwrap() - 0.5f64.ln()).abs() < 1e-15);
    let j = tree.joint(&Evidence::none(), &["A", "B"]).unwrap();
    assert_close(&j, &[0.05, 0.075, 0.125, 0.15, 0.225, 0.375], "indep joint");
    assert_eq!(tree.log_evidence(&Evidence::none()).unwrap(), 0.0);
}

#[test]
fn compiled_tree_is_a_valid_junction_tree() {
    // Running intersection: for each variable, the cliques holding it form a
    // connected subtree; and every family lies inside some clique.
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    for _ in 0..40 {
        let n = rng.random_range(3..=12);
        let net = random_network(&mut rng, n, 3, 3);
        for h in [Triangulation::MinFill, Triangulation::MinWeight] {
            let tree = JunctionTree::compile_with(&net, h).unwrap();
            let cliques = tree.cliques();
            let edges = tree.tree_edges();
            assert_eq!(edges.len() + 1, cliques.len(), "a tree");
            for v in 0..n {
                let holding: Vec<usize> = (0..cliques.len())
                    .filter(|&c| cliques[c].contains(&v))
                    .collect();
                // Connectedness within the induced subgraph.
                let mut reached = vec![holding[0]];
                let mut changed = true;
                while changed {
                    changed = false;
                    for &(a, b) in &edges {
                        for (x, y) in [(a, b), (b, a)] {
                            if reached.contains(&x) && holding.contains(&y) && !reached.contains(&y)
                            {
                                reached.push(y);
                                changed = true;
                            }
                        }
                    }
                }
                assert_eq!(reached.len(), holding.len(), "running intersection for {v}");
            }
            for j in 0..n {
                let mut fam = net.cpt(j).parents().to_vec();
                fam.push(j);
                assert!(cliques.iter().any(|c| fam.iter().all(|v| c.contains(v))));
            }
        }
    }
}
