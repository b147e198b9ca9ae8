//! Oracles on the real Baltazar robot trials (docs/modelling.md §1).
//! The data is GPL and is read from the directory `BALTAZAR_DATA` names; the tests that need
//! it are `#[ignore]`d: `BALTAZAR_DATA=DIR cargo test --release -p bayesnet --test bayesnet
//! baltazar:: -- --ignored` runs them (without it they fail under `CI=true`, saying what is
//! missing, and are reported and skipped elsewhere).

use bayesnet::affordance;
use bayesnet::{
    Dag, Dataset, Evidence, JunctionTree, McmcConfig, Network, Prior, ReadOptions, Score, Variable,
    mcmc, parse_state_declarations,
};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use testsupport::prerequisite::baltazar_dir;

/// The real trials, or `None` when `BALTAZAR_DATA` is missing (see `testsupport::prerequisite`).
fn load() -> Option<Dataset> {
    let dir = baltazar_dir()?;
    let decl_text = std::fs::read_to_string(dir.join("variables.tsv")).unwrap();
    let states = parse_state_declarations(&decl_text, "variables.tsv").unwrap();
    let options = ReadOptions {
        skip_columns: vec!["Exp".into()],
        states: Some(states),
        ..ReadOptions::default()
    };
    Some(Dataset::from_path(dir.join("affdata.tsv"), &options).unwrap())
}

fn count(d: &Dataset, var: &str, state: &str) -> usize {
    let v = d.var_index(var).unwrap();
    let s = d.variables()[v].state_index(state).unwrap();
    d.state_counts(v)[s]
}

#[test]
#[ignore = "needs the Baltazar trials: BALTAZAR_DATA=DIR holding affdata.tsv; run with --ignored"]
fn loads_with_declared_states() {
    let Some(d) = load() else {
        return;
    };
    assert_eq!(d.n_rows(), 254);
    // The declared states are the ones of the affordance module, in its order.
    assert_eq!(d.variables(), affordance::variables().as_slice());
    // Counts of docs/modelling.md §1.
    assert_eq!(count(&d, "Action", "tap"), 107);
    assert_eq!(count(&d, "Action", "grasp"), 105);
    assert_eq!(count(&d, "Action", "touch"), 42);
    assert_eq!(count(&d, "Shape", "circle"), 153);
    assert_eq!(count(&d, "Size", "big"), 34);
    assert_eq!(count(&d, "Color", "blue"), 25);
}

#[test]
#[ignore = "needs the Baltazar trials: BALTAZAR_DATA=DIR holding affdata.tsv; run with --ignored"]
fn log_marginal_likelihoods_of_s1_and_s2() {
    let Some(d) = load() else {
        return;
    };
    let bdeu1 = Score::Bdeu { ess: 1.0 };
    let s1 = affordance::structure_s1(d.variables()).unwrap();
    let s2 = affordance::structure_s2(d.variables()).unwrap();
    let l1 = bdeu1.log_marginal_likelihood(&s1, &d).unwrap();
    let l2 = bdeu1.log_marginal_likelihood(&s2, &d).unwrap();
    let l0 = bdeu1.log_marginal_likelihood(&Dag::empty(8), &d).unwrap();
    println!("ln p(D | S1) = {l1:.3}, S2 = {l2:.3}, empty = {l0:.3}");
    assert!((l1 - -1322.1).abs() < 0.05, "S1: {l1}");
    assert!((l2 - -1356.5).abs() < 0.05, "S2: {l2}");
    assert!((l0 - -1827.4).abs() < 0.05, "empty: {l0}");
}

/// `reference/bdeu.py` computes the same three scores from the formula, in plain Python,
/// sharing no code with the crate: they must agree to rounding.
#[test]
#[ignore = "needs the Baltazar trials (BALTAZAR_DATA=DIR holding affdata.tsv) and python3; run with --ignored"]
fn bdeu_scores_equal_the_python_reference() {
    let Some(d) = load() else {
        return;
    };
    let Some(python) = testsupport::prerequisite::python3_with(&[]) else {
        return;
    };
    let dir = baltazar_dir().unwrap();
    let script = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../reference/bdeu.py");
    let out = std::process::Command::new(python)
        .arg(script)
        .args([dir.join("affdata.tsv"), dir.join("variables.tsv")])
        .output()
        .expect("python3 runs");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let reference: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let bdeu1 = Score::Bdeu { ess: 1.0 };
    let structures = [
        ("S1", affordance::structure_s1(d.variables()).unwrap()),
        ("S2", affordance::structure_s2(d.variables()).unwrap()),
        ("empty", Dag::empty(8)),
    ];
    for (name, dag) in structures {
        let ours = bdeu1.log_marginal_likelihood(&dag, &d).unwrap();
        let theirs = reference[name].as_f64().unwrap();
        assert!(
            (ours - theirs).abs() <= 1e-9 * theirs.abs(),
            "{name}: crate {ours}, reference/bdeu.py {theirs}"
        );
    }
}

#[test]
#[ignore = "needs the Baltazar trials: BALTAZAR_DATA=DIR holding affdata.tsv; run with --ignored"]
fn constrained_mcmc_leaves_color_isolated() {
    let Some(d) = load() else {
        return;
    };
    let config = McmcConfig {
        steps: 20_000,
        burn_in: 2_000,
        thin: 1,
        score: Score::Bdeu { ess: 1.0 },
        constraints: affordance::root_constraints(),
        ..McmcConfig::default()
    };
    let r = mcmc(&d, &config, &mut ChaCha8Rng::seed_from_u64(2007)).unwrap();
    let color = d.var_index("Color").unwrap();
    let arcs_of_color = |g: &Dag| {
        g.arcs()
            .iter()
            .filter(|&&(a, b)| a == color || b == color)
            .count()
    };
    assert_eq!(
        arcs_of_color(&r.map_dag),
        0,
        "MAP {:?}",
        r.map_dag.to_named_arcs(d.variables())
    );
    assert_eq!(arcs_of_color(&r.most_frequent_dag), 0);
    for v in 0..8 {
        assert!(
            r.edge_posterior[color][v] <= 0.05,
            "Color -> {v}: {}",
            r.edge_posterior[color][v]
        );
        assert!(r.edge_posterior[v][color] == 0.0, "Color is a root");
    }
    // docs/modelling.md §1: Action is a parent of HandVel and Contact (in S1 and S2 alike).
    // Other arcs, e.g. Shape -> ObjHandVel, shift between Markov-equivalent orientations and
    // depend on the run.
    let p = |a: &str, b: &str| r.edge_posterior[d.var_index(a).unwrap()][d.var_index(b).unwrap()];
    assert!(p("Action", "HandVel") > 0.95);
    assert!(p("Action", "Contact") > 0.95);
    // Regression bounds from long runs of this sampler: the MAP reaches -1313.35 or better,
    // and the most frequent graph beats S1 (-1322.1, checked against reference/bdeu.py above).
    let bdeu1 = Score::Bdeu { ess: 1.0 };
    let mf = bdeu1
        .log_marginal_likelihood(&r.most_frequent_dag, &d)
        .unwrap();
    println!(
        "MAP score {:.2}, most frequent {mf:.2}, acceptance {:.3}",
        r.map_score, r.acceptance_rate
    );
    assert!(r.map_score >= -1313.35, "MAP {}", r.map_score);
    assert!(mf > -1322.1, "most frequent {mf}");
}

fn s1_network(d: &Dataset) -> Network {
    let s1 = affordance::structure_s1(d.variables()).unwrap();
    Network::fit(&s1, d, Prior::Bdeu { ess: 1.0 }).unwrap()
}

#[test]
#[ignore = "needs the Baltazar trials: BALTAZAR_DATA=DIR holding affdata.tsv; run with --ignored"]
fn query_examples_of_section_7() {
    let Some(d) = load() else {
        return;
    };
    let net = s1_network(&d);
    let tree = JunctionTree::compile(&net).unwrap();
    let cases = [
        (
            "Action=grasp,Shape=circle,Size=big",
            "Contact",
            "long",
            0.01,
        ),
        ("Action=tap,Shape=circle,Size=small", "ObjVel", "fast", 0.48),
        (
            "Action=grasp,Shape=box,Size=medium",
            "Contact",
            "long",
            0.51,
        ),
    ];
    for (evidence, target, state, expected) in cases {
        let e = Evidence::parse(net.variables(), evidence).unwrap();
        let post = tree.posterior(&e, target).unwrap();
        let s = net.variables()[net.var_index(target).unwrap()]
            .state_index(state)
            .unwrap();
        println!("P({target}={state} | {evidence}) = {:.4}", post[s]);
        assert!(
            (post[s] - expected).abs() < 0.005,
            "{target} | {evidence}: {}",
            post[s]
        );
        // The command-line report (pruned variable elimination, another order of the same
        // sums) agrees to rounding and has the documented JSON shape.
        let report = bayesnet::query_report_from_text(&net, target, evidence).unwrap();
        assert_eq!(report.probabilities.len(), post.len());
        for (r, p) in report.probabilities.iter().zip(&post) {
            assert!((r - p).abs() <= 1e-12, "{target} | {evidence}: {r} vs {p}");
        }
        let json: serde_json::Value = serde_json::from_str(&report.to_json()).unwrap();
        let keys: Vec<&str> = json
            .as_object()
            .unwrap()
            .keys()
            .map(String::as_str)
            .collect();
        assert_eq!(keys, ["log_evidence", "probabilities", "states", "target"]);
    }
}

#[test]
#[ignore = "needs the Baltazar trials: BALTAZAR_DATA=DIR holding affdata.tsv; run with --ignored"]
fn leave_one_out_action_recognition_from_effects_is_perfect_under_s1() {
    let Some(d) = load() else {
        return;
    };
    let effects = ["ObjVel", "ObjHandVel", "HandVel", "Contact"];
    let action = d.var_index("Action").unwrap();
    let s1 = affordance::structure_s1(d.variables()).unwrap();
    let mut correct = 0;
    for i in 0..d.n_rows() {
        let rest: Vec<usize> = (0..d.n_rows()).filter(|&r| r != i).collect();
        let net = Network::fit(
            &s1,
            &d.select_rows(&rest).unwrap(),
            Prior::Bdeu { ess: 1.0 },
        )
        .unwrap();
        let tree = JunctionTree::compile(&net).unwrap();
        let pairs: Vec<(usize, usize)> = effects
            .iter()
            .map(|e| {
                let v = d.var_index(e).unwrap();
                (v, d.value(i, v))
            })
            .collect();
        let post = tree
            .posterior(&Evidence::from_indices(&pairs).unwrap(), action)
            .unwrap();
        let guess = (0..post.len())
            .max_by(|&a, &b| post[a].total_cmp(&post[b]))
            .unwrap();
        if guess == d.value(i, action) {
            correct += 1;
        }
    }
    assert_eq!(correct, 254);
}

#[test]
fn structure_fixture_matches_the_module() {
    // The JSON fixture (for stages that declare structures in YAML) and the
    // constants agree, and both build DAGs over the affordance variables.
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/fixtures/affordance_structures.json"
    ))
    .unwrap();
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    let arcs = |key: &str| -> Vec<(String, String)> {
        v["structures"][key]
            .as_array()
            .unwrap()
            .iter()
            .map(|a| {
                (
                    a[0].as_str().unwrap().to_string(),
                    a[1].as_str().unwrap().to_string(),
                )
            })
            .collect()
    };
    let own = |a: &[(&str, &str)]| -> Vec<(String, String)> {
        a.iter()
            .map(|(x, y)| (x.to_string(), y.to_string()))
            .collect()
    };
    assert_eq!(arcs("S1"), own(affordance::S1_ARCS));
    assert_eq!(arcs("S2"), own(affordance::S2_ARCS));
    let vars: Vec<Variable> = v["variables"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| serde_json::from_value(x.clone()).unwrap())
        .collect();
    assert_eq!(vars, affordance::variables());
    let roots: Vec<&str> = v["root_nodes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_str().unwrap())
        .collect();
    assert_eq!(roots, affordance::ROOT_NODES);
    // CPT shapes of docs/modelling.md §1 (parents in index order).
    let s1 = affordance::structure_s1(&vars).unwrap();
    let s2 = affordance::structure_s2(&vars).unwrap();
    let idx = |n: &str| vars.iter().position(|v| v.name == n).unwrap();
    assert_eq!(
        s1.parents(idx("ObjVel")),
        &[idx("ObjHandVel"), idx("HandVel"), idx("Contact")]
    );
    assert_eq!(
        s1.parents(idx("Contact")),
        &[idx("Action"), idx("Shape"), idx("ObjHandVel")]
    );
    assert_eq!(
        s2.parents(idx("ObjVel")),
        &[idx("Action"), idx("Shape"), idx("Size")]
    );
    assert_eq!(
        s2.parents(idx("ObjHandVel")),
        &[idx("Action"), idx("ObjVel")]
    );
    assert!(
        s1.arcs()
            .iter()
            .chain(s2.arcs().iter())
            .all(|&(a, b)| a != idx("Color") && b != idx("Color"))
    );
}
