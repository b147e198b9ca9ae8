//! The crate against an implementation it shares nothing with: `reference/policywalk.py`, a
//! numpy PolicyWalk written from docs/modelling.md section 5. The two cannot follow the same
//! chain (other random streams), so what is compared is what both must get right: the
//! distribution a long chain samples (against the posterior enumerated over the whole grid,
//! the truth for both) and the likelihood of a reward (the numpy code evaluated at the MAP
//! reward of the Rust sampler on the recycling MDP, and both chains' MAP policies on Demo1).

use crate::sampler::{exact_posterior, grid_index, tiny_mdp, total_variation};
use irl::{BirlConfig, policy_walk};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde_json::{Value, json};
use std::path::{Path, PathBuf};
use std::process::Command;

fn script() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../reference/policywalk.py")
}

/// The reference's JSON answer for `mdp` and `demos` written to a temporary directory.
fn reference(python: &str, mdp: &Value, demos: &[(usize, usize)], extra: &[&str]) -> Value {
    let dir = tempfile::tempdir().unwrap();
    let (mdp_path, demos_path) = (dir.path().join("mdp.json"), dir.path().join("demos.json"));
    std::fs::write(&mdp_path, mdp.to_string()).unwrap();
    std::fs::write(&demos_path, json!(demos).to_string()).unwrap();
    let out = Command::new(python)
        .arg(script())
        .args([&mdp_path, &demos_path])
        .args(extra)
        .output()
        .expect("python3 runs");
    assert!(
        out.status.success(),
        "reference/policywalk.py failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("the reference writes JSON")
}

fn numbers(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

#[test]
#[ignore = "needs python3 with numpy (python3 -m pip install -r reference/requirements.txt)"]
fn numpy_reference_samples_the_enumerated_posterior_like_the_crate() {
    let Some(python) = testsupport::prerequisite::python3_with(&["numpy"]) else {
        return;
    };
    let mdp = tiny_mdp();
    let demos = [(0, 1), (0, 1), (1, 0), (2, 1), (1, 1)];
    let (eta, delta, steps, burn_in) = (3.0, 1.0, 40_000, 1_000);
    let values = [-1.0, 0.0, 1.0];
    let exact = exact_posterior(&mdp, &demos, eta, &values);
    // The posterior is far from flat, so a sampler of the wrong target cannot pass the bound.
    let flat = vec![1.0 / exact.len() as f64; exact.len()];
    assert!(total_variation(&exact, &flat) > 0.3);

    let file = json!({"p": mdp.to_nested(), "gamma": 0.8, "eta": eta, "rmax": 1.0,
        "delta": delta, "steps": steps, "burn_in": burn_in, "seed": 11});
    let numpy = reference(python, &file, &demos, &["--visits"]);
    assert_eq!(numbers(&numpy["grid_values"]), values);
    let visits = numbers(&numpy["visits"]);
    let total: f64 = visits.iter().sum();
    assert_eq!(total as usize, steps - burn_in);
    let numpy_freq: Vec<f64> = visits.iter().map(|c| c / total).collect();

    let cfg = BirlConfig {
        eta,
        delta,
        steps,
        burn_in,
        keep_samples: true,
        ..BirlConfig::default()
    };
    let rust = policy_walk(&mdp, &demos, &cfg, &mut ChaCha8Rng::seed_from_u64(11)).unwrap();
    let mut rust_freq = vec![0.0; exact.len()];
    for r in rust.samples.as_ref().unwrap().iter() {
        rust_freq[grid_index(r, &values)] += 1.0 / (steps - burn_in) as f64;
    }
    let (tv_numpy, tv_rust) = (
        total_variation(&numpy_freq, &exact),
        total_variation(&rust_freq, &exact),
    );
    println!("27 grid points, {steps} steps: TV numpy {tv_numpy:.4}, TV crate {tv_rust:.4}");
    assert!(
        tv_numpy < 0.04,
        "numpy reference: total variation {tv_numpy}"
    );
    assert!(tv_rust < 0.04, "crate: total variation {tv_rust}");
    // Both MAPs are the most likely grid point.
    let best = exact.iter().copied().fold(0.0, f64::max);
    for map in [numbers(&numpy["map_reward"]), rust.map_reward.clone()] {
        let p = exact[grid_index(&map, &values)];
        assert!(
            (p - best).abs() <= 1e-9 * best,
            "MAP {map:?}: {p} against {best}"
        );
    }
}

#[test]
#[ignore = "needs python3 with numpy (python3 -m pip install -r reference/requirements.txt)"]
fn numpy_reference_agrees_on_the_recycling_likelihood_and_policy() {
    let Some(python) = testsupport::prerequisite::python3_with(&["numpy"]) else {
        return;
    };
    let examples = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/birl");
    let report = irl::io::run_files(
        &examples.join("recycling_mdp.json"),
        &examples.join("recycling_demo1.json"),
    )
    .unwrap();
    let file: Value = serde_json::from_str(
        &std::fs::read_to_string(examples.join("recycling_mdp.json")).unwrap(),
    )
    .unwrap();
    let demos: Vec<(usize, usize)> = serde_json::from_str(
        &std::fs::read_to_string(examples.join("recycling_demo1.json")).unwrap(),
    )
    .unwrap();

    // The likelihood of the crate's MAP reward, computed by numpy from scratch.
    let dir = tempfile::tempdir().unwrap();
    let reward = dir.path().join("reward.json");
    std::fs::write(&reward, json!(report.map_reward).to_string()).unwrap();
    let at = reference(
        python,
        &file,
        &demos,
        &["--likelihood-at", reward.to_str().unwrap()],
    );
    let ll = at["log_likelihood"].as_f64().unwrap();
    assert!(
        (ll - report.log_likelihood).abs() <= 1e-9 * report.log_likelihood.abs(),
        "numpy {ll} against the crate's {}",
        report.log_likelihood
    );
    let policy: Vec<usize> = at["policy"]
        .as_array()
        .unwrap()
        .iter()
        .map(|a| a.as_u64().unwrap() as usize)
        .collect();
    assert_eq!(
        policy, report.policy,
        "greedy policy of the crate's MAP reward"
    );

    // Its own chain (another stream, the file's settings) recovers Demo1's action wherever
    // Demo1 demonstrates one, as the crate's does.
    let chain = reference(python, &file, &demos, &[]);
    let numpy_policy = chain["policy"].as_array().unwrap();
    for &(x, _) in &demos {
        let sets: Vec<usize> = demos
            .iter()
            .filter(|(y, _)| *y == x)
            .map(|(_, b)| *b)
            .collect();
        let got = numpy_policy[x].as_u64().unwrap() as usize;
        assert!(
            sets.contains(&got),
            "state {x}: numpy chose {got}, Demo1 shows {sets:?}"
        );
        assert!(
            sets.contains(&report.policy[x]),
            "state {x}: crate chose {}",
            report.policy[x]
        );
    }
}
