//! What an action can do to the object in the slot it acts on: the three per-slot outcomes
//! (removed, same, invalid) and a distribution over them.

use serde::{Deserialize, Serialize};

/// The effect of one action on the slot it acts on, as the task's operator defines it
/// (docs/modelling.md §4): the object leaves the table the intended way (`removed`, the slot becomes
/// empty), nothing changes (`same`), or the action goes wrong (`invalid`, the whole task goes
/// to the invalid state).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SlotOutcome {
    Removed,
    /// Written `same` or `unchanged` in task files.
    #[serde(alias = "unchanged")]
    Same,
    Invalid,
}

impl SlotOutcome {
    /// All outcomes in the fixed order used by tables and diagrams.
    pub const ALL: [SlotOutcome; 3] = [
        SlotOutcome::Removed,
        SlotOutcome::Same,
        SlotOutcome::Invalid,
    ];

    /// The lower-case name used in task files and tables.
    pub fn name(self) -> &'static str {
        match self {
            SlotOutcome::Removed => "removed",
            SlotOutcome::Same => "same",
            SlotOutcome::Invalid => "invalid",
        }
    }
}

impl std::fmt::Display for SlotOutcome {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Probabilities (or, before normalisation, raw masses) of the three slot outcomes.
/// In task files an omitted outcome has probability 0: `{removed: 1.0}`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OutcomeDist {
    #[serde(default)]
    pub removed: f64,
    #[serde(default, alias = "unchanged")]
    pub same: f64,
    #[serde(default)]
    pub invalid: f64,
}

impl OutcomeDist {
    /// The distribution that puts all mass on `outcome`.
    pub fn certain(outcome: SlotOutcome) -> Self {
        let mut d = OutcomeDist::default();
        *d.get_mut(outcome) = 1.0;
        d
    }

    pub fn get(&self, outcome: SlotOutcome) -> f64 {
        match outcome {
            SlotOutcome::Removed => self.removed,
            SlotOutcome::Same => self.same,
            SlotOutcome::Invalid => self.invalid,
        }
    }

    pub fn get_mut(&mut self, outcome: SlotOutcome) -> &mut f64 {
        match outcome {
            SlotOutcome::Removed => &mut self.removed,
            SlotOutcome::Same => &mut self.same,
            SlotOutcome::Invalid => &mut self.invalid,
        }
    }

    /// Sum of the three masses, in the fixed order removed, same, invalid.
    pub fn total(&self) -> f64 {
        self.removed + self.same + self.invalid
    }

    /// The masses divided by their total; `None` when the total is not positive.
    pub fn normalized(&self) -> Option<OutcomeDist> {
        let t = self.total();
        if t > 0.0 && t.is_finite() {
            Some(OutcomeDist {
                removed: self.removed / t,
                same: self.same / t,
                invalid: self.invalid / t,
            })
        } else {
            None
        }
    }

    /// Outcomes with positive mass, in [`SlotOutcome::ALL`] order.
    pub fn support(&self) -> Vec<SlotOutcome> {
        SlotOutcome::ALL
            .into_iter()
            .filter(|&o| self.get(o) > 0.0)
            .collect()
    }
}
