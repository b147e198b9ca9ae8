//! Pruned variable elimination ([`PrunedInference`]) against brute-force
//! enumeration of the joint, against the unpruned junction tree, and the
//! pruning itself: CPTs it drops can be replaced by anything without changing
//! the answer.

use crate::common::{
    TOL, assert_close, brute_force_joint, brute_force_query, random_network, reference_state,
};
use bayesnet::{
    Cpt, Error, Evidence, JunctionTree, MAX_FACTOR_CELLS, Network, PrunedInference, Variable,
};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// 0..=3 evidence variables (not `target`), states from a sampled joint state
/// half the time (possible), else arbitrary (possibly impossible).
fn random_evidence(
    rng: &mut ChaCha8Rng,
    net: &Network,
    joint: &[f64],
    target: usize,
) -> Vec<(usize, usize)> {
    let n = net.n_vars();
    let cards: Vec<usize> = net.variables().iter().map(|v| v.cardinality()).collect();
    let mut vars: Vec<usize> = (0..n)
        .filter(|&v| v != target || rng.random_bool(0.1))
        .collect();
    for i in (1..vars.len()).rev() {
        let j = rng.random_range(0..=i);
        vars.swap(i, j);
    }
    vars.truncate(rng.random_range(0..=3.min(vars.len())));
    let reference = reference_state(rng, joint, &cards);
    vars.iter().map(|&v| (v, reference[v])).collect()
}

#[test]
fn pruned_inference_matches_brute_force_on_random_networks() {
    let mut rng = ChaCha8Rng::seed_from_u64(15);
    let (mut impossible, mut answered) = (0, 0);
    for net_index in 0..150 {
        let n = rng.random_range(2..=9);
        let max_card = if n <= 6 { 4 } else { 3 };
        let net = random_network(&mut rng, n, max_card, 3);
        let joint = brute_force_joint(&net);
        let engine = PrunedInference::new(&net);
        for _ in 0..8 {
            let target = rng.random_range(0..n);
            let ev = random_evidence(&mut rng, &net, &joint, target);
            let evidence = Evidence::from_indices(&ev).unwrap();
            let (pe, expected) = brute_force_query(&net, &joint, &ev, &[target]);
            match engine.query(target, &evidence) {
                Err(Error::ImpossibleEvidence { .. }) if pe == 0.0 => impossible += 1,
                Ok(a) if pe > 0.0 => {
                    assert_close(
                        &a.posterior,
                        &expected,
                        &format!("net {net_index} posterior"),
                    );
                    let want = if ev.is_empty() { 0.0 } else { pe.ln() };
                    assert!(
                        (a.log_evidence - want).abs() <= 1e-10,
                        "net {net_index}: log P(e) {} vs {want}",
                        a.log_evidence
                    );
                    answered += 1;
                }
                other => panic!("net {net_index}: P(e) = {pe}, got {other:?}"),
            }
        }
    }
    assert!(impossible > 10, "impossible evidence must be exercised");
    assert!(answered > 800);
}

/// A copy of `net` with every CPT of a variable in `replace` redrawn at random.
fn with_random_cpts(net: &Network, replace: &[usize], rng: &mut ChaCha8Rng) -> Network {
    let cpts: Vec<Cpt> = (0..net.n_vars())
        .map(|j| {
            let cpt = net.cpt(j);
            if !replace.contains(&j) {
                return cpt.clone();
            }
            let r = net.variables()[j].cardinality();
            let mut values: Vec<f64> = cpt
                .values()
                .iter()
                .map(|_| rng.random::<f64>() + 0.05)
                .collect();
            for row in values.chunks_exact_mut(r) {
                let z: f64 = row.iter().sum();
                row.iter_mut().for_each(|x| *x /= z);
            }
            Cpt::new(cpt.parents().to_vec(), values)
        })
        .collect();
    Network::new(net.variables().to_vec(), cpts).unwrap()
}

#[test]
fn dropped_cpts_do_not_matter_and_pruning_matches_the_full_junction_tree() {
    let mut rng = ChaCha8Rng::seed_from_u64(2007);
    let mut pruned_something = 0;
    for net_index in 0..120 {
        let n = rng.random_range(4..=9);
        let net = random_network(&mut rng, n, 3, 2);
        let joint = brute_force_joint(&net);
        let engine = PrunedInference::new(&net);
        let tree = JunctionTree::compile(&net).unwrap();
        for _ in 0..5 {
            let target = rng.random_range(0..n);
            let ev = random_evidence(&mut rng, &net, &joint, target);
            let evidence = Evidence::from_indices(&ev).unwrap();
            let Ok(answer) = engine.query(target, &evidence) else {
                continue;
            };
            // The unpruned junction tree agrees.
            assert_close(
                &answer.posterior,
                &tree.posterior(&evidence, target).unwrap(),
                "pruned vs junction tree",
            );
            if !ev.is_empty() {
                let le = tree.log_evidence(&evidence).unwrap();
                assert!(
                    (answer.log_evidence - le).abs() <= 1e-10,
                    "{le} vs {}",
                    answer.log_evidence
                );
            }
            // CPTs outside the requisite set do not change the posterior;
            // CPTs outside the ancestral set do not change P(evidence).
            let rel = engine.relevance(target, &evidence).unwrap();
            let not_requisite: Vec<usize> = (0..n).filter(|v| !rel.requisite.contains(v)).collect();
            if !not_requisite.is_empty() {
                pruned_something += 1;
            }
            let other = with_random_cpts(&net, &not_requisite, &mut rng);
            let (_, expected) =
                brute_force_query(&other, &brute_force_joint(&other), &ev, &[target]);
            assert_close(
                &answer.posterior,
                &expected,
                &format!("net {net_index}: requisite only"),
            );
            let barren: Vec<usize> = (0..n).filter(|v| !rel.ancestral.contains(v)).collect();
            let other = with_random_cpts(&net, &barren, &mut rng);
            let (pe, expected) =
                brute_force_query(&other, &brute_force_joint(&other), &ev, &[target]);
            assert_close(&answer.posterior, &expected, "barren dropped");
            if !ev.is_empty() {
                assert!((answer.log_evidence - pe.ln()).abs() <= 1e-10);
            }
            // The pruned sets are closed as documented: the ancestral set holds
            // the target, the evidence and all their parents.
            for &v in &rel.ancestral {
                for p in net.cpt(v).parents() {
                    assert!(rel.ancestral.contains(p));
                }
            }
            assert!(rel.ancestral.contains(&target));
            assert!(rel.requisite.iter().all(|v| rel.ancestral.contains(v)));
        }
    }
    assert!(
        pruned_something > 100,
        "pruning must be exercised ({pruned_something})"
    );
}

/// `net` with every CPT row divided by its sum (the bnlearn files print 4-6
/// digits, so their rows sum to 1 only within 3e-7, and dropping a barren
/// node, which assumes a sum of 1, would then change answers by ~1e-9).
fn normalised(net: &Network) -> Network {
    let cpts: Vec<Cpt> = (0..net.n_vars())
        .map(|j| {
            let r = net.variables()[j].cardinality();
            let mut values = net.cpt(j).values().to_vec();
            for row in values.chunks_exact_mut(r) {
                let z: f64 = row.iter().sum();
                row.iter_mut().for_each(|x| *x /= z);
            }
            Cpt::new(net.cpt(j).parents().to_vec(), values)
        })
        .collect();
    Network::new(net.variables().to_vec(), cpts).unwrap()
}

#[test]
fn pruned_inference_matches_the_junction_tree_on_alarm() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/fixtures/alarm.bif");
    let net = normalised(&Network::from_path(path).unwrap());
    let tree = JunctionTree::compile(&net).unwrap();
    let engine = PrunedInference::new(&net);
    let mut rng = ChaCha8Rng::seed_from_u64(37);
    let rows = net.sample(300, &mut rng);
    let n = net.n_vars();
    for q in 0..300 {
        let target = rng.random_range(0..n);
        let mut evidence = Evidence::none();
        for _ in 0..rng.random_range(0..=4) {
            let v = rng.random_range(0..n);
            if evidence.get(v).is_none() {
                evidence.insert(v, rows.value(q, v)).unwrap();
            }
        }
        let a = engine.query(target, &evidence).unwrap();
        assert_close(
            &a.posterior,
            &tree.posterior(&evidence, target).unwrap(),
            "alarm",
        );
        let le = tree.log_evidence(&evidence).unwrap();
        assert!(
            (a.log_evidence - le).abs() <= 1e-9,
            "{le} vs {}",
            a.log_evidence
        );
    }
}

/// 28 binary roots and one observed child per pair of roots: given all the
/// children the roots form one clique of 2^28 cells.
fn dense_pairs() -> (Network, Evidence) {
    let k = 28;
    let mut variables: Vec<Variable> = (0..k)
        .map(|i| Variable::new(format!("R{i}"), ["a", "b"]))
        .collect();
    let mut cpts: Vec<Cpt> = (0..k).map(|_| Cpt::new(vec![], vec![0.5, 0.5])).collect();
    let mut evidence = Evidence::none();
    for i in 0..k {
        for j in i + 1..k {
            evidence.insert(variables.len(), 0).unwrap();
            variables.push(Variable::new(format!("C{i}_{j}"), ["y", "n"]));
            cpts.push(Cpt::new(
                vec![i, j],
                vec![0.9, 0.1, 0.2, 0.8, 0.3, 0.7, 0.6, 0.4],
            ));
        }
    }
    (Network::new(variables, cpts).unwrap(), evidence)
}

#[test]
fn a_query_too_large_for_exact_inference_is_refused_naming_the_factor() {
    let (net, evidence) = dense_pairs();
    let engine = PrunedInference::new(&net);
    let msg = engine.query(0, &evidence).unwrap_err().to_string();
    assert!(msg.contains("too large"), "{msg}");
    assert!(msg.contains("of 268435456 cells"), "{msg}");
    assert!(
        msg.contains(&format!("limit of {MAX_FACTOR_CELLS} cells")),
        "{msg}"
    );
    assert!(
        msg.contains("R0") && msg.contains("R27") && msg.contains("'R0'"),
        "{msg}"
    );
    // Without the evidence every child is barren and the answer is the prior.
    let a = engine.query(0, &Evidence::none()).unwrap();
    assert_close(&a.posterior, &[0.5, 0.5], "prior");
    // One observed child only couples two roots.
    let one = Evidence::from_indices(&[(28, 0)]).unwrap();
    let a = engine.query(0, &one).unwrap();
    // P(C0_1 = y) = (0.9 + 0.2 + 0.3 + 0.6) / 4 = 0.5; P(R0 = a | C0_1 = y) = (0.9 + 0.2) / 4 / 0.5.
    assert_close(&a.posterior, &[0.55, 0.45], "one child");
    assert!((a.log_evidence - 0.5f64.ln()).abs() <= TOL);
}
