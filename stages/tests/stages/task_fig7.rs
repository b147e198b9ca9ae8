//! `fig7` through the stage API on the model of S1 fitted to the Baltazar counts: the policy
//! executed is Table I's, the sampled success rates agree with the exact Markov-chain values
//! (computed here from the true world by brute-force path enumeration, independently of
//! `taskmodel::goal_time`), the strip and the MCAP record the same rollouts, and bad params
//! are named.

use crate::task_common::*;
use engine::DecodeCache;
use engine::kind::testing::{run_kind, run_kind_with_cache};
use serde_json::json;
use stages::task::fig7::{Fig7, Fig7Summary};
use stages::task::table1::{Table1, Table1Summary};
use taskmodel::{TransitionTensor, true_world};

fn table1(tensor: &[u8]) -> Vec<u8> {
    let out = run_kind(
        &Table1,
        5,
        &json!({"eta": 3, "refine_map": true, "seeds": 1}),
        &learning_inputs(tensor),
    )
    .unwrap();
    out.outputs["summary"].clone()
}

fn fig7(
    tensor: &[u8],
    table: &[u8],
    params: serde_json::Value,
) -> Result<engine::StageOutputs, engine::StageError> {
    run_kind(
        &Fig7,
        11,
        &params,
        &[
            ("tensor", vec![tensor.to_vec()]),
            ("task", vec![TASK_YAML.as_bytes().to_vec()]),
            ("table1", vec![table.to_vec()]),
        ],
    )
}

/// P(goal within `h` actions) by enumerating every path of the policy's chain.
fn paths_to_goal(world: &TransitionTensor, policy: &[usize], x: usize, h: usize) -> f64 {
    if x == 0 {
        return 1.0; // (E, E)
    }
    if x == 16 || h == 0 {
        return 0.0; // INV, or out of actions
    }
    world.p[policy[x]][x]
        .iter()
        .enumerate()
        .filter(|(_, p)| **p > 0.0)
        .map(|(y, p)| p * paths_to_goal(world, policy, y, h - 1))
        .sum()
}

#[test]
fn rollouts_of_table_ones_policy_agree_with_the_exact_chain() {
    let tensor = s1_tensor_json();
    let table = table1(&tensor);
    let t: Table1Summary = serde_json::from_slice(&table).unwrap();
    let out = fig7(
        &tensor,
        &table,
        json!({"rollouts": 2000, "rollouts_per_state": 50, "max_steps": 8}),
    )
    .unwrap();
    let s: Fig7Summary = serde_json::from_slice(&out.outputs["summary"]).unwrap();
    assert_eq!(
        s.policy, t.exp1.own.policy,
        "the policy executed is Table I's Exp. 1"
    );
    assert_eq!(s.seeds.len(), 2000);

    let task = task();
    let model = TransitionTensor::from_json(std::str::from_utf8(&tensor).unwrap()).unwrap();
    let world = true_world(&task, &model).unwrap();
    let policy: Vec<usize> = s
        .policy
        .iter()
        .map(|a| task.action_index(a).unwrap())
        .collect();
    let start = task.parse_state("(Box, ball)").unwrap();
    let exact = paths_to_goal(&world, &policy, start, 8);
    let f = &s.from_start;
    assert!(
        (f.exact_success - exact).abs() < 1e-12,
        "{} vs {exact}",
        f.exact_success
    );
    let rate = f.successes as f64 / f.rollouts as f64;
    assert!(
        (rate - exact).abs() < 5.0 * (exact * (1.0 - exact) / 2000.0).sqrt(),
        "sampled {rate}, exact {exact}"
    );
    assert_eq!(f.successes + f.invalid + f.out_of_steps, 2000);
    for b in &s.by_start {
        let x = task.parse_state(&b.start).unwrap();
        let e = paths_to_goal(&world, &policy, x, 8);
        assert!((b.exact_success - e).abs() < 1e-12, "{}", b.start);
    }
    assert_eq!(s.by_start.len(), 15);

    // The MCAP holds the first rollouts, step for step as the summary shows them.
    let demos = archive::read_demonstrations(&out.outputs["mcap"]).unwrap();
    assert_eq!(demos.info["start"], "(Box, ball)");
    assert!(demos.info["performer"].starts_with("the robot"));
    let first: Vec<_> = demos.steps.iter().filter(|d| d.episode == 0).collect();
    assert_eq!(first.len(), s.shown[0].steps.len());
    for (d, st) in first.iter().zip(&s.shown[0].steps) {
        assert_eq!((&d.state, &d.action), (&st.state, &st.action));
        let tr = d.transition.as_ref().unwrap();
        assert_eq!((&tr.next_state, &tr.outcome), (&st.next_state, &st.outcome));
    }
    assert_eq!(demos.steps.iter().map(|d| d.episode).max(), Some(19));
    let svg = std::str::from_utf8(&out.outputs["svg"]).unwrap();
    assert!(svg.contains("rollout 0") && svg.contains("(Box, ball)"));
    assert!(out.outputs["png"].starts_with(b"\x89PNG"));
    let md = std::str::from_utf8(&out.outputs["markdown"]).unwrap();
    assert!(md.contains("From every start state"), "{md}");

    // Same seed, same bytes.
    let again = fig7(
        &tensor,
        &table,
        json!({"rollouts": 2000, "rollouts_per_state": 50, "max_steps": 8}),
    )
    .unwrap();
    assert_eq!(again.outputs, out.outputs);
}

#[test]
fn bad_params_are_named() {
    let tensor = s1_tensor_json();
    let table = table1(&tensor);
    let e = fig7(&tensor, &table, json!({"start": "(Box, Cube)"}))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("param `start` = `(Box, Cube)`: unknown state"),
        "{e}"
    );
    let e = fig7(&tensor, &table, json!({"start": "(E, E)"}))
        .unwrap_err()
        .to_string();
    assert!(e.contains("is terminal"), "{e}");
    let e = fig7(&tensor, &table, json!({"experiment": "exp3"}))
        .unwrap_err()
        .to_string();
    assert!(e.contains("expected exp1 or exp2"), "{e}");
    let e = fig7(&tensor, b"{}", json!({})).unwrap_err().to_string();
    assert!(e.contains("input `table1`"), "{e}");
}

/// Instances whose `table1` summaries differ but name the same policy (sweep members over
/// the BIRL settings) share the rollouts and drawings through the run's memo, and each
/// writes what it writes alone; another seed or another policy is computed anew.
#[test]
fn the_same_policy_is_drawn_once_per_run_and_as_when_alone() {
    let tensor = s1_tensor_json();
    let table = table1(&tensor);
    // The same greedy policy under another reward, as another eta or delta may give.
    let mut other: serde_json::Value = serde_json::from_slice(&table).unwrap();
    for r in other["exp1"]["own"]["reward"].as_array_mut().unwrap() {
        *r = json!(r.as_f64().unwrap() * 2.0);
    }
    let other = serde_json::to_vec(&other).unwrap();
    assert_ne!(other, table);
    let params = json!({"rollouts": 40, "rollouts_per_state": 5});
    let inputs = |t: &[u8]| {
        vec![
            ("tensor", vec![tensor.clone()]),
            ("task", vec![TASK_YAML.as_bytes().to_vec()]),
            ("table1", vec![t.to_vec()]),
        ]
    };
    let cache = DecodeCache::new();
    let shared = |t: &[u8], seed: u64| {
        run_kind_with_cache(&Fig7, seed, &params, &inputs(t), &cache).unwrap()
    };
    let first = shared(&table, 11);
    let entries = cache.len();
    let second = shared(&other, 11);
    assert_eq!(
        cache.len(),
        entries,
        "the second instance computed nothing new"
    );
    assert_eq!(
        first.outputs,
        fig7(&tensor, &table, params.clone()).unwrap().outputs
    );
    assert_eq!(
        second.outputs,
        fig7(&tensor, &other, params.clone()).unwrap().outputs
    );
    assert_eq!(first.outputs, second.outputs);
    let reseeded = shared(&table, 12);
    assert_eq!(cache.len(), entries + 1, "another seed draws anew");
    assert_ne!(reseeded.outputs["summary"], first.outputs["summary"]);
    // Other params (Exp. 2's policy) are drawn anew as well.
    let exp2 = json!({"rollouts": 40, "rollouts_per_state": 5, "experiment": "exp2"});
    let before = cache.len();
    let exp2_out = run_kind_with_cache(&Fig7, 11, &exp2, &inputs(&table), &cache).unwrap();
    assert_eq!(cache.len(), before + 1);
    assert_eq!(
        exp2_out.outputs,
        fig7(&tensor, &table, exp2.clone()).unwrap().outputs
    );
}
