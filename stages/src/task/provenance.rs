//! The status of each headline result, applied by the report's definitions to what was set
//! and on what, rather than written by hand per row:
//!
//! - **calibrated**: a setting was tuned by looking at this very result, so that it lands on
//!   the paper's figure;
//! - **chosen**: no setting was tuned on it, but it depends on a value the paper does not
//!   give and moves with it (the row says how; for Fig. 9 the report computes whether the
//!   other error model meets the same target and adds the error model here when it does not);
//! - **reproduced**: neither.
//!
//! [`SETTINGS`] is the one place that says which setting was tuned on which result and which
//! results a chosen value moves; `docs/modelling.md` gives each its source.

/// A headline result.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Finding {
    Recognition,
    WorldModel,
    Exp1,
    Exp2,
    Fig9,
}

/// How a setting relates to the results.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Setting {
    /// Tuned by looking at this result.
    TunedOn(Finding),
    /// A value the paper does not give that moves these results (with no tuning on them).
    Moves(&'static [Finding]),
}

/// Every setting that decides a headline status: (what, how it relates to the results).
pub const SETTINGS: &[(&str, Setting)] = &[
    (
        "the viewpoint's noise terms and the demonstrator's speed (`datasets/world.yaml`), \
         set by a search aiming at 12.5 %",
        Setting::TunedOn(Finding::Recognition),
    ),
    (
        "η (the paper gives none), set by looking at Exp. 2",
        Setting::TunedOn(Finding::Exp2),
    ),
    (
        "refine_map (the refined MAP reward), switched on by looking at Exp. 2",
        Setting::TunedOn(Finding::Exp2),
    ),
    (
        "the operator's mapping from predicted effects to slot outcomes \
         (`datasets/recycling/task.yaml`), this project's reading of the paper",
        Setting::Moves(&[Finding::WorldModel]),
    ),
];

/// A result's status and the settings that make it so.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Status {
    pub label: Label,
    pub because: Vec<String>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Label {
    Reproduced,
    Calibrated,
    Chosen,
}

impl Label {
    pub fn word(self) -> &'static str {
        match self {
            Label::Reproduced => "reproduced",
            Label::Calibrated => "calibrated",
            Label::Chosen => "chosen",
        }
    }
}

/// The status of `result` by [`SETTINGS`], with `also_chosen` (values the report found to
/// move it in this run, e.g. Fig. 9's error model) counted as chosen settings.
pub fn status_of(result: Finding, also_chosen: &[String]) -> Status {
    let tuned: Vec<String> = SETTINGS
        .iter()
        .filter(|(_, s)| *s == Setting::TunedOn(result))
        .map(|(what, _)| what.to_string())
        .collect();
    if !tuned.is_empty() {
        return Status {
            label: Label::Calibrated,
            because: tuned,
        };
    }
    let mut chosen: Vec<String> = SETTINGS
        .iter()
        .filter(|(_, s)| matches!(s, Setting::Moves(rs) if rs.contains(&result)))
        .map(|(what, _)| what.to_string())
        .collect();
    chosen.extend(also_chosen.iter().cloned());
    Status {
        label: if chosen.is_empty() {
            Label::Reproduced
        } else {
            Label::Chosen
        },
        because: chosen,
    }
}

impl Status {
    /// "**calibrated**: A; B" (or "**reproduced**"), then `note` (what else the row says).
    pub fn cell(&self, note: &str) -> String {
        let mut out = format!("**{}**", self.label.word());
        if !self.because.is_empty() {
            out.push_str(": ");
            out.push_str(&self.because.join("; "));
        }
        if !note.is_empty() {
            out.push_str(if self.because.is_empty() { " " } else { "; " });
            out.push_str(note);
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_setting_tuned_on_a_result_makes_it_calibrated() {
        let s = status_of(Finding::Exp2, &[]);
        assert_eq!(s.label, Label::Calibrated);
        assert_eq!(s.because.len(), 2, "η and refine_map");
        assert_eq!(
            status_of(Finding::Recognition, &[]).label,
            Label::Calibrated
        );
    }

    #[test]
    fn a_moving_value_makes_chosen_and_nothing_makes_reproduced() {
        assert_eq!(status_of(Finding::WorldModel, &[]).label, Label::Chosen);
        assert_eq!(status_of(Finding::Exp1, &[]).label, Label::Reproduced);
        assert_eq!(status_of(Finding::Fig9, &[]).label, Label::Reproduced);
        let s = status_of(Finding::Fig9, &["the error model".into()]);
        assert_eq!(s.label, Label::Chosen);
        assert!(s.cell("x").starts_with("**chosen**: the error model; x"));
    }
}
