//! The world file: the shipped default parses, and mistakes are reported with the line and
//! the field.

use robotworld::{DEFAULT_WORLD_YAML, World, WorldError};

fn with(replace: &str, by: &str) -> String {
    assert!(
        DEFAULT_WORLD_YAML.contains(replace),
        "fixture text `{replace}` not in world.yaml"
    );
    DEFAULT_WORLD_YAML.replacen(replace, by, 1)
}

fn line_of(text: &str, needle: &str) -> u64 {
    text.lines()
        .position(|l| l.contains(needle))
        .expect("needle present") as u64
        + 1
}

#[test]
fn default_world_parses_and_matches_the_design() {
    let w = World::default_world().expect("default world");
    assert_eq!(w.design.trials, 254);
    assert_eq!(w.kinds.len(), 6);
    assert_eq!(w.objects.len(), 15);
    let total: f64 = w.objects.iter().map(|o| o.weight).sum();
    assert_eq!(total, 254.0);
    // every object has a kind
    for o in &w.objects {
        assert!(w.kind(o.shape, o.size).is_some(), "{} has no kind", o.name);
    }
}

#[test]
fn unknown_field_is_reported_with_its_line() {
    let text = with("  hold_s: 2.0\n", "  hold_s: 2.0\n  grip_strength: 3\n");
    let err = World::from_yaml(&text).unwrap_err();
    let msg = err.to_string();
    match err {
        WorldError::Yaml { line, .. } => assert_eq!(line, line_of(&text, "grip_strength")),
        other => panic!("expected a YAML error, got {other:?}"),
    }
    assert!(msg.contains("grip_strength"), "{msg}");
}

#[test]
fn out_of_range_value_is_reported_with_its_line() {
    let text = with("  aperture_m: 0.1", "  aperture_m: -0.1");
    let err = World::from_yaml(&text).unwrap_err();
    let msg = err.to_string();
    match err {
        WorldError::Yaml { line, .. } => assert_eq!(line, line_of(&text, "aperture_m: -0.1")),
        other => panic!("expected a YAML error, got {other:?}"),
    }
    assert!(msg.contains("> 0"), "{msg}");
}

#[test]
fn bad_enum_value_names_the_line() {
    let text = with("colour: blue,", "colour: purple,");
    let err = World::from_yaml(&text).unwrap_err();
    match &err {
        WorldError::Yaml { line, message, .. } => {
            assert_eq!(*line, line_of(&text, "purple"));
            assert!(message.contains("purple"), "{message}");
        }
        other => panic!("expected a YAML error, got {other:?}"),
    }
}

#[test]
fn missing_field_is_an_error() {
    let text = with("  stall_s: 0.1\n", "");
    let err = World::from_yaml(&text).unwrap_err();
    assert!(err.to_string().contains("stall_s"), "{err}");
}

#[test]
fn duplicate_object_name_names_the_entry_line() {
    let text = with("name: big-yellow-box,", "name: big-green2-box,");
    let err = World::from_yaml(&text).unwrap_err();
    match err {
        WorldError::Invalid { line, field, .. } => {
            let second = text
                .lines()
                .enumerate()
                .filter(|(_, l)| l.contains("name: big-green2-box,"))
                .nth(1)
                .map(|(i, _)| i as u64 + 1);
            assert_eq!(Some(line), second);
            assert_eq!(field, "objects[1].name");
        }
        other => panic!("expected a validation error, got {other:?}"),
    }
}

#[test]
fn object_without_kind_is_an_error() {
    let start = DEFAULT_WORLD_YAML
        .find("  - { shape: box,  size: big,")
        .unwrap();
    let end = start + DEFAULT_WORLD_YAML[start..].find('\n').unwrap() + 1;
    let text = format!(
        "{}{}",
        &DEFAULT_WORLD_YAML[..start],
        &DEFAULT_WORLD_YAML[end..]
    );
    let err = World::from_yaml(&text).unwrap_err();
    match err {
        WorldError::Invalid { line, message, .. } => {
            assert_eq!(line, line_of(&text, "name: big-green2-box"));
            assert!(message.contains("no kind"), "{message}");
        }
        other => panic!("expected a validation error, got {other:?}"),
    }
}

#[test]
fn duplicate_kind_is_an_error() {
    let text = with(
        "{ shape: ball, size: medium,",
        "{ shape: ball, size: small, ",
    );
    let err = World::from_yaml(&text).unwrap_err();
    assert!(
        matches!(err, WorldError::Invalid { ref field, .. } if field == "kinds[1]" && err.to_string().contains("circle small")),
        "{err}"
    );
}

#[test]
fn unsupported_version_is_an_error() {
    let text = with("version: 1", "version: 7");
    let err = World::from_yaml(&text).unwrap_err();
    assert!(
        matches!(err, WorldError::Invalid { line: 4, .. }),
        "{err:?}"
    );
    assert!(err.to_string().contains("version 7"));
}

#[test]
fn an_action_left_without_objects_is_an_error() {
    let text = with("{ action: touch, size: big }", "{ action: touch }");
    let err = World::from_yaml(&text).unwrap_err();
    assert!(err.to_string().contains("touch"), "{err}");
}

#[test]
fn file_errors_name_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("bad-world.yaml");
    std::fs::write(&path, "version: 1\nphysics: 3\n").unwrap();
    let err = World::from_yaml_file(&path).unwrap_err();
    assert!(err.to_string().contains("bad-world.yaml"), "{err}");
    let missing = World::from_yaml_file(&dir.path().join("absent.yaml")).unwrap_err();
    assert!(matches!(missing, WorldError::Io { .. }), "{missing}");
}

#[test]
fn a_replaced_design_is_checked_like_the_file() {
    use robotworld::world::{ActionWeights, Design, Exclusion};
    use robotworld::{Action, Size};
    let w = World::default_world().unwrap();
    // Grasps only, on the two green2 boxes that remain weighted.
    let design = Design {
        trials: 10,
        action_weights: ActionWeights {
            grasp: 1.0,
            tap: 0.0,
            touch: 0.0,
        },
        exclude: vec![],
    };
    let w2 = w
        .clone()
        .with_design(design.clone(), &[("big-green2-box".into(), 7.0)])
        .unwrap();
    assert_eq!(w2.design, design);
    assert_eq!(w2.object("big-green2-box").unwrap().weight, 7.0);
    // An exclusion that leaves touch nothing is refused, naming the action.
    let none_left = Design {
        exclude: vec![
            Exclusion {
                action: Action::Touch,
                shape: None,
                size: None,
            },
            Exclusion {
                action: Action::Touch,
                shape: None,
                size: Some(Size::Big),
            },
        ],
        ..w.design.clone()
    };
    let msg = w
        .clone()
        .with_design(none_left, &[])
        .unwrap_err()
        .to_string();
    assert!(msg.contains("touch") && msg.contains("design"), "{msg}");
    // Unknown object names list the valid ones; negative weights are refused.
    let msg = w
        .clone()
        .with_design(w.design.clone(), &[("red-cube".into(), 1.0)])
        .unwrap_err()
        .to_string();
    assert!(
        msg.contains("red-cube") && msg.contains("big-yellow-ball"),
        "{msg}"
    );
    assert!(
        w.clone()
            .with_design(w.design.clone(), &[("big-yellow-ball".into(), -1.0)])
            .is_err()
    );
}
