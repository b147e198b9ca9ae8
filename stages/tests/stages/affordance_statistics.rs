//! Statistical checks of the affordance stages over many seeds (release only: run with
//! `cargo test -p stages --release --test stages affordance_statistics:: -- --nocapture` to see the
//! figures). The chain is the one of `examples/affordances.yaml` with its stage names, so
//! seed 2007 is the example pipeline's default run.
//!
//! * colour is isolated in the learned network for at least 95 % of seeds;
//! * the learned network predicts the simulator's outcome frequencies within sampling error;
//! * recognition from the robot's own view is at least 95 % correct;
//! * from the external view, the defaults put every action's error in 10–15 %.

use crate::affordance_common::{Chain, errors, out, run};
use serde_json::json;
use stages::affordance::{discretize, simulate};

const DEFAULT_SEED: u64 = 2007;

fn text(b: &[u8]) -> &str {
    std::str::from_utf8(b).unwrap()
}

#[test]
#[cfg_attr(debug_assertions, ignore = "statistical; run with --release")]
fn colour_is_isolated_for_at_least_95_percent_of_seeds() {
    let seeds: Vec<u64> = (1..=40).collect();
    let mut isolated = 0;
    let mut not = Vec::new();
    for &s in &seeds {
        let c = Chain::new(s, json!({}));
        if c.learned.metrics["color_isolated"] == 1.0 {
            isolated += 1;
        } else {
            not.push(s);
        }
    }
    println!(
        "Color isolated in the MCMC MAP network for {isolated}/{} seeds (not: {not:?})",
        seeds.len()
    );
    assert!(
        isolated * 100 >= 95 * seeds.len(),
        "{isolated}/{}",
        seeds.len()
    );
}

/// The network's P(effects | action, shape, size) against the frequencies of 20,000 fresh
/// simulated trials discretized with the robot's clusters (the simulator's truth, up to a
/// small sampling error of its own). The network saw only the robot's 254 trials, so its
/// estimate for a cell with `n` training trials carries a sampling error of about
/// sqrt(p (1 - p) / n). Two checks:
///
/// * every effect marginal of every cell with at least 8 training trials: the standardised
///   differences look like sampling error (mean square at most 1.5; at most 5 % beyond 3
///   standard errors, the excess being where the learned structure pools cells);
/// * for the record (printed, not asserted): the total variation of each cell's joint effect
///   distribution from the truth, for the network and for the raw frequencies of the same
///   254 training trials. The learned structures pool cells (e.g. a tap's ObjVel given only
///   the action and ObjHandVel), so the joint is coarser than the raw counts.
///
/// `AFF_LEARN='{"structure": "S1"}'` runs the same check with other learn params.
#[test]
#[cfg_attr(debug_assertions, ignore = "statistical; run with --release")]
fn the_network_predicts_the_simulators_frequencies_within_sampling_error() {
    let mut z2 = Vec::new();
    let mut worst = (0.0, String::new());
    let (mut tv_net, mut tv_raw, mut weight) = (0.0, 0.0, 0.0);
    let params: serde_json::Value = std::env::var("AFF_LEARN")
        .map(|v| serde_json::from_str(&v).unwrap())
        .unwrap_or(json!({}));
    for s in [1u64, 2, 3, 4, 5] {
        let c = Chain::new(s, params.clone());
        let fresh = out(
            &run(
                &simulate::SimulateTrials,
                1000 + s,
                json!({"trials": 20000}),
                &[("world", c.world.clone())],
            ),
            "trials",
        );
        let fresh_discrete = out(
            &run(
                &discretize::Discretize,
                0,
                json!({}),
                &[("trials", fresh), ("clusters", c.clusters.clone())],
            ),
            "trials",
        );
        let net = c.network_parsed();
        let tree = bayesnet::JunctionTree::compile(&net).unwrap();
        let vars = net.variables().to_vec();
        let read = |t: &[u8]| {
            bayesnet::Dataset::from_delimited(
                text(t),
                &bayesnet::ReadOptions {
                    skip_columns: vec!["Exp".into()],
                    states: Some(vars.clone()),
                    ..Default::default()
                },
            )
            .unwrap()
        };
        let train = read(&c.discrete);
        let big = read(&fresh_discrete);
        let idx = |n: &str| net.var_index(n).unwrap();
        let (a, sh, sz) = (idx("Action"), idx("Shape"), idx("Size"));
        let effects: Vec<usize> = ["ObjVel", "ObjHandVel", "HandVel", "Contact"]
            .iter()
            .map(|e| idx(e))
            .collect();
        let tuple = |d: &bayesnet::Dataset, r: usize| {
            effects
                .iter()
                .fold(0, |acc, &e| acc * vars[e].cardinality() + d.value(r, e))
        };
        let n_tuples: usize = effects.iter().map(|&e| vars[e].cardinality()).product();
        for (ai, shi, szi) in
            (0..3).flat_map(|x| (0..2).flat_map(move |y| (0..3).map(move |z| (x, y, z))))
        {
            let cell = |d: &bayesnet::Dataset| -> Vec<usize> {
                (0..d.n_rows())
                    .filter(|&r| {
                        d.value(r, a) == ai && d.value(r, sh) == shi && d.value(r, sz) == szi
                    })
                    .collect()
            };
            let train_rows = cell(&train);
            let big_rows = cell(&big);
            let n_train = train_rows.len();
            if n_train < 8 || big_rows.len() < 200 {
                continue;
            }
            let ev = bayesnet::Evidence::from_indices(&[(a, ai), (sh, shi), (sz, szi)]).unwrap();
            let name = format!(
                "{} {} {}",
                vars[a].states[ai], vars[sz].states[szi], vars[sh].states[shi]
            );
            // Marginals.
            for &e in &effects {
                let p = tree.posterior(&ev, e).unwrap();
                for (k, state) in vars[e].states.iter().enumerate() {
                    let f = big_rows.iter().filter(|&&r| big.value(r, e) == k).count() as f64
                        / big_rows.len() as f64;
                    // Floored at one trial's worth of probability for never/always-seen states.
                    let q = f.clamp(1.0 / n_train as f64, 1.0 - 1.0 / n_train as f64);
                    let se = (q * (1.0 - q) / n_train as f64).sqrt();
                    let z = (p[k] - f) / se;
                    z2.push(z * z);
                    if z.abs() > worst.0 {
                        worst = (
                            z.abs(),
                            format!(
                                "seed {s}, {name}, P({}={state}): network {:.3}, simulator {f:.3}, n_train {n_train}",
                                vars[e].name, p[k]
                            ),
                        );
                    }
                }
            }
            // Joint effect tuples.
            let joint = tree.joint(&ev, &effects).unwrap();
            let mut f_big = vec![0.0; n_tuples];
            for &r in &big_rows {
                f_big[tuple(&big, r)] += 1.0 / big_rows.len() as f64;
            }
            let mut f_train = vec![0.0; n_tuples];
            for &r in &train_rows {
                f_train[tuple(&train, r)] += 1.0 / n_train as f64;
            }
            let tv = |p: &[f64]| {
                0.5 * p
                    .iter()
                    .zip(&f_big)
                    .map(|(x, y)| (x - y).abs())
                    .sum::<f64>()
            };
            tv_net += n_train as f64 * tv(&joint);
            tv_raw += n_train as f64 * tv(&f_train);
            weight += n_train as f64;
        }
    }
    let n = z2.len() as f64;
    let mean_sq = z2.iter().sum::<f64>() / n;
    let within3 = z2.iter().filter(|&&v| v <= 9.0).count() as f64 / n;
    let (tv_net, tv_raw) = (tv_net / weight, tv_raw / weight);
    println!(
        "{} effect probabilities compared: mean squared z {mean_sq:.2}, within 3 standard errors {:.1} %; worst |z| {:.2} ({})",
        z2.len(),
        100.0 * within3,
        worst.0,
        worst.1
    );
    println!(
        "joint effect tuples per cell, total variation from the simulator: network {tv_net:.3}, raw training frequencies {tv_raw:.3}"
    );
    assert!(mean_sq <= 1.5, "mean squared z {mean_sq}");
    assert!(within3 >= 0.95, "within 3 se: {within3}");
}

#[test]
#[cfg_attr(debug_assertions, ignore = "statistical; run with --release")]
fn own_view_recognition_is_at_least_95_percent_correct() {
    let mut worst: f64 = 0.0;
    for s in (1..=20).chain([DEFAULT_SEED]) {
        let c = Chain::new(s, json!({}));
        let o = c.recognition(s, json!({"demonstrations_per_action": 20}));
        for (cond, ev, action, e) in errors(&o) {
            if cond == "own_view_loo" {
                assert!(e <= 0.05, "seed {s}, {ev}, {action}: error {e}");
                worst = worst.max(e);
            }
        }
    }
    println!(
        "own view, leave-one-out, 21 robots: worst error of any action {:.1} %",
        100.0 * worst
    );
}

#[test]
#[cfg_attr(debug_assertions, ignore = "statistical; run with --release")]
fn external_view_errors_lie_in_the_papers_band() {
    let band = |e: f64| (0.10..=0.15).contains(&e);
    // The default run.
    let c = Chain::new(DEFAULT_SEED, json!({}));
    let o = c.recognition(DEFAULT_SEED, json!({}));
    let mut default_line = Vec::new();
    for (cond, ev, action, e) in errors(&o) {
        if cond == "external_view" {
            default_line.push(format!("{ev} {action} {:.1} %", 100.0 * e));
            if ev == "effects" || ev == "effects_and_object" {
                assert!(band(e), "default seed, {ev}, {action}: {e}");
            }
        }
    }
    println!("default seed {DEFAULT_SEED}: {}", default_line.join(", "));

    // Across seeds: how many robots land in the band, per action and for all three.
    let seeds: Vec<u64> = (1..=20).collect();
    let mut per: std::collections::BTreeMap<(String, String), (usize, f64)> = Default::default();
    let mut all: std::collections::BTreeMap<String, usize> = Default::default();
    for &s in &seeds {
        let c = Chain::new(s, json!({}));
        let o = c.recognition(s, json!({}));
        let mut ok: std::collections::BTreeMap<String, bool> = Default::default();
        for (cond, ev, action, e) in errors(&o) {
            if cond != "external_view" {
                continue;
            }
            let entry = per.entry((ev.clone(), action)).or_default();
            entry.0 += band(e) as usize;
            entry.1 += e / seeds.len() as f64;
            *ok.entry(ev).or_insert(true) &= band(e);
        }
        for (ev, good) in ok {
            *all.entry(ev).or_default() += good as usize;
        }
    }
    for ((ev, action), (k, mean)) in &per {
        println!(
            "{ev:>20} {action:>6}: mean {:.1} %, in 10–15 % for {k}/{} seeds",
            100.0 * mean,
            seeds.len()
        );
        assert!(band(*mean), "{ev} {action}: mean over seeds {mean}");
        assert!(
            *k * 10 >= 6 * seeds.len(),
            "{ev} {action}: {k}/{}",
            seeds.len()
        );
    }
    for (ev, k) in &all {
        println!(
            "{ev:>20}: all three actions in the band for {k}/{} seeds",
            seeds.len()
        );
    }
}
