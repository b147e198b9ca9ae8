//! End-to-end tests of the science subcommands of the real binary: `pipeline query` (exact
//! inference on a BIF file or on a network artifact of a pipeline) and `pipeline birl` (BIRL
//! on MDP and demonstration files).

mod common;
use common::Ws;

fn repo(rel: &str) -> String {
    format!("{}/{rel}", env!("CARGO_MANIFEST_DIR"))
}

#[test]
fn query_on_a_bif_file_prints_the_posterior_and_log_evidence() {
    let ws = Ws::new("version: 1\nseed: 1\nstages: {}\n");
    let asia = repo("bayesnet/fixtures/asia.bif");
    let r = ws.ok(&[
        "query",
        "--network",
        &asia,
        "--target",
        "lung",
        "--evidence",
        "smoke=yes",
        "--json",
    ]);
    let v = r.json();
    assert_eq!(v["target"], "lung");
    assert_eq!(v["states"], serde_json::json!(["yes", "no"]));
    // asia: P(lung=yes | smoke=yes) = 0.1 and P(smoke=yes) = 0.5, straight from the CPTs.
    let p = v["probabilities"].as_array().unwrap();
    assert!((p[0].as_f64().unwrap() - 0.1).abs() < 1e-12, "{v}");
    assert!((v["log_evidence"].as_f64().unwrap() - 0.5f64.ln()).abs() < 1e-12);
    assert_eq!(
        v.as_object().unwrap().len(),
        4,
        "exactly the documented fields: {v}"
    );

    let text = ws
        .ok(&["query", "--network", &asia, "--target", "lung"])
        .stdout;
    assert!(text.starts_with("P(lung)"), "{text}");
}

#[test]
fn query_errors_name_the_problem_and_exit_2() {
    let ws = Ws::new("version: 1\nseed: 1\nstages: {}\n");
    let asia = repo("bayesnet/fixtures/asia.bif");
    let r = ws.expect(&["query", "--network", &asia, "--target", "lungs"], 2);
    assert!(
        r.stderr.contains("lungs") && r.stderr.contains("lung"),
        "{}",
        r.stderr
    );
    let r = ws.expect(
        &[
            "query",
            "--network",
            &asia,
            "--target",
            "lung",
            "--evidence",
            "smoke=often",
        ],
        2,
    );
    assert!(r.stderr.contains("often"), "{}", r.stderr);
    let r = ws.expect(&["query", "--network", "no/such.bif", "--target", "x"], 2);
    assert!(r.stderr.contains("no such file"), "{}", r.stderr);
}

#[test]
fn query_reads_a_network_artifact_of_the_pipeline() {
    let ws = Ws::new(
        r#"version: 1
seed: 7
stages:
  trials:
    uses: simulate_trials
    inputs: {world: datasets/world.yaml}
    params: {trials: 254}
  discretize:
    uses: discretize
    inputs: {trials: trials.trials}
  affordances:
    uses: learn_affordances
    inputs: {trials: discretize.trials}
    params: {structure: S1}
"#,
    );
    ws.write(
        "datasets/world.yaml",
        &std::fs::read_to_string(repo("datasets/world.yaml")).unwrap(),
    );
    ws.ok(&["run", "-q", "affordances"]);
    let r = ws.ok(&[
        "query",
        "--network",
        "affordances.network",
        "--target",
        "Action",
        "--evidence",
        "HandVel=fast",
        "--json",
    ]);
    let v = r.json();
    assert_eq!(v["states"], serde_json::json!(["grasp", "tap", "touch"]));
    let p: Vec<f64> = v["probabilities"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    assert!((p.iter().sum::<f64>() - 1.0).abs() < 1e-12);
    assert!(
        p[0] > 0.9,
        "a fast hand means a grasp in the simulated world: {p:?}"
    );
    let r = ws.expect(
        &[
            "query",
            "--network",
            "affordances.nope",
            "--target",
            "Action",
        ],
        2,
    );
    assert!(r.stderr.contains("nope"), "{}", r.stderr);
}

#[test]
fn birl_on_the_recycling_files_recovers_the_papers_learned2_column() {
    let ws = Ws::new("version: 1\nseed: 1\nstages: {}\n");
    let mdp = repo("irl/examples/birl/recycling_mdp.json");
    let demo2 = repo("irl/examples/birl/recycling_demo2.json");
    let v = ws
        .ok(&["birl", "--mdp", &mdp, "--demos", &demo2, "--json"])
        .json();
    // Table I, Learned2, in state order (E,E) .. (ball,ball), INV: states 1..15 are scored.
    let learned2 = [
        "TcR", "GrR", "TpR", "TcL", "TcL", "TcL", "TcL", "GrL", "GrL", "GrL", "GrL", "TpL", "TpL",
        "TpL", "TpL",
    ];
    let actions = ["TcL", "TcR", "TpL", "TpR", "GrL", "GrR"];
    let policy = v["policy"].as_array().unwrap();
    assert_eq!(policy.len(), 17);
    for (i, want) in learned2.iter().enumerate() {
        let got = policy[i + 1].as_u64().unwrap() as usize;
        assert_eq!(actions[got], *want, "state {}: {v}", i + 1);
    }
    assert!(v["acceptance_rate"].as_f64().unwrap() > 0.0);
    assert_eq!(v["map_reward"].as_array().unwrap().len(), 17);
}

#[test]
fn birl_input_errors_name_the_file_and_the_pair() {
    let ws = Ws::new("version: 1\nseed: 1\nstages: {}\n");
    let mdp = repo("irl/examples/birl/recycling_mdp.json");
    ws.write("bad.json", "[[1, 0], [2, 9]]");
    let r = ws.expect(&["birl", "--mdp", &mdp, "--demos", "bad.json"], 2);
    assert!(
        r.stderr.contains("bad.json") && r.stderr.contains("pair 1") && r.stderr.contains("9"),
        "{}",
        r.stderr
    );
    ws.write("mdp.json", r#"{"p": [[[0.5, 0.4]], [[1.0, 0.0]]]}"#);
    ws.write("d.json", "[[0, 0]]");
    let r = ws.expect(&["birl", "--mdp", "mdp.json", "--demos", "d.json"], 2);
    assert!(r.stderr.contains("mdp.json"), "{}", r.stderr);
}
