//! The simulator: determinism under the seed, colour never influencing an effect, the
//! structural facts of the real data after discretization, and lossless file formats.

use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::SeedableRng;
use robotworld::calibration::effect_code;
use robotworld::{
    Action, Actor, ClusterModel, Colour, DiscretizationSpec, Shape, Size, World, read_baltazar,
    simulate_trials, trials_from_csv, trials_to_csv, write_baltazar,
};

fn world() -> World {
    World::default_world().expect("default world")
}

#[test]
fn same_seed_same_trials_other_seed_other_trials() {
    let w = world();
    let a = simulate_trials(&w, 254, &mut ChaCha8Rng::seed_from_u64(7)).unwrap();
    let b = simulate_trials(&w, 254, &mut ChaCha8Rng::seed_from_u64(7)).unwrap();
    let c = simulate_trials(&w, 254, &mut ChaCha8Rng::seed_from_u64(8)).unwrap();
    assert_eq!(trials_to_csv(&a), trials_to_csv(&b));
    assert_ne!(trials_to_csv(&a), trials_to_csv(&c));
    assert_eq!(a.len(), 254);
}

#[test]
fn dynamics_never_read_colour() {
    // Exact check: objects that differ only in colour give bit-identical effects from the
    // same random stream, for every kind, action and many streams.
    let w = world();
    for kind in &w.kinds {
        let objects: Vec<_> = Colour::ALL
            .iter()
            .map(|&colour| robotworld::world::Object {
                name: format!("probe-{}", colour.name()),
                colour,
                shape: kind.shape,
                size: kind.size,
                weight: 1.0,
            })
            .collect();
        for action in Action::ALL {
            for seed in 0..50 {
                let effects: Vec<_> = objects
                    .iter()
                    .map(|o| {
                        w.perform(
                            &Actor::ROBOT,
                            action,
                            o,
                            &mut ChaCha8Rng::seed_from_u64(seed),
                        )
                        .unwrap()
                    })
                    .collect();
                assert!(
                    effects.windows(2).all(|p| p[0] == p[1]),
                    "{kind:?} {action:?}"
                );
            }
        }
    }
}

/// Pearson chi-square of colour against the discrete effect tuple within every
/// (action, shape, size) cell, summed over cells: (statistic, degrees of freedom).
fn conditional_chi_square(trials: &[robotworld::DiscreteTrial]) -> (f64, usize) {
    use std::collections::BTreeMap;
    let mut cells: BTreeMap<(Action, Shape, Size), Vec<&robotworld::DiscreteTrial>> =
        BTreeMap::new();
    for t in trials {
        cells
            .entry((t.action, t.shape, t.size))
            .or_default()
            .push(t);
    }
    let (mut stat, mut df) = (0.0, 0);
    for members in cells.values() {
        let mut colours: Vec<Colour> = members.iter().map(|t| t.colour).collect();
        colours.sort();
        colours.dedup();
        let mut tuples: Vec<_> = members.iter().map(|t| t.effects).collect();
        tuples.sort();
        tuples.dedup();
        if colours.len() < 2 || tuples.len() < 2 {
            continue;
        }
        let n = members.len() as f64;
        for &c in &colours {
            for &e in &tuples {
                let nc = members.iter().filter(|t| t.colour == c).count() as f64;
                let ne = members.iter().filter(|t| t.effects == e).count() as f64;
                let obs = members
                    .iter()
                    .filter(|t| t.colour == c && t.effects == e)
                    .count() as f64;
                let exp = nc * ne / n;
                stat += (obs - exp) * (obs - exp) / exp;
            }
        }
        df += (colours.len() - 1) * (tuples.len() - 1);
    }
    (stat, df)
}

/// Upper tail of the chi-square distribution by the Wilson–Hilferty cube-root normal
/// approximation (accurate to about 0.01 in p for df >= 10), as a z-score.
fn chi_square_z(stat: f64, df: usize) -> f64 {
    let k = df as f64;
    let h = 2.0 / (9.0 * k);
    ((stat / k).powf(1.0 / 3.0) - (1.0 - h)) / h.sqrt()
}

#[test]
fn colour_is_independent_of_effects_given_action_and_object_kind() {
    let w = world();
    let trials = simulate_trials(&w, 6000, &mut ChaCha8Rng::seed_from_u64(11)).unwrap();
    let model = ClusterModel::fit(&trials, &DiscretizationSpec::default()).unwrap();
    let discrete = model.discretize(&trials);
    let (stat, df) = conditional_chi_square(&discrete);
    let z = chi_square_z(stat, df);
    assert!(
        df >= 10,
        "too few degrees of freedom ({df}) for the test to mean anything"
    );
    assert!(
        z < 3.1,
        "colour looks dependent on effects: chi2 {stat:.1} on {df} df (z {z:.2})"
    );
    // The same statistic does detect a colour effect: relabel taps on green2 balls as slow.
    let mut tampered = discrete.clone();
    for t in tampered.iter_mut() {
        if t.colour == Colour::Green2 && t.shape == Shape::Ball && t.action == Action::Tap {
            t.effects.0[0] = 0;
        }
    }
    let (stat2, df2) = conditional_chi_square(&tampered);
    assert!(
        chi_square_z(stat2, df2) > 5.0,
        "chi2 {stat2:.1} on {df2} df"
    );
}

#[test]
fn discretized_structure_matches_the_real_data() {
    let w = world();
    let spec = DiscretizationSpec::default();
    for seed in 0..5 {
        let trials = simulate_trials(&w, 254, &mut ChaCha8Rng::seed_from_u64(seed)).unwrap();
        let model = ClusterModel::fit(&trials, &spec).unwrap();
        let d = model.discretize(&trials);
        // HandVel fast iff grasp.
        let agree = d
            .iter()
            .filter(|t| (t.effects.0[2] == 1) == (t.action == Action::Grasp))
            .count();
        assert!(
            agree as f64 >= 0.95 * d.len() as f64,
            "seed {seed}: {agree}/{}",
            d.len()
        );
        // Touch gives slow/slow/slow/long.
        let touches: Vec<_> = d.iter().filter(|t| t.action == Action::Touch).collect();
        assert!(!touches.is_empty());
        let sssl = touches
            .iter()
            .filter(|t| effect_code(&t.effects, &spec) == "sssL")
            .count();
        assert!(
            sssl as f64 >= 0.95 * touches.len() as f64,
            "seed {seed}: {sssl}/{}",
            touches.len()
        );
        // Touch never on big objects (the design's exclusion).
        assert!(touches.iter().all(|t| t.size != Size::Big));
        // Grasps on big balls fail: short contact.
        let big_ball_grasps: Vec<_> = d
            .iter()
            .filter(|t| t.action == Action::Grasp && t.shape == Shape::Ball && t.size == Size::Big)
            .collect();
        assert!(
            big_ball_grasps.iter().all(|t| t.effects.0[3] == 0),
            "seed {seed}"
        );
        // Taps on balls are sometimes fast, taps on boxes never.
        let tap_fast = |shape| {
            d.iter()
                .filter(|t| t.action == Action::Tap && t.shape == shape && t.effects.0[0] == 2)
                .count()
        };
        assert!(
            tap_fast(Shape::Ball) > 0 && tap_fast(Shape::Box) == 0,
            "seed {seed}"
        );
    }
}

#[test]
fn trials_a_spreadsheet_or_pandas_rewrote_read_the_same() {
    let w = world();
    let trials = simulate_trials(&w, 20, &mut ChaCha8Rng::seed_from_u64(5)).unwrap();
    let csv = trials_to_csv(&trials);
    // Every field quoted, CRLF line ends and a byte-order mark: the same trials.
    let quoted: String = std::iter::once("\u{feff}")
        .map(str::to_string)
        .chain(csv.lines().map(|l| {
            let fields: Vec<String> = l.split(',').map(|f| format!("\"{f}\"")).collect();
            fields.join(",") + "\r\n"
        }))
        .collect();
    assert_eq!(trials_from_csv(&quoted).unwrap(), trials);
    // A quoted field holding a comma is one field: a bad value, named by line and column.
    let comma = quoted.replacen("\"grasp\"", "\"grasp, twice\"", 1);
    let line = comma
        .lines()
        .position(|l| l.contains("grasp, twice"))
        .unwrap()
        + 1;
    let err = trials_from_csv(&comma).unwrap_err().to_string();
    assert!(
        err.contains(&format!(
            "line {line}, column Action: `grasp, twice` is not valid"
        )),
        "{err}"
    );
    // A broken quote is named by line and character.
    let open = quoted.replacen("\"grasp\"", "\"grasp", 1);
    let err = trials_from_csv(&open).unwrap_err().to_string();
    assert!(
        err.contains(&format!(
            "trial CSV, line {line}, column 9: text after a closing quote"
        )),
        "the next quote closed it: {err}"
    );
}

#[test]
fn csv_round_trip_is_exact_and_errors_name_line_and_column() {
    let w = world();
    let trials = simulate_trials(&w, 60, &mut ChaCha8Rng::seed_from_u64(3)).unwrap();
    let csv = trials_to_csv(&trials);
    assert!(csv.starts_with("Action,Color,Shape,Size,ObjVel,ObjHandVel,HandVel,Contact\n"));
    assert_eq!(trials_from_csv(&csv).unwrap(), trials);
    let broken = csv.replacen("grasp", "grab", 1);
    let line = broken.lines().position(|l| l.starts_with("grab")).unwrap() + 1;
    let err = trials_from_csv(&broken).unwrap_err().to_string();
    assert!(
        err.contains(&format!("line {line}")) && err.contains("Action") && err.contains("touch"),
        "{err}"
    );
    let err = trials_from_csv("Action,Color\n").unwrap_err().to_string();
    assert!(err.contains("header"), "{err}");
    let bad_number = format!(
        "{}grasp,green1,box,small,0.1,x,0.5,1\n",
        robotworld::trials::CSV_HEADER.to_string() + "\n"
    );
    let err = trials_from_csv(&bad_number).unwrap_err().to_string();
    assert!(
        err.contains("line 2") && err.contains("ObjHandVel"),
        "{err}"
    );
}

#[test]
fn baltazar_table_and_cluster_model_round_trip() {
    let w = world();
    let spec = DiscretizationSpec::default();
    let trials = simulate_trials(&w, 254, &mut ChaCha8Rng::seed_from_u64(5)).unwrap();
    let model = ClusterModel::fit(&trials, &spec).unwrap();
    let json = model.to_json();
    let back = ClusterModel::from_json(&json).unwrap();
    assert_eq!(back, model);
    let d = model.discretize(&trials);
    let table = write_baltazar(&d, &model.spec());
    assert!(
        table
            .starts_with("Exp\tAction\tColor\tShape\tSize\tObjVel\tObjHandVel\tHandVel\tContact\n")
    );
    assert_eq!(read_baltazar(&table, &spec).unwrap(), d);
    // Demonstrations are discretized with the robot's own clusters: assign is what
    // discretize uses.
    for (t, dt) in trials.iter().zip(&d) {
        assert_eq!(back.assign(&t.effects), dt.effects);
    }
    let err = read_baltazar(&table.replacen("\tslow\t", "\tsluggish\t", 1), &spec)
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("sluggish") && err.contains("slow, medium, fast"),
        "{err}"
    );
    let err = ClusterModel::from_json(&json.replacen("\"ObjVel\"", "\"Speed\"", 1)).unwrap_err();
    assert!(err.to_string().contains("ObjVel"), "{err}");
}

#[test]
#[ignore = "needs the Baltazar trials: BALTAZAR_DATA=DIR holding affdata.tsv; run with --ignored"]
fn state_names_match_the_real_variables_file() {
    let Some(dir) = testsupport::prerequisite::baltazar_dir() else {
        return;
    };
    let path = dir.join("variables.tsv");
    let text = std::fs::read_to_string(&path)
        .unwrap_or_else(|e| panic!("BALTAZAR_DATA: reading {}: {e}", path.display()));
    let spec = DiscretizationSpec::default();
    let expected: Vec<(&str, Vec<String>)> = vec![
        (
            "Action",
            Action::ALL.iter().map(|a| a.name().to_string()).collect(),
        ),
        (
            "Color",
            Colour::ALL.iter().map(|c| c.name().to_string()).collect(),
        ),
        (
            "Shape",
            Shape::ALL.iter().map(|s| s.name().to_string()).collect(),
        ),
        (
            "Size",
            Size::ALL.iter().map(|s| s.name().to_string()).collect(),
        ),
        ("ObjVel", spec.obj_vel.clone()),
        ("ObjHandVel", spec.obj_hand_vel.clone()),
        ("HandVel", spec.hand_vel.clone()),
        ("Contact", spec.contact.clone()),
    ];
    for (name, states) in expected {
        let line = text
            .lines()
            .find(|l| l.split('\t').next() == Some(name))
            .unwrap_or_else(|| panic!("{name} missing from variables.tsv"));
        let file_states: Vec<String> = line
            .split('\t')
            .skip(1)
            .map(|s| s.trim().to_string())
            .collect();
        assert_eq!(file_states, states, "{name}");
    }
}
