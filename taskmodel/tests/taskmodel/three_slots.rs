//! Another task, declared without code changes: three slots, other objects, another
//! effect vocabulary, a mirror that swaps the outer slots, and a quirk on the middle slot.
#![allow(clippy::needless_range_loop)]

use taskmodel::*;

const TABLE_TASK: &str = r#"
name: kitchen
description: clear a table of cups and plates
slots: [A, B, C]
objects:
  - {name: E, empty: true}
  - {name: Cup, label: cup, features: {Form: cylinder}}
  - {name: Plate, label: plate, features: {Form: flat}}
invalid_state: BROKEN
network:
  action_variable: Motion
  effects: [Moved]
  states:
    Motion: [push, lift]
    Form: [cylinder, flat]
    Moved: ["no", "yes"]
primitives:
  - {name: Push, network_action: push}
  - {name: Lift, network_action: lift}
actions:
  - {name: PushA, primitive: Push, slot: A}
  - {name: PushB, primitive: Push, slot: B}
  - {name: PushC, primitive: Push, slot: C}
  - {name: LiftA, primitive: Lift, slot: A}
  - {name: LiftB, primitive: Lift, slot: B}
  - {name: LiftC, primitive: Lift, slot: C}
outcomes:
  - primitive: Lift
    objects: [Cup]
    cases:
      - {when: {Moved: "yes"}, then: removed}
      - {otherwise: same}
  - primitive: Lift
    objects: [Plate]
    fixed: {removed: 0.5, invalid: 0.5}
  - primitive: Push
    objects: [Cup]
    cases:
      - {when: {Moved: "yes"}, then: invalid}
      - {when: {Moved: "no"}, then: same}
  - primitive: Push
    objects: [Plate]
    cases:
      - {otherwise: same}
equalities:
  - name: outer slots swap
    mirror: {A: C, C: A}
quirks:
  - name: middle lift blocked
    action: LiftB
    objects: [Cup]
    occupied: [A]
    empty: [C]
    outcome: {invalid: 1.0}
"#;

/// P(Moved = yes | push, cylinder) = 0.3, P(Moved = yes | lift, cylinder) = 0.8; the model
/// is never asked about plates beyond Push (Lift on Plate is fixed).
struct KitchenModel;

impl EffectModel for KitchenModel {
    fn predict(
        &self,
        evidence: &[(&str, &str)],
        effects: &[&str],
    ) -> Result<Vec<(Vec<String>, f64)>, String> {
        assert_eq!(effects, ["Moved"]);
        let yes = match evidence {
            [("Motion", "push"), ("Form", "cylinder")] => 0.3,
            [("Motion", "lift"), ("Form", "cylinder")] => 0.8,
            [("Motion", "push"), ("Form", "flat")] => 0.6,
            other => return Err(format!("unexpected query {other:?}")),
        };
        Ok(vec![
            (vec!["no".into()], 1.0 - yes),
            (vec!["yes".into()], yes),
        ])
    }
}

fn task() -> Task {
    Task::from_yaml(TABLE_TASK, "kitchen.yaml").unwrap()
}

#[test]
fn states_of_three_slots() {
    let t = task();
    assert_eq!(t.num_states(), 28);
    assert_eq!(t.invalid_state(), 27);
    assert_eq!(t.state_name(27), "BROKEN");
    // x = 9 iA + 3 iB + iC over [E, Cup, Plate].
    assert_eq!(t.parse_state("(Cup, E, Plate)"), Some(9 + 2));
    assert_eq!(t.state_name(9 * 2 + 3 + 2), "(Plate, Cup, Plate)");
    for x in 0..27 {
        assert_eq!(t.parse_state(&t.state_name(x)), Some(x));
    }
}

#[test]
fn extraction_by_hand() {
    let t = task();
    let ex = extract(&t, &KitchenModel, Projection::Qp).unwrap();
    let p = &ex.tensor.p;
    ex.tensor.validate().unwrap();
    let s = |name: &str| t.parse_state(name).unwrap();
    let a = |name: &str| t.action_index(name).unwrap();
    // Lifting a cup in B: removed 0.8, same 0.2; the other slots stay.
    let x = s("(Plate, Cup, E)");
    assert!((p[a("LiftB")][x][s("(Plate, E, E)")] - 0.8).abs() < 1e-9);
    assert!((p[a("LiftB")][x][x] - 0.2).abs() < 1e-9);
    // Pushing a cup: invalid 0.3. Pushing a plate: always the same (the model's 0.6 "moved"
    // maps to same).
    assert!((p[a("PushC")][s("(E, E, Cup)")][27] - 0.3).abs() < 1e-9);
    assert!((p[a("PushA")][s("(Plate, E, E)")][s("(Plate, E, E)")] - 1.0).abs() < 1e-9);
    // Lifting a plate is fixed: half removed, half broken.
    assert!((p[a("LiftA")][s("(Plate, Cup, Cup)")][s("(E, Cup, Cup)")] - 0.5).abs() < 1e-9);
    // Empty slots and the invalid state loop.
    for act in 0..6 {
        assert_eq!(p[act][0][0], 1.0);
        assert_eq!(p[act][27][27], 1.0);
    }
    assert!(ex.report.frobenius < 1e-7);
    let md = outcome_table_markdown(&t, &ex.outcomes);
    assert!(md.contains("| cup | Lift | 0.80 | 0.20 | 0 |"), "{md}");
    assert_eq!(slot_diagrams(&t, &ex.tensor).len(), 6);
}

#[test]
fn mirror_of_outer_slots_holds_after_qp() {
    let t = task();
    let ex = extract(&t, &KitchenModel, Projection::Normalize).unwrap();
    let mut raw = ex.raw.clone();
    // Break the symmetry in one row: PushA on (Cup, E, E) is made less risky than PushC on (E, E, Cup).
    let x = t.parse_state("(Cup, E, E)").unwrap();
    raw.p[0][x][27] = 0.1;
    raw.p[0][x][x] = 0.9;
    let (p, report) = project(&t, &raw, Projection::Qp).unwrap();
    let mx = t.parse_state("(E, E, Cup)").unwrap();
    // The tied pair settles halfway: invalid (0.1 + 0.3) / 2.
    assert!((p.p[0][x][27] - 0.2).abs() < 1e-8, "{}", p.p[0][x][27]);
    assert!((p.p[2][mx][27] - 0.2).abs() < 1e-8);
    assert!((report.max_abs - 0.1).abs() < 1e-8, "{report:?}");
    assert!(report.max_equality_violation < 1e-9);
}

#[test]
fn quirk_conditions_on_occupied_and_empty_slots() {
    let t = task();
    let ex = extract(&t, &KitchenModel, Projection::Normalize).unwrap();
    let truth = true_world(&t, &ex.tensor).unwrap();
    let lift_b = t.action_index("LiftB").unwrap();
    let mut changed = Vec::new();
    for a in 0..6 {
        for x in 0..28 {
            if truth.p[a][x] != ex.tensor.p[a][x] {
                changed.push((a, t.state_name(x)));
            }
        }
    }
    assert_eq!(
        changed,
        [
            (lift_b, "(Cup, Cup, E)".to_string()),
            (lift_b, "(Plate, Cup, E)".to_string())
        ]
    );
    assert_eq!(
        truth.p[lift_b][t.parse_state("(Cup, Cup, E)").unwrap()][27],
        1.0
    );
}
