//! The report's sections after section 8's count model: experimentation through the
//! affordance network beside the count model (8.1, `experimentation_compare`) and the
//! count model against its ε, prior strength and episode length (8.2, the sweep
//! `experimentation_sensitivity` through `sweep_summary`). Kept apart from `report.rs` so
//! that the report's inputs and figures for them are declared in one place.

use engine::{InputSpec, StageContext, StageError};

use super::report::{figure, input, section};

/// The figures of section 8.1, as (input, output file name) pairs.
pub(super) const COMPARE_FIGURES: [(&str, &str); 2] = [
    (
        "experimentation_compare_loss_svg",
        "experimentation_compare_loss.svg",
    ),
    (
        "experimentation_compare_correct_svg",
        "experimentation_compare_correct.svg",
    ),
];

/// The report's inputs for sections 8.1 and 8.2.
pub(super) const COMPARE_INPUTS: [InputSpec; 4] = [
    input(
        "experimentation_compare",
        "experimentation through the network beside the count model (experimentation_compare.markdown)",
    ),
    input(
        "experimentation_compare_loss_svg",
        "value loss before and after acting per level, both variants (experimentation_compare.loss_svg)",
    ),
    input(
        "experimentation_compare_correct_svg",
        "states correct before and after acting per level, both variants (experimentation_compare.correct_svg)",
    ),
    input(
        "experimentation_sweep",
        "the count model against ε, prior strength and episode length (experimentation_sweep.markdown, over the sweep experimentation_sensitivity)",
    ),
];

/// Sections 8.1 and 8.2.
pub(super) fn experimentation_more_sections(
    out: &mut String,
    ctx: &StageContext<'_>,
) -> Result<(), StageError> {
    out.push_str("### 8.1 Through the affordance network\n\n");
    figure(
        out,
        ctx,
        COMPARE_FIGURES[0].0,
        "Experimentation: value loss before and after acting, count model and network",
    );
    figure(
        out,
        ctx,
        COMPARE_FIGURES[1].0,
        "Experimentation: states correct before and after acting, count model and network",
    );
    section(out, ctx, "experimentation_compare", 3)?;
    out.push_str("### 8.2 The count model against ε, prior strength and episode length\n\n");
    out.push_str(
        "ε = 0.1, a prior worth 5 observations per state and action and at most 10 actions \
         per episode are not given by the paper (*chosen*); the sweep \
         `experimentation_sensitivity` runs the count model's 80 runs with each of them \
         changed in turn.\n\n",
    );
    section(out, ctx, "experimentation_sweep", 3)
}
