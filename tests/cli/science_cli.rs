//! End-to-end tests of the science subcommands of the real binary: `pipeline query` (exact
//! inference on a BIF file or on a network artifact of a pipeline) and `pipeline birl` (BIRL
//! on MDP and demonstration files).

use crate::common::workspace;

fn repo(rel: &str) -> String {
    format!("{}/{rel}", env!("CARGO_MANIFEST_DIR"))
}

#[test]
fn query_on_a_bif_file_prints_the_posterior_and_log_evidence() {
    let ws = workspace("version: 1\nseed: 1\nstages: {}\n");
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
    let ws = workspace("version: 1\nseed: 1\nstages: {}\n");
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
    let ws = workspace(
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
    let ws = workspace("version: 1\nseed: 1\nstages: {}\n");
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
    let ws = workspace("version: 1\nseed: 1\nstages: {}\n");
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

#[test]
fn birl_gives_the_posterior_mean_and_writes_the_samples_on_request() {
    let ws = workspace("version: 1\nseed: 1\nstages: {}\n");
    let mdp = std::fs::read_to_string(repo("irl/examples/birl/recycling_mdp.json")).unwrap();
    let demo1 = repo("irl/examples/birl/recycling_demo1.json");
    // The paper writes the tensor P: the same file with `P` gives the same report.
    let upper = mdp.replacen("\"p\":", "\"P\":", 1).replacen(
        "\"steps\": 3000",
        "\"steps\": 3000, \"burn_in\": 1000",
        1,
    );
    assert_ne!(upper, mdp);
    ws.write("upper.json", &upper);
    let v = ws
        .ok(&[
            "birl",
            "--mdp",
            "upper.json",
            "--demos",
            &demo1,
            "--samples",
            "out/samples.csv",
            "--json",
        ])
        .json();
    let mean: Vec<f64> = v["posterior_mean"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    assert_eq!(mean.len(), 17);
    assert_eq!(v["burn_in"], 1000);
    let csv = ws.read("out/samples.csv");
    let lines: Vec<&str> = csv.lines().collect();
    assert_eq!(lines.len(), 1 + 2000, "header + the proposals past burn-in");
    // State names with commas are quoted (RFC 4180).
    assert!(
        lines[0].starts_with(r#"proposal,"(E, E)","(E, Ball)""#),
        "{}",
        lines[0]
    );
    assert!(lines[0].ends_with(",INV"), "{}", lines[0]);
    assert!(lines[1].starts_with("1001,"), "{}", lines[1]);
    // The reported mean is the mean of the written samples.
    for x in [1, 5, 16] {
        let sum: f64 = lines[1..]
            .iter()
            .map(|l| l.split(',').nth(x + 1).unwrap().parse::<f64>().unwrap())
            .sum();
        assert!((sum / 2000.0 - mean[x]).abs() < 1e-9, "state {x}");
    }
    let text = ws
        .ok(&["birl", "--mdp", "upper.json", "--demos", &demo1])
        .stdout;
    assert!(
        text.contains("posterior mean over the 2000 proposals past burn-in 1000"),
        "{text}"
    );

    ws.write(
        "both.json",
        &mdp.replacen("\"p\":", "\"P\": [[[1]]], \"p\":", 1),
    );
    let r = ws.expect(&["birl", "--mdp", "both.json", "--demos", &demo1], 2);
    assert!(
        r.stderr
            .contains("both.json: P: the transition tensor is given twice"),
        "{}",
        r.stderr
    );
    let r = ws.expect(
        &[
            "birl",
            "--mdp",
            "upper.json",
            "--demos",
            &demo1,
            "--samples",
            "upper.json/x.csv",
        ],
        2,
    );
    assert!(
        r.stderr
            .contains("--samples upper.json/x.csv: cannot write"),
        "{}",
        r.stderr
    );
}

#[test]
fn query_batch_answers_every_query_as_one_json_line_in_order() {
    let ws = workspace("version: 1\nseed: 1\nstages: {}\n");
    let asia = repo("bayesnet/fixtures/asia.bif");
    ws.write(
        "q.json",
        r#"[{"target": "lung", "evidence": {"smoke": "yes"}},
            {"target": "tub", "evidence": {"asia": "yes"}},
            {"target": "either"},
            {"target": "smoke", "evidence": {"smoke": "no", "asia": "no"}}]"#,
    );
    let q = ws.file("q.json");
    let r = ws.ok(&["query", "--network", &asia, "--batch", q.to_str().unwrap()]);
    let lines: Vec<serde_json::Value> = r
        .stdout
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines.len(), 4, "{}", r.stdout);
    // Straight from asia's CPTs: P(lung | smoke=yes) = 0.1, P(tub | asia=yes) = 0.05,
    // P(either=yes) = 1 - (1 - 0.055) (1 - 0.0104), P(asia=no, smoke=no) = 0.99 * 0.5.
    let expect = [
        ("lung", 0.1, 0.5f64.ln()),
        ("tub", 0.05, 0.01f64.ln()),
        ("either", 1.0 - 0.945 * 0.9896, 0.0),
        ("smoke", 0.0, (0.99f64 * 0.5).ln()),
    ];
    for (line, (target, p0, le)) in lines.iter().zip(expect) {
        assert_eq!(line["target"], target);
        assert_eq!(line["states"], serde_json::json!(["yes", "no"]));
        let p = line["probabilities"].as_array().unwrap();
        assert!((p[0].as_f64().unwrap() - p0).abs() < 1e-12, "{line}");
        assert!(
            (p[1].as_f64().unwrap() - (1.0 - p0)).abs() < 1e-12,
            "{line}"
        );
        assert!(
            (line["log_evidence"].as_f64().unwrap() - le).abs() < 1e-12,
            "{line}"
        );
        assert_eq!(line.as_object().unwrap().len(), 4, "{line}");
    }
}

#[test]
fn query_batch_errors_name_the_query_and_field() {
    let ws = workspace("version: 1\nseed: 1\nstages: {}\n");
    let asia = repo("bayesnet/fixtures/asia.bif");
    let cases = [
        (
            r#"[{"target": "lung"}, {"target": "lung", "evidence": {"smoke": "often"}}]"#,
            &[
                "query 1, field evidence.smoke",
                "often",
                "valid states: yes, no",
            ][..],
        ),
        (
            r#"[{"target": "lungs"}]"#,
            &["query 0, field target", "unknown variable 'lungs'"][..],
        ),
        (
            r#"[{"evidence": {}}]"#,
            &["query 0: missing field \"target\""][..],
        ),
        (
            r#"[{"target": "lung", "evidnce": {}}]"#,
            &["query 0: unknown field \"evidnce\""][..],
        ),
        (r#"{"target": "lung"}"#, &["must be a JSON array"][..]),
        (r#"[{"target": "lung"}"#, &["q.json: JSON"][..]),
        (
            r#"[{"target": "asia"}, {"target": "lung", "evidence": {"either": "no", "lung": "yes"}}]"#,
            &["query 1", "probability zero", "either=no"][..],
        ),
    ];
    for (text, needles) in cases {
        ws.write("q.json", text);
        let q = ws.file("q.json");
        let r = ws.expect(
            &["query", "--network", &asia, "--batch", q.to_str().unwrap()],
            2,
        );
        for n in needles {
            assert!(r.stderr.contains(n), "{text}: want {n:?} in {}", r.stderr);
        }
        assert!(!r.stderr.contains("panicked"), "{}", r.stderr);
    }
    // The first, valid query of the impossible case was answered before the error.
    let r = ws.run(&[
        "query",
        "--network",
        &asia,
        "--batch",
        ws.file("q.json").to_str().unwrap(),
    ]);
    assert_eq!(r.stdout.lines().count(), 1, "{}", r.stdout);
    let r = ws.expect(&["query", "--network", &asia, "--batch", "no/such.json"], 2);
    assert!(r.stderr.contains("no/such.json"), "{}", r.stderr);
}
