//! `table1` through the stage API: its claims re-checked against the demonstration table
//! and value iteration, determinism under the seed, and (release) the Table I targets over
//! 20 derived seeds on the model of docs/modelling.md §4.

use crate::task_common::*;
use engine::DecodeCache;
use engine::kind::testing::{run_kind, run_kind_with_cache};
use serde_json::json;
use stages::task::table1::{Table1, Table1Summary};

fn run(params: serde_json::Value, seed: u64, tensor: &[u8]) -> engine::StageOutputs {
    run_kind(&Table1, seed, &params, &learning_inputs(tensor)).unwrap()
}

fn summary(out: &engine::StageOutputs) -> Table1Summary {
    serde_json::from_slice(&out.outputs["summary"]).unwrap()
}

#[test]
fn reported_matches_and_policies_agree_with_the_table_and_value_iteration() {
    let tensor = s1_tensor_json();
    let out = run(json!({"steps": 600, "seeds": 2}), 11, &tensor);
    let s = summary(&out);
    let (task, demos) = (task(), demos());
    let truth = demos.optimal_sets();
    let learned2 = demos.action_sets("Learned2").unwrap();
    assert_eq!(s.exp1.pairs, 21);
    assert_eq!(s.exp2.pairs, 14);
    assert_eq!(s.exp1.paper_column.as_deref(), Some("Learned1"));
    assert_eq!(s.exp2.paper_column.as_deref(), Some("Learned2"));
    assert_eq!(
        s.exp1.paper_matching,
        Some(15),
        "the paper's Learned1 is optimal"
    );
    assert_eq!(s.exp2.paper_matching, Some(15));
    let t = taskmodel::TransitionTensor::from_json(std::str::from_utf8(&tensor).unwrap()).unwrap();
    let mdp = irl::Mdp::new(0.9, t.p.clone()).unwrap();
    for (exp, target) in [(&s.exp1, None), (&s.exp2, Some(&learned2))] {
        let policy: Vec<usize> = exp
            .own
            .policy
            .iter()
            .map(|a| task.action_index(a).unwrap())
            .collect();
        let expected = match target {
            None => truth.score(&policy).unwrap().correct,
            Some(l) => (0..17)
                .filter(|&x| l.sets[x].as_ref() == Some(&vec![policy[x]]))
                .count(),
        };
        assert_eq!(exp.own.matching, expected);
        assert_eq!(exp.own.scored, 15);
        assert_eq!(exp.own.passes, expected == 15);
        assert_eq!(exp.matching_per_seed.len(), 2);
        assert_eq!(
            exp.seeds_passing,
            exp.matching_per_seed.iter().filter(|&&m| m == 15).count()
        );
        // The greedy action is optimal for the reported MAP reward (value iteration, an
        // algorithm independent of the sampler's policy iteration) and lies in its tie set.
        let vi = mdp
            .value_iteration(&exp.own.reward, 1e-10, 100_000)
            .unwrap();
        for (x, &a) in policy.iter().enumerate() {
            assert!(vi.q.get(x, a) >= vi.q.max(x) - 1e-6, "state {x}");
            assert!(exp.own.ties[x].contains(&exp.own.policy[x]));
        }
    }
    let md = std::str::from_utf8(&out.outputs["markdown"]).unwrap();
    for needle in [
        "Learned1 (paper)",
        "Learned2 (paper)",
        "Exp. 1 (ours)",
        "seeds passing",
    ] {
        assert!(md.contains(needle), "{needle} missing:\n{md}");
    }
    let csv = figures::parse_csv(std::str::from_utf8(&out.outputs["csv"]).unwrap()).unwrap();
    assert_eq!(csv.len(), 1 + 15);
}

#[test]
fn the_result_is_a_function_of_the_seed() {
    let tensor = s1_tensor_json();
    let params = json!({"steps": 300, "seeds": 1});
    let a = run(params.clone(), 5, &tensor);
    let b = run(params.clone(), 5, &tensor);
    assert_eq!(a.outputs, b.outputs);
    let c = run(params, 6, &tensor);
    assert_ne!(a.outputs["summary"], c.outputs["summary"]);
}

/// Instances differing only in `refine_map` share their chains through the run's memo
/// (each chain runs once), and each gives what it gives alone.
#[test]
fn refine_settings_share_chains_and_results_equal_unshared_ones() {
    let tensor = s1_tensor_json();
    let params = |refine_map: bool| json!({"steps": 300, "seeds": 3, "refine_map": refine_map});
    let cache = DecodeCache::new();
    let inputs = learning_inputs(&tensor);
    let shared: Vec<_> = [true, false]
        .map(|r| run_kind_with_cache(&Table1, 9, &params(r), &inputs, &cache).unwrap())
        .into();
    // 2 experiments x (the own seed + 3 derived) chains, run by the first instance only.
    assert_eq!(
        cache.len(),
        3 + 8,
        "the task, demos and tensor, then 8 chains"
    );
    assert!(cache.hits() >= 8, "the second instance found every chain");
    for (out, r) in shared.iter().zip([true, false]) {
        assert_eq!(out.outputs, run(params(r), 9, &tensor).outputs);
    }
    // The summaries differ in their settings anyway; the refinement must also have moved a
    // learned reward, or sharing could hide a refinement that is never applied.
    let (refined, plain) = (summary(&shared[0]), summary(&shared[1]));
    assert!(
        refined.exp1.own.reward != plain.exp1.own.reward
            || refined.exp2.own.reward != plain.exp2.own.reward,
        "the climb moves a MAP reward at these settings"
    );
}

#[test]
fn a_tensor_of_another_task_is_rejected() {
    let mut t: serde_json::Value = serde_json::from_slice(&s1_tensor_json()).unwrap();
    t["actions"][0] = json!("Kick");
    let err = run_kind(
        &Table1,
        1,
        &json!({"steps": 10, "seeds": 0}),
        &learning_inputs(&serde_json::to_vec(&t).unwrap()),
    )
    .unwrap_err()
    .to_string();
    assert!(
        err.contains("input `tensor`") && err.contains("Kick"),
        "{err}"
    );
}

/// Table I's targets: Exp. 1 optimal in all 15 states, Exp. 2 equal to the paper's Learned2
/// in all 15 states, each at >= 19 of 20 derived seeds, at the pipeline's settings (eta 3,
/// refined MAP) and at docs/modelling.md §5's eta 5.
#[test]
#[cfg_attr(debug_assertions, ignore = "statistical; run with --release")]
fn table1_targets_hold_at_19_of_20_seeds() {
    let tensor = s1_tensor_json();
    for eta in [3.0, 5.0] {
        let s = summary(&run(
            json!({"eta": eta, "refine_map": true, "seeds": 20}),
            2007,
            &tensor,
        ));
        println!(
            "eta {eta}: Exp. 1 {}/20, Exp. 2 {}/20 seeds; failures {:?} {:?}",
            s.exp1.seeds_passing, s.exp2.seeds_passing, s.exp1.failures, s.exp2.failures
        );
        assert!(
            s.exp1.seeds_passing >= 19,
            "eta {eta}: Exp. 1 {}",
            s.exp1.seeds_passing
        );
        assert!(
            s.exp2.seeds_passing >= 19,
            "eta {eta}: Exp. 2 {}",
            s.exp2.seeds_passing
        );
    }
}
