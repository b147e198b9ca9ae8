//! `pipeline learn` on the real binary: rows sampled from a known network are written to a
//! CSV file, the command learns a network from it, and the BIF it writes is compared with
//! the network that generated the rows (structural Hamming distance of the CPDAGs, i.e. up
//! to Markov equivalence, which is all that data can tell). Bad inputs get messages naming
//! the file, line and column.

use crate::common::{Ws, workspace};
use bayesnet::{Dag, Delimiter, Network};
use rand::SeedableRng;

fn repo(rel: &str) -> String {
    format!("{}/{rel}", env!("CARGO_MANIFEST_DIR"))
}

/// `rows` observations of the fixture network `name`, written to `FILE.csv` in the
/// workspace; returns the true network.
fn sample_to_csv(ws: &Ws, name: &str, rows: usize, seed: u64) -> Network {
    let net = Network::from_path(repo(&format!("bayesnet/fixtures/{name}.bif"))).unwrap();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let data = net.sample(rows, &mut rng);
    ws.write(&format!("{name}.csv"), &data.to_delimited(Delimiter::Comma));
    net
}

/// The learned graph in the true network's variable order.
fn learned_dag(ws: &Ws, file: &str, truth: &Network) -> Dag {
    let learned = Network::from_path(ws.file(file)).unwrap();
    let arcs: Vec<(String, String)> = learned.dag().to_named_arcs(learned.variables());
    let names: Vec<&str> = truth.variables().iter().map(|v| v.name.as_str()).collect();
    let idx = |n: &str| names.iter().position(|m| *m == n).unwrap();
    let arcs: Vec<(usize, usize)> = arcs.iter().map(|(a, b)| (idx(a), idx(b))).collect();
    Dag::from_arcs(names.len(), &arcs).unwrap()
}

#[test]
fn every_method_recovers_a_small_network_from_its_samples() {
    let ws = workspace("version: 1\nseed: 1\nstages: {}\n");
    let truth = sample_to_csv(&ws, "cancer", 20_000, 7);
    for (method, extra) in [
        ("hc", vec![]),
        ("tabu", vec![]),
        (
            "mcmc",
            vec!["--steps", "3000", "--burn-in", "500", "--seed", "3"],
        ),
    ] {
        let out = format!("{method}.bif");
        let mut args = vec![
            "learn",
            "--data",
            "cancer.csv",
            "--method",
            method,
            "-o",
            &out,
        ];
        args.extend(extra);
        let r = ws.ok(&args);
        assert!(r.stdout.contains(&format!("wrote {out}")), "{}", r.stdout);
        let dag = learned_dag(&ws, &out, &truth);
        let shd = dag.cpdag_shd(truth.dag()).unwrap();
        // Plain greedy climbing stops in a local optimum on these rows (measured: CPDAG SHD
        // 5, Pollution and Smoker oriented away from Cancer); tabu search and MCMC find the
        // true equivalence class.
        let bound = if method == "hc" { 5 } else { 0 };
        assert!(
            shd <= bound,
            "{method}: SHD {shd}; learned {:?}, true {:?}",
            dag.arcs(),
            truth.dag().arcs()
        );
    }
}

#[test]
fn every_score_is_accepted_and_the_summary_is_json_with_global_json() {
    let ws = workspace("version: 1\nseed: 1\nstages: {}\n");
    let truth = sample_to_csv(&ws, "cancer", 20_000, 11);
    for score in ["bdeu", "bic", "k2"] {
        let out = format!("{score}.bif");
        let r = ws.ok(&[
            "--json",
            "learn",
            "--data",
            "cancer.csv",
            "--method",
            "tabu",
            "--score",
            score,
            "-o",
            &out,
        ]);
        let v = r.json();
        assert_eq!(v["score"], score);
        assert_eq!(v["rows"], 20_000);
        assert!(v["score_value"].as_f64().unwrap() < 0.0, "{v}");
        let dag = learned_dag(&ws, &out, &truth);
        // Every score must find every true adjacency. The orientation is not asserted here
        // (the methods test does that for BDeu): on these rows Pollution's effect on Cancer
        // is weak, and tabu with K2 (not score-equivalent), and with BDeu on this sample,
        // stops with Pollution and Smoker below Cancer plus an arc between them (measured:
        // CPDAG SHD 5); BIC finds the truth.
        let learned = dag.arcs();
        for (a, b) in truth.dag().arcs() {
            assert!(
                learned.contains(&(a, b)) || learned.contains(&(b, a)),
                "{score}: true adjacency {a}-{b} missing from {learned:?}"
            );
        }
        assert!(
            learned.len() <= truth.dag().arcs().len() + 1,
            "{score}: {learned:?}"
        );
        let shd = dag.cpdag_shd(truth.dag()).unwrap();
        let bound = if score == "bic" { 0 } else { 5 };
        assert!(shd <= bound, "{score}: SHD {shd}, {learned:?}");
    }
    let r = ws.run(&[
        "learn",
        "--data",
        "cancer.csv",
        "--score",
        "aic",
        "-o",
        "x.bif",
    ]);
    assert_eq!(r.code, 2);
    assert!(
        r.stderr.contains("bdeu") && r.stderr.contains("k2"),
        "{}",
        r.stderr
    );
}

#[test]
fn an_existing_output_is_kept_without_force_and_replaced_with_it() {
    let ws = workspace("version: 1\nseed: 1\nstages: {}\n");
    ws.write("d.csv", "A,B\nx,u\ny,v\nx,u\ny,v\n");
    ws.write("out.bif", "mine\n");
    let r = ws.expect(&["learn", "--data", "d.csv", "-o", "out.bif"], 2);
    assert!(
        r.stderr.contains("out.bif") && r.stderr.contains("--force"),
        "{}",
        r.stderr
    );
    assert_eq!(ws.read("out.bif"), "mine\n", "left untouched");
    ws.ok(&["learn", "--data", "d.csv", "-o", "out.bif", "--force"]);
    let net = Network::from_path(ws.file("out.bif")).unwrap();
    assert_eq!(net.n_vars(), 2);
    // No temporary file is left beside it.
    let names: Vec<String> = std::fs::read_dir(ws.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert!(!names.iter().any(|n| n.ends_with(".tmp")), "{names:?}");
}

#[test]
fn bad_data_is_named_by_file_line_and_column() {
    let ws = workspace("version: 1\nseed: 1\nstages: {}\n");
    let cases: Vec<(&str, String, Vec<&str>)> = vec![
        (
            "ragged.csv",
            "A,B,C\nx,u,p\ny,v\n".to_string(),
            vec![
                "ragged.csv",
                "line 3",
                "2 fields",
                "3 columns",
                "column 3 ('C')",
            ],
        ),
        (
            "long.csv",
            "A,B\nx,u\ny,v,w\n".to_string(),
            vec!["long.csv", "line 3", "column 3"],
        ),
        (
            "hole.csv",
            "A,B\nx,u\ny,\n".to_string(),
            vec!["hole.csv", "line 3", "column 2 ('B') is empty"],
        ),
        (
            "header.csv",
            "A,,C\nx,u,p\n".to_string(),
            vec!["header.csv", "line 1", "header column 2 has an empty name"],
        ),
        (
            "states.csv",
            {
                let mut s = String::from("A,B\n");
                for i in 0..300 {
                    s.push_str(&format!("s{i},u\n"));
                }
                s
            },
            vec![
                "states.csv",
                "column 1 ('A')",
                "300 distinct values",
                "at most 255",
            ],
        ),
        (
            "empty.csv",
            "A,B\n".to_string(),
            vec!["empty.csv", "'A'", "no values"],
        ),
    ];
    for (file, text, needles) in cases {
        ws.write(file, &text);
        let r = ws.expect(&["learn", "--data", file, "-o", "o.bif"], 2);
        for n in needles {
            assert!(r.stderr.contains(n), "{file}: `{n}` not in: {}", r.stderr);
        }
        assert!(!r.stderr.contains("panicked"), "{}", r.stderr);
        assert!(!ws.file("o.bif").exists(), "{file}: nothing written");
    }
    let r = ws.expect(&["learn", "--data", "missing.csv", "-o", "o.bif"], 2);
    assert!(r.stderr.contains("missing.csv"), "{}", r.stderr);
}
