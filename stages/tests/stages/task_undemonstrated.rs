//! `undemonstrated` through the stage API on the model of S1 fitted to the Baltazar counts:
//! every Demo1 state is left out once, with exactly its pairs removed; the reported
//! optimality and counts agree with the Demo1 sets; the model effects are the tensor's rows;
//! the learned action at the stage seed is what BIRL on the reduced demonstration gives.

use crate::task_common::*;
use engine::kind::testing::run_kind;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde_json::json;
use stages::task::common::{BirlSettings, learn, mdp_of};
use stages::task::undemonstrated::{Undemonstrated, UndemonstratedSummary};
use taskmodel::TransitionTensor;

#[test]
fn each_state_is_left_out_once_and_scored_against_demo1() {
    let tensor = s1_tensor_json();
    let params = json!({"eta": 3, "steps": 800, "refine_map": true, "seeds": 2});
    let out = run_kind(&Undemonstrated, 21, &params, &learning_inputs(&tensor)).unwrap();
    let s: UndemonstratedSummary = serde_json::from_slice(&out.outputs["summary"]).unwrap();
    let task = task();
    let demos = demos();
    let truth = demos.optimal_sets();
    let pairs = demos.pairs("Demo1").unwrap();
    assert_eq!(s.rows.len(), 15);
    let model = TransitionTensor::from_json(std::str::from_utf8(&tensor).unwrap()).unwrap();
    let mdp = mdp_of(&model, 0.9).unwrap();
    let settings = BirlSettings {
        eta: 3.0,
        steps: 800,
        refine_map: true,
        ..BirlSettings::default()
    };
    let mut last_objects = 2;
    for r in &s.rows {
        let x = task.parse_state(&r.state).unwrap();
        assert!(r.objects <= last_objects, "two-object states come first");
        last_objects = r.objects;
        assert_eq!(r.pairs_removed, pairs.iter().filter(|p| p.0 == x).count());
        let a = task.action_index(&r.learned).unwrap();
        assert_eq!(r.learned_optimal, truth.contains(x, a), "{}", r.state);
        let in_set: usize = r
            .learned_counts
            .iter()
            .filter(|(n, _)| truth.contains(x, task.action_index(n).unwrap()))
            .map(|(_, c)| c)
            .sum();
        assert_eq!(in_set, r.seeds_optimal);
        assert_eq!(r.learned_counts.values().sum::<usize>(), 2);
        let row = model.row(a, x);
        let total = r.effect.removed + r.effect.same + r.effect.invalid;
        assert!((total - 1.0).abs() < 1e-9, "{}: {total}", r.state);
        assert_eq!(r.effect.same, row[x], "{}", r.state);
        // The stage seed's learned action is BIRL's on Demo1 without this state's pairs.
        let kept: Vec<_> = pairs.iter().copied().filter(|p| p.0 != x).collect();
        let l = learn(
            &mdp,
            &kept,
            &settings,
            1e-6,
            &mut ChaCha8Rng::seed_from_u64(21),
        )
        .unwrap();
        assert_eq!(l.policy[x], a, "{}", r.state);
    }
    let md = std::str::from_utf8(&out.outputs["markdown"]).unwrap();
    assert!(
        md.contains("| (E, Ball)") && md.contains("Two-object states"),
        "{md}"
    );
    let again = run_kind(&Undemonstrated, 21, &params, &learning_inputs(&tensor)).unwrap();
    assert_eq!(again.outputs, out.outputs);
    let e = run_kind(
        &Undemonstrated,
        1,
        &json!({"demonstration": "Demo9"}),
        &learning_inputs(&tensor),
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("param `demonstration`") && e.contains("Demo9"),
        "{e}"
    );
}
