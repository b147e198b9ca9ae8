//! `imitate` through the stage API: recognised pairs with known recognition errors, the
//! counts and the table it reports re-checked against the pairs and the Demo1 sets.

use crate::task_common::*;
use engine::kind::testing::run_kind;
use serde_json::json;
use stages::pairs::{NamedPair, StateActionPairs};
use stages::task::imitate::{Imitate, ImitateSummary};

/// Demo1's 21 pairs with the recognised action replaced in two of them.
fn recognised_demo1() -> StateActionPairs {
    let (task, demos) = (task(), demos());
    let mut pairs: Vec<NamedPair> = demos
        .pairs("Demo1")
        .unwrap()
        .into_iter()
        .map(|(x, a)| NamedPair {
            state: task.state_name(x),
            action: task.actions()[a].name.clone(),
            demonstrated: Some(task.actions()[a].name.clone()),
        })
        .collect();
    pairs[1].action = "TpR".into(); // (E, Box): GrR seen as TpR
    pairs[9].action = "TcL".into(); // (Box, E): GrL seen as TcL
    StateActionPairs {
        task: "recycling".into(),
        pairs,
    }
}

fn run(
    pairs: &StateActionPairs,
    params: serde_json::Value,
) -> Result<engine::StageOutputs, engine::StageError> {
    let mut inputs = learning_inputs(&s1_tensor_json());
    inputs.push(("pairs", vec![serde_json::to_vec(pairs).unwrap()]));
    run_kind(&Imitate, 3, &params, &inputs)
}

#[test]
fn recognition_errors_are_counted_shown_and_the_policy_is_scored() {
    let pairs = recognised_demo1();
    let out = run(&pairs, json!({"steps": 800, "seeds": 2})).unwrap();
    let s: ImitateSummary = serde_json::from_slice(&out.outputs["summary"]).unwrap();
    assert_eq!(
        (s.pairs, s.pairs_with_truth, s.recognition_errors),
        (21, 21, 2)
    );
    assert_eq!(s.states_demonstrated, 15);
    let task = task();
    let policy: Vec<usize> = s
        .policy
        .iter()
        .map(|a| task.action_index(a).unwrap())
        .collect();
    let score = demos().optimal_sets().score(&policy).unwrap();
    assert_eq!((s.correct, s.scored), (score.correct, 15));
    assert_eq!(s.wrong.len(), 15 - s.correct);
    let md = std::str::from_utf8(&out.outputs["markdown"]).unwrap();
    assert!(md.contains("| (E, Box)") && md.contains("TpR ✗"), "{md}");
    assert!(md.contains("TcL ✗"), "{md}");
    let marked: usize = task
        .action_names()
        .iter()
        .map(|a| md.matches(&format!("{a} ✗")).count())
        .sum();
    assert_eq!(marked, 2, "exactly the two misrecognised pairs are marked");
    let csv = figures::parse_csv(std::str::from_utf8(&out.outputs["csv"]).unwrap()).unwrap();
    let errors: usize = csv[1..]
        .iter()
        .map(|r| r[3].parse::<usize>().unwrap())
        .sum();
    assert_eq!(errors, 2);
}

#[test]
fn pairs_for_another_task_or_no_pairs_are_errors() {
    let mut pairs = recognised_demo1();
    pairs.task = "cooking".into();
    let e = run(&pairs, json!({"steps": 10, "seeds": 0}))
        .unwrap_err()
        .to_string();
    assert!(e.contains("input `pairs`") && e.contains("cooking"), "{e}");
    let empty = StateActionPairs {
        task: "recycling".into(),
        pairs: vec![],
    };
    let e = run(&empty, json!({"steps": 10, "seeds": 0}))
        .unwrap_err()
        .to_string();
    assert!(e.contains("no state-action pairs"), "{e}");
}
