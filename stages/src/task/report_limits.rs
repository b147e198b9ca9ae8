//! The report's robustness and limits (issue 26, items 5 and 7): the headline row of the
//! recognition band and Fig. 9 over 20 simulated robots (the `robots` sweep, counted by the
//! `robustness` kind), section 9 with its table, and section 10: the shipped three-slot task
//! (its Table I and Fig. 9, with what they say computed from their summaries), and several
//! states left out at once on the extracted model and on the model without affordances
//! (`held_out`). A section module of `report`, which owns the inputs and the order.

use engine::{StageContext, StageError};
use figures::format_fixed;

use super::fig9::Fig9Summary;
use super::report::{Headline, Target, json, section};
use super::table1::Table1Summary;
use crate::interval::count_with_interval;
use crate::robustness::RobustnessSummary;

/// The headline row of robustness over robots, when the `robots_summary` input is connected.
pub(super) fn robots_row(h: &mut Headline<'_>) -> Result<(), StageError> {
    let Some(s): Option<RobustnessSummary> = json(h.ctx, "robots_summary")? else {
        return Ok(());
    };
    let members = s.counts.first().map_or(0, |c| c.members);
    let parts: Vec<String> = s
        .counts
        .iter()
        .map(|c| {
            let missing = if c.missing.is_empty() {
                String::new()
            } else {
                format!(" (missed at {} {})", s.key, c.missing.join(", "))
            };
            format!(
                "{}: {} {}s{missing}",
                c.criterion.label,
                count_with_interval(c.passing, c.members),
                s.key
            )
        })
        .collect();
    h.row(
        format!("Robustness over robots: recognition and Fig. 9 at {members} pipeline seeds"),
        "one robot (Baltazar); no spread over robots".to_string(),
        parts.join("; "),
        Target::none(),
        "beyond the paper (section 9): each pipeline seed is another simulated robot with \
         its own trials, network and model; the calibration and the Fig. 9 row above are \
         judged at seed 2007 only"
            .to_string(),
    )
}

/// Section 9: the robustness table over the robots.
pub(super) fn robustness_section(
    out: &mut String,
    ctx: &StageContext<'_>,
) -> Result<(), StageError> {
    out.push_str("## 9. Robustness over robots: other pipeline seeds (beyond the paper)\n\n");
    section(out, ctx, "robots", 2)
}

/// Section 10: what the reproduction does not carry: a three-slot task, several states left
/// out at once, and the affordances ablated.
pub(super) fn limits_section(out: &mut String, ctx: &StageContext<'_>) -> Result<(), StageError> {
    out.push_str("## 10. Limits\n\n");
    out.push_str("### 10.1 A three-slot task\n\n");
    out.push_str(
        "The task file format declares a task of any number of slots without code: \
         `datasets/three-slots/task.yaml` is the recycling game with a middle slot (the same \
         objects, network vocabulary and operator mapping), and `datasets/three-slots/demos.yaml` \
         its Table I read the same way (Demo1: every correct action on an occupied slot; \
         Demo2: the leftmost action, (E, E, Ball) left out, (Ball, Ball, Ball) shown as GrR). \
         The world model is extracted from the same affordance network.\n\n",
    );
    let table1: Option<Table1Summary> = json(ctx, "three_slots_table1_summary")?;
    let fig9: Option<Fig9Summary> = json(ctx, "three_slots_fig9_summary")?;
    if let Some(t) = &table1 {
        out.push_str(&three_slot_table1(t));
    }
    if let Some(f) = &fig9 {
        out.push_str(&three_slot_fig9(f));
    }
    section(out, ctx, "three_slots_table1", 3)?;
    section(out, ctx, "three_slots_fig9", 3)?;
    out.push_str("### 10.2 Several states left out, and the affordances ablated\n\n");
    section(out, ctx, "held_out", 3)
}

/// What Table I on three slots says, from its summary.
fn three_slot_table1(t: &Table1Summary) -> String {
    let exp = |e: &super::table1::ExperimentSummary| {
        format!(
            "{}/{} states at the stage seed, all states at {} derived seeds",
            e.own.matching,
            e.own.scored,
            count_with_interval(e.seeds_passing, e.seeds)
        )
    };
    let failing = |e: &super::table1::ExperimentSummary| {
        if e.own.failing.is_empty() {
            String::new()
        } else {
            format!(" (failing at the stage seed: {})", e.own.failing.join("; "))
        }
    };
    format!(
        "Table I on three slots: Exp. 1 (criterion: {}) {}{}; Exp. 2 (criterion: {}) {}{}.\n\n",
        t.exp1.criterion,
        exp(&t.exp1),
        failing(&t.exp1),
        t.exp2.criterion,
        exp(&t.exp2),
        failing(&t.exp2),
    )
}

/// What Fig. 9 on three slots says, from its summary.
fn three_slot_fig9(f: &Fig9Summary) -> String {
    let means: Vec<String> = f
        .rates
        .iter()
        .map(|r| {
            format!(
                "{} % at {} %",
                format_fixed(r.mean, 2),
                format_fixed(100.0 * r.error_rate, 0)
            )
        })
        .collect();
    format!(
        "Fig. 9 on three slots ({} trials, uniform errors): mean wrong actions {}; the \
         target (≤ {} % at every rate ≤ {} %) is {}.\n\n",
        f.trials,
        means.join(", "),
        f.target_percent,
        format_fixed(100.0 * f.target_max_rate, 0),
        if f.target_met { "met" } else { "missed" }
    )
}
