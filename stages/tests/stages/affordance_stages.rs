//! The affordance stage kinds one by one, through `engine::kind::testing::run_kind`: determinism
//! under the seed, params and their errors, the Fig. 2 table against brute-force
//! enumeration, online update equal to batch learning, and the demonstrations round trip.

use crate::affordance_common::{Chain, file, out, run};
use engine::kind::testing::run_kind;
use serde_json::json;
use stages::affordance::{
    demonstrations, discretize, import, learn, recognition, simulate, update,
};

fn world() -> Vec<u8> {
    file("datasets/world.yaml")
}

fn text(b: &[u8]) -> &str {
    std::str::from_utf8(b).unwrap()
}

fn err_of(
    kind: &dyn engine::StageKind,
    params: serde_json::Value,
    inputs: &[(&str, Vec<u8>)],
) -> String {
    let inputs: Vec<(&str, Vec<Vec<u8>>)> =
        inputs.iter().map(|(n, b)| (*n, vec![b.clone()])).collect();
    match run_kind(kind, 1, &params, &inputs) {
        Ok(_) => panic!("{} accepted {params}", kind.name()),
        Err(e) => e.message().to_string(),
    }
}

#[test]
fn simulation_is_deterministic_under_its_seed() {
    let a = run(
        &simulate::SimulateTrials,
        7,
        json!({}),
        &[("world", world())],
    );
    let b = run(
        &simulate::SimulateTrials,
        7,
        json!({}),
        &[("world", world())],
    );
    let c = run(
        &simulate::SimulateTrials,
        8,
        json!({}),
        &[("world", world())],
    );
    assert_eq!(out(&a, "trials"), out(&b, "trials"));
    assert_ne!(out(&a, "trials"), out(&c, "trials"));
    let trials = robotworld::trials_from_csv(text(&out(&a, "trials"))).unwrap();
    assert_eq!(trials.len(), 254, "default: the size of the real set");
    let n: f64 = ["grasp", "tap", "touch"]
        .iter()
        .map(|k| a.metrics[&format!("trials_{k}")])
        .sum();
    assert_eq!(n, 254.0);
}

#[test]
fn the_design_can_be_changed_through_params() {
    let o = run(
        &simulate::SimulateTrials,
        3,
        json!({"trials": 40, "action_weights": {"grasp": 1, "tap": 0, "touch": 0},
               "object_weights": {"big-yellow-ball": 1000}}),
        &[("world", world())],
    );
    let trials = robotworld::trials_from_csv(text(&out(&o, "trials"))).unwrap();
    assert_eq!(trials.len(), 40);
    assert!(trials.iter().all(|t| t.action == robotworld::Action::Grasp));
    // 1000 of 1235 weight: nearly all trials are on the big ball.
    let big = trials
        .iter()
        .filter(|t| t.size == robotworld::Size::Big && t.shape == robotworld::Shape::Ball)
        .count();
    assert!(big >= 25, "{big} of 40 on the big ball");

    let e = err_of(
        &simulate::SimulateTrials,
        json!({"object_weights": {"red-cube": 1}}),
        &[("world", world())],
    );
    assert!(
        e.contains("red-cube") && e.contains("big-yellow-ball"),
        "{e}"
    );
    let e = err_of(
        &simulate::SimulateTrials,
        json!({"action_weights": {"grasp": 0, "tap": 0, "touch": 0}}),
        &[("world", world())],
    );
    assert!(e.contains("action_weights"), "{e}");
    let e = err_of(
        &simulate::SimulateTrials,
        json!({"trails": 5}),
        &[("world", world())],
    );
    assert!(e.contains("trails"), "{e}");
    let e = err_of(
        &simulate::SimulateTrials,
        json!({}),
        &[("world", b"version: 1\n".to_vec())],
    );
    assert!(e.contains("input `world`"), "{e}");
}

fn continuous(seed: u64, n: usize) -> Vec<u8> {
    out(
        &run(
            &simulate::SimulateTrials,
            seed,
            json!({"trials": n}),
            &[("world", world())],
        ),
        "trials",
    )
}

#[test]
fn discretize_names_clusters_and_applies_a_given_model() {
    let csv = continuous(11, 254);
    let o = run(
        &discretize::Discretize,
        0,
        json!({}),
        &[("trials", csv.clone())],
    );
    let model = robotworld::ClusterModel::from_json(text(&out(&o, "clusters"))).unwrap();
    let names: Vec<Vec<String>> = model.variables.iter().map(|v| v.states.clone()).collect();
    assert_eq!(names[0], ["slow", "medium", "fast"]);
    assert_eq!(names[2], ["slow", "fast"]);
    assert_eq!(names[3], ["short", "long"]);
    let table = text(&out(&o, "trials")).to_string();
    assert!(
        table
            .starts_with("Exp\tAction\tColor\tShape\tSize\tObjVel\tObjHandVel\tHandVel\tContact\n")
    );
    assert_eq!(table.lines().count(), 255);
    assert!(text(&out(&o, "summary")).contains("| ObjVel | fast |"));

    // Applying the fitted model to the same trials gives the same table.
    let applied = run(
        &discretize::Discretize,
        0,
        json!({}),
        &[("trials", csv.clone()), ("clusters", out(&o, "clusters"))],
    );
    assert_eq!(out(&applied, "trials"), out(&o, "trials"));

    // Other k: derived names, or names given.
    let o4 = run(
        &discretize::Discretize,
        0,
        json!({"k": {"ObjVel": 4, "Contact": 3}, "states": {"HandVel": ["low", "high"]}}),
        &[("trials", csv.clone())],
    );
    let m4 = robotworld::ClusterModel::from_json(text(&out(&o4, "clusters"))).unwrap();
    assert_eq!(
        m4.variables[0].states,
        ["level1", "level2", "level3", "level4"]
    );
    assert_eq!(m4.variables[2].states, ["low", "high"]);
    assert_eq!(m4.variables[3].states, ["short", "medium", "long"]);
    let e = err_of(
        &discretize::Discretize,
        json!({"k": {"HandVel": 3}, "states": {"HandVel": ["low", "high"]}}),
        &[("trials", csv)],
    );
    assert!(e.contains("k.HandVel") && e.contains("2 names"), "{e}");
}

#[test]
fn import_trials_reproduces_the_discrete_table_form() {
    let c = Chain::new(5, json!({"structure": "S1"}));
    let o = run(
        &import::ImportTrials,
        0,
        json!({}),
        &[("trials", c.discrete.clone())],
    );
    assert_eq!(text(&out(&o, "trials")), text(&c.discrete));
    assert!(text(&out(&o, "summary")).contains("254 trials"));
    // A column that is not a variable must be skipped explicitly.
    let with_extra: String = text(&c.discrete)
        .lines()
        .map(|l| format!("{l}\tx\n"))
        .collect::<String>()
        .replacen("Contact\tx", "Contact\tNote", 1);
    let e = err_of(
        &import::ImportTrials,
        json!({}),
        &[("trials", with_extra.clone().into_bytes())],
    );
    assert!(e.contains("Note") && e.contains("skip_columns"), "{e}");
    let o2 = run(
        &import::ImportTrials,
        0,
        json!({"skip_columns": ["Exp", "Note"]}),
        &[("trials", with_extra.into_bytes())],
    );
    assert_eq!(out(&o2, "trials"), c.discrete);
    // A state outside the declared ones names the line and the valid states.
    let bad = text(&c.discrete).replacen("\tlong\n", "\tforever\n", 1);
    let e = err_of(
        &import::ImportTrials,
        json!({}),
        &[("trials", bad.into_bytes())],
    );
    assert!(
        e.contains("forever") && e.contains("short, long") && e.contains("line"),
        "{e}"
    );
}

#[test]
fn fixed_structures_and_their_errors() {
    let c = Chain::new(21, json!({"structure": "S1"}));
    let net = c.network_parsed();
    let vars = net.variables();
    let s1 = bayesnet::affordance::structure_s1(vars).unwrap();
    assert_eq!(net.dag(), &s1);
    assert_eq!(net.prior(), Some(bayesnet::Prior::Bdeu { ess: 1.0 }));
    // BIF round trip keeps the tables.
    let bif = bayesnet::Network::from_bif(text(&out(&c.learned, "bif"))).unwrap();
    assert_eq!(bif.dag(), net.dag());
    let edges = text(&out(&c.learned, "edges")).to_string();
    assert_eq!(edges.lines().count(), 1 + 8 * 7);
    assert!(edges.contains("Action,HandVel,1,1"), "{edges}");
    assert_eq!(c.learned.metrics["color_isolated"], 1.0);
    let summary = text(&out(&c.learned, "summary")).to_string();
    assert!(summary.contains("**Color isolated:** yes"), "{summary}");
    // The summary's log marginal likelihood is the score of S1.
    let data = bayesnet::Dataset::from_delimited(
        text(&c.discrete),
        &bayesnet::ReadOptions {
            skip_columns: vec!["Exp".into()],
            states: Some(vars.to_vec()),
            ..Default::default()
        },
    )
    .unwrap();
    let lml = bayesnet::Score::Bdeu { ess: 1.0 }
        .log_marginal_likelihood(&s1, &data)
        .unwrap();
    assert!((c.learned.metrics["log_marginal_likelihood"] - lml).abs() < 1e-9);
    // The drawing groups the variables as in Fig. 4.
    let svg = text(&out(&c.learned, "svg")).to_string();
    assert!(svg.starts_with("<svg") && svg.contains("object features"));
    assert!(text(&out(&c.learned, "dot")).contains("\"Action\" -> \"HandVel\""));

    // Arcs given as a list.
    let arcs = run(
        &learn::LearnAffordances,
        0,
        json!({"structure": [["Action", "HandVel"], ["Action", "Contact"]]}),
        &[("trials", c.discrete.clone())],
    );
    let n2 = bayesnet::Network::from_json(text(&out(&arcs, "network"))).unwrap();
    assert_eq!(n2.dag().n_arcs(), 2);

    for (params, needle) in [
        (json!({"structure": "S3"}), "S3"),
        (json!({"structure": [["Action", "Colour"]]}), "Colour"),
        (
            json!({"structure": [["ObjVel", "Contact"], ["Contact", "ObjVel"]]}),
            "cycle",
        ),
        (json!({"mcmc": {"steps": 0}}), "steps"),
        (json!({"prior": {"kind": "bdeu", "ess": -1}}), "ess"),
    ] {
        let e = err_of(
            &learn::LearnAffordances,
            params.clone(),
            &[("trials", c.discrete.clone())],
        );
        assert!(e.contains(needle), "{params}: {e}");
    }
}

/// P(var = state | evidence) by summing the joint over every full assignment.
fn brute_force(net: &bayesnet::Network, evidence: &[(usize, usize)], target: usize) -> Vec<f64> {
    let cards: Vec<usize> = net.variables().iter().map(|v| v.cardinality()).collect();
    let total: usize = cards.iter().product();
    let mut p = vec![0.0; cards[target]];
    let mut a = vec![0usize; cards.len()];
    for mut flat in 0..total {
        for (k, c) in cards.iter().enumerate().rev() {
            a[k] = flat % c;
            flat /= c;
        }
        if evidence.iter().all(|&(v, s)| a[v] == s) {
            p[a[target]] += net.probability(&a).unwrap();
        }
    }
    let z: f64 = p.iter().sum();
    p.iter().map(|x| x / z).collect()
}

#[test]
fn the_fig2_table_matches_brute_force_enumeration() {
    let c = Chain::new(4, json!({"structure": "S2"}));
    let net = c.network_parsed();
    let idx = |n: &str| net.var_index(n).unwrap();
    let csv = figures::parse_csv(text(&out(&c.learned, "uses_csv"))).unwrap();
    let header = &csv[0];
    let col = |name: &str| header.iter().position(|h| h == name).unwrap();
    assert_eq!(csv.len(), 1 + 6 * 3, "one row per (shape, size) and action");
    for row in &csv[1..] {
        let state = |var: &str, s: &str| net.variables()[idx(var)].state_index(s).unwrap();
        let ev = [
            (idx("Action"), state("Action", &row[col("action")])),
            (idx("Shape"), state("Shape", &row[col("shape")])),
            (idx("Size"), state("Size", &row[col("size")])),
        ];
        for effect in ["ObjVel", "Contact"] {
            let p = brute_force(&net, &ev, idx(effect));
            for (k, s) in net.variables()[idx(effect)].states.iter().enumerate() {
                let cell: f64 = row[col(&format!("P({effect}={s}|O,A)"))].parse().unwrap();
                assert!(
                    (cell - p[k]).abs() <= 0.0005 + 1e-12,
                    "{row:?} {effect}={s}: {cell} vs {}",
                    p[k]
                );
            }
        }
        // Recognition: P(A | O, E*) by brute force.
        let e_star: Vec<(usize, usize)> = row[col("most_likely_effects")]
            .split(", ")
            .map(|kv| {
                let (k, v) = kv.split_once('=').unwrap();
                (idx(k), state(k, v))
            })
            .collect();
        let mut ev_rec = vec![ev[1], ev[2]];
        ev_rec.extend(&e_star);
        let pa = brute_force(&net, &ev_rec, idx("Action"));
        for (k, s) in net.variables()[idx("Action")].states.iter().enumerate() {
            let cell: f64 = row[col(&format!("P(A={s}|O,E*)"))].parse().unwrap();
            assert!((cell - pa[k]).abs() <= 0.0005 + 1e-12, "{row:?} A={s}");
        }
    }
}

#[test]
fn structure_mcmc_is_deterministic_under_the_seed() {
    let params = json!({"mcmc": {"steps": 3000, "burn_in": 300}});
    let a = Chain::new(9, params.clone());
    let b = Chain::new(9, params.clone());
    assert_eq!(a.network(), b.network());
    assert_eq!(out(&a.learned, "summary"), out(&b.learned, "summary"));
    assert_eq!(out(&a.learned, "svg"), out(&b.learned, "svg"));
    // Action and object features stay roots under the default constraint.
    let net = a.network_parsed();
    for root in ["Action", "Color", "Shape", "Size"] {
        assert!(
            net.dag().parents(net.var_index(root).unwrap()).is_empty(),
            "{root} has parents"
        );
    }
    let edges = text(&out(&a.learned, "edges")).to_string();
    let post = |from: &str, to: &str| -> f64 {
        edges
            .lines()
            .find(|l| l.starts_with(&format!("{from},{to},")))
            .unwrap()
            .split(',')
            .nth(2)
            .unwrap()
            .parse()
            .unwrap()
    };
    assert!(
        post("Action", "HandVel") > 0.9,
        "HandVel is decided by the action"
    );
    assert_eq!(post("ObjVel", "Action"), 0.0, "Action is a root");
}

fn rows(tsv: &[u8], range: std::ops::Range<usize>) -> Vec<u8> {
    let t = text(tsv);
    let mut lines = t.lines();
    let mut s = format!("{}\n", lines.next().unwrap());
    for l in lines.skip(range.start).take(range.len()) {
        s.push_str(l);
        s.push('\n');
    }
    s.into_bytes()
}

#[test]
fn online_update_equals_batch_learning() {
    let c = Chain::new(13, json!({"structure": "S1"}));
    for (structure, prior) in [
        (json!("S1"), json!({"kind": "bdeu", "ess": 1})),
        (json!("S2"), json!({"kind": "k2"})),
    ] {
        let p = json!({"structure": structure, "prior": prior});
        let first = rows(&c.discrete, 0..150);
        let second = rows(&c.discrete, 150..254);
        let clusters = ("clusters", c.clusters.clone());
        let part = run(
            &learn::LearnAffordances,
            0,
            p.clone(),
            &[("trials", first), clusters.clone()],
        );
        let updated = run(
            &update::UpdateAffordances,
            0,
            json!({}),
            &[("network", out(&part, "network")), ("trials", second)],
        );
        let batch = run(
            &learn::LearnAffordances,
            0,
            p,
            &[("trials", c.discrete.clone()), clusters],
        );
        assert_eq!(
            text(&out(&updated, "network")),
            text(&out(&batch, "network")),
            "update then batch must be byte-identical ({structure})"
        );
        assert_eq!(out(&updated, "bif"), out(&batch, "bif"));
    }
    // A network without counts cannot be updated; the message says why.
    let net = c.network_parsed().without_counts();
    let e = err_of(
        &update::UpdateAffordances,
        json!({}),
        &[
            ("network", net.to_json().into_bytes()),
            ("trials", c.discrete.clone()),
        ],
    );
    assert!(e.contains("cannot be updated"), "{e}");
}

#[test]
fn own_view_recognition_by_leave_one_out() {
    let c = Chain::new(2, json!({"structure": "S1"}));
    let o = c.recognition(2, json!({"demonstrations_per_action": 50}));
    let conf = text(&out(&o, "confusion")).to_string();
    // Every trial is held out once: the own-view rows count all 254 trials per evidence.
    let n: u64 = conf
        .lines()
        .filter(|l| l.starts_with("own_view_loo,effects,"))
        .map(|l| l.split(',').nth(6).unwrap().parse::<u64>().unwrap())
        .sum();
    assert_eq!(n, 254);
    for (cond, _, action, e) in crate::affordance_common::errors(&o) {
        if cond == "own_view_loo" {
            assert!(e <= 0.05, "own view {action}: {e}");
        }
    }
    for f in ["error_svg", "external_svg", "own_svg"] {
        assert!(text(&out(&o, f)).starts_with("<svg"), "{f}");
    }
    for f in ["error_png", "external_png", "own_png"] {
        assert!(out(&o, f).starts_with(b"\x89PNG"), "{f}");
    }
    // Without world and clusters only the own view runs; half of them is an error.
    let own_only = run(
        &recognition::Recognition,
        0,
        json!({}),
        &[("network", c.network()), ("trials", c.discrete.clone())],
    );
    assert!(text(&out(&own_only, "markdown")).contains("External view not evaluated"));
    let e = err_of(
        &recognition::Recognition,
        json!({}),
        &[
            ("network", c.network()),
            ("trials", c.discrete.clone()),
            ("world", c.world.clone()),
        ],
    );
    assert!(e.contains("clusters") && e.contains("world"), "{e}");
}

fn record(c: &Chain, params: serde_json::Value) -> engine::StageOutputs {
    run(
        &demonstrations::RecordDemonstrations,
        17,
        params,
        &[
            ("world", c.world.clone()),
            ("clusters", c.clusters.clone()),
            ("network", c.network()),
            ("task", file("datasets/recycling/task.yaml")),
            ("demos", file("datasets/recycling/demos.yaml")),
        ],
    )
}

#[test]
fn recorded_demonstrations_round_trip_through_import() {
    let c = Chain::new(3, json!({"structure": "S1"}));
    let rec = record(&c, json!({}));
    let task = taskmodel::Task::from_yaml(text(&file("datasets/recycling/task.yaml")), "task.yaml")
        .unwrap();
    let (pairs, idx) =
        stages::pairs::StateActionPairs::load(text(&out(&rec, "pairs")), &task).unwrap();
    assert_eq!(pairs.pairs.len(), 21, "Demo1 lists 21 actions");
    // The demonstrated actions are exactly Demo1's pairs, in row order.
    let demos = taskmodel::DemoTable::from_yaml(
        text(&file("datasets/recycling/demos.yaml")),
        "demos.yaml",
        &task,
    )
    .unwrap();
    let demo1 = demos.pairs("Demo1").unwrap();
    for (p, (x, a)) in idx.iter().zip(&demo1) {
        assert_eq!((p.state, p.demonstrated), (*x, Some(*a)));
        // The recognised action acts on the same slot.
        assert_eq!(task.actions()[p.action].slot, task.actions()[*a].slot);
    }
    let mcap = out(&rec, "demonstrations");
    let d = archive::read_demonstrations(&mcap).unwrap();
    assert_eq!(d.steps.len(), 21);
    assert!(
        d.steps
            .iter()
            .all(|s| s.effects.is_some() && s.recognition.is_some() && s.transition.is_some())
    );
    assert_eq!(d.info["policy"], "Demo1");

    // Importing the MCAP gives the same pairs.
    let imp = run(
        &demonstrations::ImportDemonstrations,
        0,
        json!({}),
        &[
            ("demonstrations", mcap.clone()),
            ("task", file("datasets/recycling/task.yaml")),
        ],
    );
    assert_eq!(out(&imp, "pairs"), out(&rec, "pairs"));
    // Re-recognising the recorded discrete effects with the same network gives them too.
    let again = run(
        &demonstrations::ImportDemonstrations,
        0,
        json!({"action": "recognise"}),
        &[
            ("demonstrations", mcap),
            ("task", file("datasets/recycling/task.yaml")),
            ("network", c.network()),
        ],
    );
    assert_eq!(out(&again, "pairs"), out(&rec, "pairs"));

    // Same seed, same bytes; more passes and episodes give more steps.
    assert_eq!(
        out(&record(&c, json!({})), "demonstrations"),
        out(&rec, "demonstrations")
    );
    let more = record(&c, json!({"passes": 2, "episodes": 3, "max_steps": 4}));
    let steps = more.metrics["steps"] as usize;
    assert!(steps > 42 && steps <= 42 + 12, "{steps}");
    let e = err_of(
        &demonstrations::RecordDemonstrations,
        json!({"policy": "Demo9"}),
        &[
            ("world", c.world.clone()),
            ("clusters", c.clusters.clone()),
            ("network", c.network()),
            ("task", file("datasets/recycling/task.yaml")),
            ("demos", file("datasets/recycling/demos.yaml")),
        ],
    );
    assert!(e.contains("Demo9") && e.contains("Demo1"), "{e}");
}

#[test]
fn user_demonstrations_in_yaml_and_csv() {
    let c = Chain::new(3, json!({"structure": "S1"}));
    let task = file("datasets/recycling/task.yaml");
    let yaml = b"steps:\n  - state: \"(Box, ball)\"\n    action: GrL\n  - state: \"(E, ball)\"\n    action: TpR\n    effects:\n      discrete: {ObjVel: slow, ObjHandVel: slow, HandVel: slow, Contact: long}\n".to_vec();
    // Without a network the demonstrated actions are used.
    let plain = run(
        &demonstrations::ImportDemonstrations,
        0,
        json!({}),
        &[("demonstrations", yaml.clone()), ("task", task.clone())],
    );
    let p = stages::pairs::StateActionPairs::from_json(text(&out(&plain, "pairs"))).unwrap();
    assert_eq!(
        p.pairs
            .iter()
            .map(|x| x.action.as_str())
            .collect::<Vec<_>>(),
        ["GrL", "TpR"]
    );
    // With a network, the step with effects is recognised: slow hand, nothing moves, long
    // contact is a touch, on the slot the demonstrator acted on (right).
    let rec = run(
        &demonstrations::ImportDemonstrations,
        0,
        json!({}),
        &[
            ("demonstrations", yaml),
            ("task", task.clone()),
            ("network", c.network()),
        ],
    );
    let p = stages::pairs::StateActionPairs::from_json(text(&out(&rec, "pairs"))).unwrap();
    assert_eq!(
        p.pairs[0].action, "GrL",
        "no effects: the demonstrated action"
    );
    assert_eq!(p.pairs[1].action, "TcR");
    assert_eq!(p.recognition_errors(), 1);

    let csv = b"state,action\n\"(Ball, E)\",TcL\n\"(Cube, E)\",TcL\n".to_vec();
    let inputs: Vec<(&str, Vec<Vec<u8>>)> =
        vec![("demonstrations", vec![csv]), ("task", vec![task])];
    // run_kind names the source `test.demonstrations`, so say the format.
    let e = run_kind(
        &demonstrations::ImportDemonstrations,
        0,
        &json!({"format": "csv"}),
        &inputs,
    )
    .unwrap_err()
    .message()
    .to_string();
    assert!(e.contains("step 1") && e.contains("(Cube, E)"), "{e}");
}
