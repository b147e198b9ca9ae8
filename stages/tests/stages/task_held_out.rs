//! `held_out` through the stage API on the model of S1 fitted to the Baltazar counts: the
//! subsets are every subset or distinct draws; every count equals the one recomputed here by
//! plain BIRL (no shared chains) on the reduced demonstration, on both the extracted model
//! and the model without affordances; sizes beyond the demonstration are refused.

use crate::task_common::*;
use engine::base::seed::derive;
use engine::kind::testing::run_kind;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde_json::json;
use stages::task::common::{BirlSettings, learn, mdp_of, own_and_derived_seeds};
use stages::task::held_out::{HeldOut, HeldOutSummary, subsets_of};
use taskmodel::{TransitionTensor, uniform_outcome_model};

#[test]
fn subsets_are_all_of_them_or_distinct_draws() {
    let states = [3, 5, 8, 9, 12];
    let all = subsets_of(&states, 2, 10, 7);
    assert_eq!(all.len(), 10);
    assert_eq!(all[0], vec![3, 5]);
    assert_eq!(all[9], vec![9, 12]);
    assert_eq!(subsets_of(&states, 0, 1, 7), vec![Vec::<usize>::new()]);
    assert!(subsets_of(&states, 6, 1, 7).is_empty());
    let drawn = subsets_of(&states, 2, 4, 7);
    assert_eq!(drawn.len(), 4);
    for (i, s) in drawn.iter().enumerate() {
        assert_eq!(s.len(), 2);
        assert!(s[0] < s[1] && states.contains(&s[0]) && states.contains(&s[1]));
        assert!(!drawn[..i].contains(s), "{drawn:?}");
    }
    assert_eq!(drawn, subsets_of(&states, 2, 4, 7));
}

#[test]
fn counts_are_plain_birl_on_the_reduced_demonstration() {
    let tensor = s1_tensor_json();
    let params = json!({"eta": 3, "steps": 400, "refine_map": true,
                        "sizes": [0, 2], "subsets": 3, "seeds": 2});
    let out = run_kind(&HeldOut, 21, &params, &learning_inputs(&tensor)).unwrap();
    let s: HeldOutSummary = serde_json::from_slice(&out.outputs["summary"]).unwrap();
    let (task, demos) = (task(), demos());
    let truth = demos.optimal_sets();
    let pairs = demos.pairs("Demo1").unwrap();
    let mut states: Vec<usize> = pairs.iter().map(|p| p.0).collect();
    states.sort_unstable();
    states.dedup();
    let extracted = TransitionTensor::from_json(std::str::from_utf8(&tensor).unwrap()).unwrap();
    let settings = BirlSettings {
        eta: 3.0,
        steps: 400,
        refine_map: true,
        ..BirlSettings::default()
    };
    let seeds = own_and_derived_seeds(21, 2)[1..].to_vec();
    assert_eq!(s.results.len(), 4);
    for (r, model) in s.results.iter().zip([
        &extracted,
        &extracted,
        &uniform_outcome_model(&task),
        &uniform_outcome_model(&task),
    ]) {
        let mdp = mdp_of(model, 0.9).unwrap();
        let subsets = subsets_of(
            &states,
            r.size,
            3,
            derive(21, &format!("subsets of {}", r.size)),
        );
        let (mut ok, mut scored, mut rest) = (0, 0, 0);
        for left in &subsets {
            let kept: Vec<_> = pairs
                .iter()
                .copied()
                .filter(|p| !left.contains(&p.0))
                .collect();
            for &seed in &seeds {
                let l = learn(
                    &mdp,
                    &kept,
                    &settings,
                    1e-6,
                    &mut ChaCha8Rng::seed_from_u64(seed),
                )
                .unwrap();
                for &x in left {
                    scored += 1;
                    ok += usize::from(truth.contains(x, l.policy[x]));
                }
                rest += usize::from(
                    states
                        .iter()
                        .filter(|x| !left.contains(x))
                        .all(|&x| truth.contains(x, l.policy[x])),
                );
            }
        }
        assert_eq!(r.runs, subsets.len() * seeds.len(), "{r:?}");
        assert_eq!(
            (r.left_out_optimal, r.left_out_scored),
            (ok, scored),
            "{r:?}"
        );
        assert_eq!(r.runs_rest_optimal, rest, "{r:?}");
        assert_eq!(r.left_out_scored, r.size * r.runs);
    }
    assert_eq!(s.results[0].model, "affordances");
    assert_eq!(s.results[2].model, "uniform");
    let md = std::str::from_utf8(&out.outputs["markdown"]).unwrap();
    assert!(md.contains("no affordances (uniform)"), "{md}");
    let e = run_kind(
        &HeldOut,
        1,
        &json!({"sizes": [16]}),
        &learning_inputs(&tensor),
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("16 states cannot be left out"), "{e}");
}
