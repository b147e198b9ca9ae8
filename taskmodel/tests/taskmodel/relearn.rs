//! The task model learned again while acting (`taskmodel::relearn`), with a counting effect
//! model written here (Laplace counts per action and object over the six (ObjVel, Contact)
//! tuples) and a trial source that replays a fixed list: the trial added is the first one
//! whose effects agree with the seen outcome, the counts after an update are the prior's
//! plus that trial, and the re-extracted model is the one extracted from the updated model
//! directly.

use std::cell::Cell;
use std::collections::BTreeMap;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use taskmodel::{
    EffectLearner, EffectModel, LearningEffectModel, Projection, RelearnConfig, RelearnError,
    Trial, TrialSource, extract,
};

use crate::common::recycling;

const OBJ_VEL: [&str; 3] = ["slow", "medium", "fast"];
const CONTACT: [&str; 2] = ["short", "long"];

/// Counts per (action, shape, size) and (ObjVel, Contact), each starting at 1.
#[derive(Clone, Debug, PartialEq, Default)]
struct Counts(BTreeMap<(String, String, String, String, String), f64>);

fn get<'a>(pairs: &'a [(&str, &str)], v: &str) -> &'a str {
    pairs
        .iter()
        .find(|(k, _)| *k == v)
        .map(|(_, s)| *s)
        .unwrap()
}

impl Counts {
    fn count(&self, key: (&str, &str, &str), vel: &str, contact: &str) -> f64 {
        1.0 + self
            .0
            .get(&(
                key.0.into(),
                key.1.into(),
                key.2.into(),
                vel.into(),
                contact.into(),
            ))
            .copied()
            .unwrap_or(0.0)
    }
}

impl EffectModel for Counts {
    fn predict(
        &self,
        evidence: &[(&str, &str)],
        effects: &[&str],
    ) -> Result<Vec<(Vec<String>, f64)>, String> {
        assert_eq!(effects, ["ObjVel", "Contact"]);
        let key = (
            get(evidence, "Action"),
            get(evidence, "Shape"),
            get(evidence, "Size"),
        );
        let total: f64 = OBJ_VEL
            .iter()
            .flat_map(|v| CONTACT.iter().map(move |c| (v, c)))
            .map(|(v, c)| self.count(key, v, c))
            .sum();
        Ok(OBJ_VEL
            .iter()
            .flat_map(|v| CONTACT.iter().map(move |c| (v, c)))
            .map(|(v, c)| {
                (
                    vec![v.to_string(), c.to_string()],
                    self.count(key, v, c) / total,
                )
            })
            .collect())
    }
}

impl LearningEffectModel for Counts {
    fn add_trials(&mut self, trials: &[Trial]) -> Result<(), String> {
        for t in trials {
            let pairs: Vec<(&str, &str)> =
                t.iter().map(|(k, v)| (k.as_str(), v.as_str())).collect();
            let key = (
                get(&pairs, "Action").to_string(),
                get(&pairs, "Shape").to_string(),
                get(&pairs, "Size").to_string(),
                get(&pairs, "ObjVel").to_string(),
                get(&pairs, "Contact").to_string(),
            );
            *self.0.entry(key).or_default() += 1.0;
        }
        Ok(())
    }
}

/// Replays (ObjVel, Contact) pairs in order, cycling, with the evidence as the rest.
struct Replay {
    effects: Vec<(&'static str, &'static str)>,
    next: Cell<usize>,
}

impl TrialSource for Replay {
    fn draw<R: Rng + ?Sized>(&self, evidence: &[(&str, &str)], _: &mut R) -> Result<Trial, String> {
        let i = self.next.get();
        self.next.set(i + 1);
        let (v, c) = self.effects[i % self.effects.len()];
        let mut t: Trial = evidence
            .iter()
            .map(|(k, s)| (k.to_string(), s.to_string()))
            .collect();
        t.push(("ObjVel".into(), v.into()));
        t.push(("Contact".into(), c.into()));
        Ok(t)
    }
}

fn replay(effects: Vec<(&'static str, &'static str)>) -> Replay {
    Replay {
        effects,
        next: Cell::new(0),
    }
}

const CONFIG: RelearnConfig = RelearnConfig {
    projection: Projection::Qp,
    every: 1,
    max_draws: 50,
};

// States: x = 4 * left + right over [E, Ball, Box, ball]; actions TcL TcR TpL TpR GrL GrR.
const BOX_EMPTY: usize = 8;
const EMPTY_EMPTY: usize = 0;
const GRL: usize = 4;

#[test]
fn a_step_adds_the_first_trial_agreeing_with_its_outcome_and_the_model_is_extracted_again() {
    let task = recycling();
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    // Grasp on a Box: (slow, short) means `same`, (medium, long) means `removed`.
    let source = replay(vec![("slow", "short"), ("medium", "long")]);
    let mut learner = EffectLearner::new(&task, Counts::default(), source, CONFIG);
    let first = learner.extract().unwrap();
    assert_eq!(
        first,
        extract(&task, &Counts::default(), Projection::Qp).unwrap()
    );

    // (Box, E) --GrL--> (E, E): the box was removed.
    learner
        .observe(BOX_EMPTY, GRL, EMPTY_EMPTY, &mut rng)
        .unwrap();
    let again = learner.refresh(1).unwrap().expect("a trial was added");
    let mut by_hand = Counts::default();
    by_hand.0.insert(
        (
            "grasp".into(),
            "box".into(),
            "medium".into(),
            "medium".into(),
            "long".into(),
        ),
        1.0,
    );
    assert_eq!(learner.model(), &by_hand);
    assert_eq!(again, extract(&task, &by_hand, Projection::Qp).unwrap());
    assert_ne!(again.tensor, first.tensor);
    // Removed for a Box under Grasp went from 1/6 + ... to (1 + 1) / 7 for that tuple.
    let removed = again.outcomes.get_by_name("Box", "Grasp").unwrap();
    assert!(
        removed.probabilities.get(taskmodel::SlotOutcome::Removed)
            > first
                .outcomes
                .get_by_name("Box", "Grasp")
                .unwrap()
                .probabilities
                .get(taskmodel::SlotOutcome::Removed)
    );
    let stats = learner.stats();
    assert_eq!(
        (stats.trials, stats.unperceived, stats.extractions),
        (1, 0, 1)
    );
    // Nothing new: the model is kept.
    assert_eq!(learner.refresh(2).unwrap(), None);
}

#[test]
fn steps_on_no_object_give_no_trial_and_impossible_steps_are_refused() {
    let task = recycling();
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let mut learner = EffectLearner::new(
        &task,
        Counts::default(),
        replay(vec![("slow", "short")]),
        CONFIG,
    );
    // Grasping the empty left slot of (E, E).
    learner
        .observe(EMPTY_EMPTY, GRL, EMPTY_EMPTY, &mut rng)
        .unwrap();
    assert_eq!(learner.refresh(1).unwrap(), None);
    // (Box, E) cannot become (Box, Box).
    let e = learner.observe(BOX_EMPTY, GRL, 10, &mut rng).unwrap_err();
    assert!(matches!(e, RelearnError::NoOutcome { .. }), "{e}");
    // A source that shows only (slow, short), `same` for a grasped Box, never `removed`: the
    // observation is counted unperceived.
    learner
        .observe(BOX_EMPTY, GRL, EMPTY_EMPTY, &mut rng)
        .unwrap();
    assert_eq!(learner.stats().unperceived, 1);
    assert_eq!(learner.refresh(2).unwrap(), None);
}

#[test]
fn with_every_two_the_trials_wait_for_the_second_episode() {
    let task = recycling();
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let config = RelearnConfig { every: 2, ..CONFIG };
    let mut learner = EffectLearner::new(
        &task,
        Counts::default(),
        replay(vec![("medium", "long")]),
        config,
    );
    learner
        .observe(BOX_EMPTY, GRL, EMPTY_EMPTY, &mut rng)
        .unwrap();
    assert_eq!(learner.refresh(1).unwrap(), None);
    learner
        .observe(BOX_EMPTY, GRL, EMPTY_EMPTY, &mut rng)
        .unwrap();
    assert!(learner.refresh(2).unwrap().is_some());
    assert_eq!(learner.stats().trials, 2);
    assert_eq!(learner.stats().extractions, 1);
}
