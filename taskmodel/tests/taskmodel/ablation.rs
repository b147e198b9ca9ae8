//! The ablation model (no knowledge of the objects) against rows worked out by hand on the
//! recycling task.

use crate::common::recycling;
use taskmodel::uniform_outcome_model;

#[test]
fn every_action_on_an_object_has_a_third_of_each_outcome() {
    let t = recycling();
    let m = uniform_outcome_model(&t);
    m.validate().unwrap();
    let s = |name: &str| t.parse_state(name).unwrap();
    let a = |name: &str| t.action_index(name).unwrap();
    let inv = t.invalid_state();
    let third = 1.0 / 3.0;
    // A touch of a Large Ball is certain removal in the task file; here it is not.
    let x = s("(Ball, Box)");
    for act in ["TcL", "TpL", "GrL"] {
        let row = &m.p[a(act)][x];
        assert!((row[s("(E, Box)")] - third).abs() < 1e-12, "{act}: {row:?}");
        assert!((row[x] - third).abs() < 1e-12, "{act}");
        assert!((row[inv] - third).abs() < 1e-12, "{act}");
    }
    // Acting on an empty slot, and in the invalid state, changes nothing.
    assert_eq!(m.p[a("TcR")][s("(Ball, E)")][s("(Ball, E)")], 1.0);
    for act in 0..6 {
        assert_eq!(m.p[act][inv][inv], 1.0);
        assert_eq!(m.p[act][0][0], 1.0);
    }
}

#[test]
fn the_primitives_on_a_slot_are_indistinguishable() {
    let t = recycling();
    let m = uniform_outcome_model(&t);
    let a = |name: &str| t.action_index(name).unwrap();
    for x in 0..t.num_states() {
        assert_eq!(m.p[a("TcL")][x], m.p[a("GrL")][x]);
        assert_eq!(m.p[a("TpR")][x], m.p[a("GrR")][x]);
    }
}
