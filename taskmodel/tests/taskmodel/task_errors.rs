//! Task files that are wrong say where and what would be valid.

use taskmodel::{Task, TaskError};

/// The shipped task file with one substring replaced (which must occur).
fn variant(from: &str, to: &str) -> Result<Task, TaskError> {
    assert!(
        crate::common::TASK_YAML.contains(from),
        "fixture text `{from}` not found"
    );
    Task::from_yaml(&crate::common::TASK_YAML.replacen(from, to, 1), "task.yaml")
}

fn line_of(needle: &str) -> u64 {
    crate::common::TASK_YAML
        .lines()
        .position(|l| l.contains(needle))
        .unwrap() as u64
        + 1
}

#[test]
fn unknown_field_is_a_syntax_error_with_location() {
    let e = variant("invalid_state: INV", "invalid_state: INV\ncolour: red").unwrap_err();
    let msg = e.to_string();
    assert!(matches!(e, TaskError::Syntax { .. }));
    assert!(msg.starts_with("task.yaml: not a valid task file"), "{msg}");
    assert!(msg.contains("colour"), "{msg}");
    let line = line_of("invalid_state: INV") + 1;
    assert!(
        msg.contains(&line.to_string()),
        "should point at line {line}: {msg}"
    );
}

#[test]
fn unknown_slot_in_an_action() {
    let e = variant(
        "{name: TpR, primitive: Tap, slot: Right}",
        "{name: TpR, primitive: Tap, slot: Middle}",
    )
    .unwrap_err();
    let TaskError::Invalid {
        line,
        field,
        message,
        ..
    } = &e
    else {
        panic!("{e}")
    };
    assert_eq!(
        *line,
        Some(line_of("{name: TpR, primitive: Tap, slot: Right}"))
    );
    assert_eq!(field, "actions[3].slot");
    assert!(
        message.contains("unknown slot `Middle`; declared: Left, Right"),
        "{e}"
    );
    assert!(
        e.to_string()
            .starts_with(&format!("task.yaml:{}: `actions[3].slot`", line.unwrap())),
        "{e}"
    );
}

#[test]
fn bad_feature_state_lists_valid_states() {
    let e = variant("{Shape: box, Size: medium}", "{Shape: box, Size: huge}")
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("objects[2].features.Size")
            && e.contains("`huge` is not a state of Size; valid: small, medium, big"),
        "{e}"
    );
}

#[test]
fn uncovered_effect_combination() {
    let e = variant(
        "      - {when: {ObjVel: slow}, then: same}\n  - primitive: Tap",
        "  - primitive: Tap",
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("outcomes[2].cases")
            && e.contains("no case covers the effects (ObjVel=slow, Contact=short)"),
        "{e}"
    );
}

#[test]
fn unreachable_case() {
    let e = variant(
        "      - {when: {ObjVel: fast}, then: removed}",
        "      - {otherwise: removed}\n      - {when: {ObjVel: fast}, then: removed}",
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("`otherwise` must be the last case"), "{e}");
    let e = variant(
        "      - {when: {ObjVel: medium}, then: invalid}",
        "      - {when: {ObjVel: [medium, slow]}, then: invalid}",
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("outcomes[2].cases[2]") && e.contains("never applies"),
        "{e}"
    );
}

#[test]
fn missing_and_duplicate_rules() {
    let e = variant(
        "    objects: [Box, ball]\n    cases:",
        "    objects: [Box]\n    cases:",
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("no outcome rule for: Touch on ball"), "{e}");
    let e = variant("    objects: [Box, Ball]", "    objects: [Box, Ball, ball]")
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("Tap on ball already has a rule (outcomes[2] at line"),
        "{e}"
    );
}

#[test]
fn fixed_distribution_must_sum_to_one() {
    let e = variant("fixed: {removed: 1.0}", "fixed: {removed: 0.7, same: 0.2}")
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("outcomes[4].fixed") && e.contains("must be 1"),
        "{e}"
    );
}

#[test]
fn mirror_needs_matching_actions() {
    let e = variant("  - {name: GrR, primitive: Grasp, slot: Right}\n", "")
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("equalities[0].mirror")
            && e.contains("action `GrL` (Grasp on Left) has no mirror image"),
        "{e}"
    );
}

#[test]
fn equality_entry_with_unknown_state() {
    let text = crate::common::TASK_YAML.replace(
        "\nequalities:\n",
        "\nequalities:\n  - name: oops\n    entries:\n      - {action: TpR, from: \"(Box, bal)\", to: INV}\n      - {action: TpR, from: INV, to: INV}\n",
    );
    let e = Task::from_yaml(&text, "task.yaml").unwrap_err().to_string();
    assert!(
        e.contains("equalities[0].entries[0].from")
            && e.contains("unknown state `(Box, bal)`")
            && e.contains("or INV"),
        "{e}"
    );
}

#[test]
fn quirk_on_its_own_slot_is_rejected() {
    let e = variant("occupied: [Left]", "occupied: [Right]")
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("quirks[0].occupied[0]") && e.contains("is the slot the action acts on"),
        "{e}"
    );
}

#[test]
fn exactly_one_empty_object() {
    let e = variant("    empty: true\n", "").unwrap_err().to_string();
    assert!(e.contains("mark exactly one object `empty: true`"), "{e}");
}

#[test]
fn duplicate_names() {
    let e = variant("slots: [Left, Right]", "slots: [Left, Left]")
        .unwrap_err()
        .to_string();
    assert!(e.contains("`Left` is declared twice"), "{e}");
    let e = variant("  - name: Ball\n", "  - name: \"Ball,2\"\n")
        .unwrap_err()
        .to_string();
    assert!(e.contains("is not a valid name"), "{e}");
}

#[test]
fn unreadable_file() {
    let e = Task::from_path("/nonexistent/task.yaml")
        .unwrap_err()
        .to_string();
    assert!(
        e.starts_with("cannot read task file /nonexistent/task.yaml"),
        "{e}"
    );
}

#[test]
fn from_path_reads_the_shipped_file() {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../datasets/recycling/task.yaml"
    );
    let task = Task::from_path(path).unwrap();
    assert_eq!(task, crate::common::recycling());
}
