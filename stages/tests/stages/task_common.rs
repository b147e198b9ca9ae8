//! Shared fixtures of the task-stage tests: the shipped task, demonstration table and paper
//! figures, and affordance networks built here from the science crates.

use bayesnet::{Dataset, Network, Prior, affordance};

pub const TASK_YAML: &str = include_str!("../../../datasets/recycling/task.yaml");
pub const DEMOS_YAML: &str = include_str!("../../../datasets/recycling/demos.yaml");
pub const PAPER_YAML: &str = include_str!("../../../datasets/paper/results.yaml");

/// The joint effect-tuple counts per (Action, Shape, Size) of the Baltazar trials as
/// published in docs/modelling.md §1 (a summary table, not the GPL data). A code is ObjVel,
/// ObjHandVel, HandVel (s/m/f), Contact (S/L).
/// (Action, Shape, Size, [(effect code, count)]).
type EffectCounts = (
    &'static str,
    &'static str,
    &'static str,
    &'static [(&'static str, usize)],
);

const EFFECT_COUNTS: &[EffectCounts] = &[
    (
        "grasp",
        "box",
        "big",
        &[("smfS", 4), ("msfL", 3), ("msfS", 2), ("mmfS", 1)],
    ),
    (
        "grasp",
        "box",
        "medium",
        &[("msfL", 9), ("smfS", 7), ("msfS", 4), ("mmfS", 1)],
    ),
    (
        "grasp",
        "box",
        "small",
        &[
            ("msfL", 5),
            ("smfS", 2),
            ("mmfL", 1),
            ("fmfL", 1),
            ("ssfL", 1),
        ],
    ),
    ("grasp", "circle", "big", &[("mmfS", 5), ("smfS", 4)]),
    ("grasp", "circle", "medium", &[("msfL", 29)]),
    (
        "grasp",
        "circle",
        "small",
        &[("msfL", 22), ("smfS", 3), ("mmfS", 1)],
    ),
    ("tap", "box", "big", &[("sssS", 5)]),
    (
        "tap",
        "box",
        "medium",
        &[("mssS", 13), ("sssS", 10), ("mmsS", 1)],
    ),
    ("tap", "box", "small", &[("mssS", 9), ("sssS", 6)]),
    (
        "tap",
        "circle",
        "big",
        &[("sssS", 5), ("mmsS", 4), ("ffsS", 1)],
    ),
    (
        "tap",
        "circle",
        "medium",
        &[
            ("ffsS", 16),
            ("mssS", 7),
            ("sssS", 7),
            ("fmsS", 1),
            ("mfsS", 1),
        ],
    ),
    (
        "tap",
        "circle",
        "small",
        &[
            ("mmsS", 8),
            ("ffsS", 7),
            ("fmsS", 4),
            ("sssS", 1),
            ("mssS", 1),
        ],
    ),
    ("touch", "box", "medium", &[("sssL", 10)]),
    ("touch", "box", "small", &[("sssL", 6)]),
    ("touch", "circle", "medium", &[("sssL", 12)]),
    ("touch", "circle", "small", &[("sssL", 14)]),
];

fn speed(c: u8) -> usize {
    match c {
        b's' => 0,
        b'm' => 1,
        b'f' => 2,
        _ => panic!("bad speed code"),
    }
}

/// 254 trials with docs/modelling.md §1's joint counts over (Action, Shape, Size, effects); Color
/// is constant (it is isolated in S1, so it changes no effect prediction).
pub fn synthetic_trials() -> Dataset {
    let vars = affordance::variables();
    let state = |v: usize, s: &str| vars[v].states.iter().position(|x| x == s).unwrap();
    let mut rows = Vec::new();
    for (action, shape, size, tuples) in EFFECT_COUNTS {
        for (code, n) in *tuples {
            let c = code.as_bytes();
            let hand = if c[2] == b'f' { 1 } else { 0 };
            let contact = if c[3] == b'L' { 1 } else { 0 };
            let row = vec![
                state(0, action),
                1,
                state(2, shape),
                state(3, size),
                speed(c[0]),
                speed(c[1]),
                hand,
                contact,
            ];
            rows.extend(std::iter::repeat_n(row, *n));
        }
    }
    Dataset::from_rows(vars, &rows).unwrap()
}

/// Structure S1 with BDeu ESS 1 parameters on [`synthetic_trials`]: the network behind
/// docs/modelling.md §4's outcome table.
pub fn s1_network() -> Network {
    let data = synthetic_trials();
    let dag = affordance::structure_s1(data.variables()).unwrap();
    Network::fit(&dag, &data, Prior::Bdeu { ess: 1.0 }).unwrap()
}

pub fn s1_network_json() -> Vec<u8> {
    s1_network().to_json().into_bytes()
}

/// The S1 model tensor (`extract_transitions` with default params on [`s1_network`]).
pub fn s1_tensor_json() -> Vec<u8> {
    let out = engine::kind::testing::run_kind(
        &stages::task::extract::ExtractTransitions,
        1,
        &serde_json::json!({}),
        &[
            ("network", vec![s1_network_json()]),
            ("task", vec![TASK_YAML.as_bytes().to_vec()]),
        ],
    )
    .unwrap();
    out.outputs["tensor"].clone()
}

/// Inputs `tensor`, `task`, `demos` for the learning stages.
pub fn learning_inputs(tensor: &[u8]) -> Vec<(&'static str, Vec<Vec<u8>>)> {
    vec![
        ("tensor", vec![tensor.to_vec()]),
        ("task", vec![TASK_YAML.as_bytes().to_vec()]),
        ("demos", vec![DEMOS_YAML.as_bytes().to_vec()]),
    ]
}

pub fn task() -> taskmodel::Task {
    taskmodel::Task::from_yaml(TASK_YAML, "datasets/recycling/task.yaml").unwrap()
}

pub fn demos() -> taskmodel::DemoTable {
    taskmodel::DemoTable::from_yaml(DEMOS_YAML, "datasets/recycling/demos.yaml", &task()).unwrap()
}
