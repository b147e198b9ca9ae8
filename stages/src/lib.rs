//! The paper's pipeline stages: thin adapters from typed params and input artifacts to the
//! science crates (`bayesnet`, `robotworld`, `taskmodel`, `irl`, `figures`, `archive`),
//! returning artifacts. The engine knows nothing of robots; this crate is where the two meet.
//!
//! * [`affordance`]: the first half of the paper (Sec. II, IV, V): simulated or imported robot
//!   trials, discretization, the learned affordance network, action recognition.
//! * [`task`]: the second half (Sec. III–V): transition extraction for the recycling game,
//!   Bayesian IRL, Table I, Fig. 9, the end-to-end experiment and the report.
//! * [`pairs`]: the recognised state-action pairs handed from the first half to the second.
//! * [`outputs`]: the two conventions of published outputs (a result as Markdown, CSV and a
//!   JSON summary; a drawing as SVG and PNG), each as its spec and its writer.
//! * [`sweep`]: summaries of a sweep's members (tables and heat maps over grid keys), for the
//!   report and `pipeline exp plot`.
//! * [`robustness`]: a sweep's members counted against criteria on their metrics, with
//!   intervals (the headline's robustness over pipeline seeds).

pub mod affordance;
pub mod code;
pub mod effects;
pub mod interval;
pub mod limits;
pub mod outputs;
pub mod pairs;
pub mod recording;
pub mod robustness;
pub mod sweep;
pub mod task;

use engine::Registry;

/// Registers every science stage kind (the tables of [`affordance`] and [`task`] say what
/// each does).
pub fn register(reg: &mut Registry) {
    use affordance::{demonstrations, discretize, import, learn, recognition};
    use affordance::{recognition_sweep, simulate, update};
    use task::{
        experimentation, experimentation_compare, experimentation_network, extract, fig7, fig9,
        fig9_models, imitate,
    };
    use task::{held_out, report, table1, undemonstrated};
    // The first half: trials, the affordance network, recognition, demonstrations.
    reg.register_stage(simulate::SimulateTrials);
    reg.register_stage(discretize::Discretize);
    reg.register_stage(import::ImportTrials);
    reg.register_stage(learn::LearnAffordances);
    reg.register_stage(update::UpdateAffordances);
    reg.register_stage(recognition::Recognition);
    reg.register_stage(recognition_sweep::RecognitionPointStage);
    reg.register_stage(recognition_sweep::RecognitionSensitivity);
    reg.register_stage(demonstrations::RecordDemonstrations);
    reg.register_stage(demonstrations::ImportDemonstrations);
    // The second half: the task model, BIRL and its experiments, the report.
    reg.register_stage(extract::ExtractTransitions);
    reg.register_stage(table1::Table1);
    reg.register_stage(fig7::Fig7);
    reg.register_stage(fig9::Fig9Trial);
    reg.register_stage(fig9::Fig9);
    reg.register_stage(fig9_models::Fig9Models);
    reg.register_stage(imitate::Imitate);
    reg.register_stage(undemonstrated::Undemonstrated);
    reg.register_stage(held_out::HeldOut);
    reg.register_stage(experimentation::ExperimentationRun);
    reg.register_stage(experimentation::Experimentation);
    reg.register_stage(experimentation_network::ExperimentationNetworkRun);
    reg.register_stage(experimentation_compare::ExperimentationCompare);
    reg.register_stage(report::Report);
    reg.register_stage(sweep::SweepSummary);
    reg.register_stage(robustness::Robustness);
    // Every kind's code digest (build.rs): a change of the code a kind runs changes its keys.
    for name in reg.names() {
        if let Some(code) = code::of(name) {
            reg.set_code(name, code);
        }
    }
}
