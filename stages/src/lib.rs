//! The paper's pipeline stages: thin adapters from typed params and input artifacts to the
//! science crates (`bayesnet`, `robotworld`, `taskmodel`, `irl`, `figures`, `archive`),
//! returning artifacts. The engine knows nothing of robots; this crate is where the two meet.
//!
//! * [`affordance`]: the first half of the paper (Sec. II, IV, V): simulated or imported robot
//!   trials, discretization, the learned affordance network, action recognition.
//! * [`task`]: the second half (Sec. III–V): transition extraction for the recycling game,
//!   Bayesian IRL, Table I, Fig. 9, the end-to-end experiment and the report.
//! * [`pairs`]: the recognised state-action pairs handed from the first half to the second.
//! * [`sweep`]: summaries of a sweep's members (tables and heat maps over grid keys), for the
//!   report and `pipeline exp plot`.

pub mod affordance;
pub mod code;
pub mod effects;
pub mod limits;
pub mod outputs;
pub mod pairs;
pub mod sweep;
pub mod task;

use engine::Registry;

/// Registers every science stage kind.
pub fn register(reg: &mut Registry) {
    affordance::register(reg);
    task::register(reg);
    reg.register_stage(sweep::SweepSummary);
    // Every kind's code digest (build.rs): a change of the code a kind runs changes its keys.
    for name in reg.names() {
        if let Some(code) = code::of(name) {
            reg.set_code(name, code);
        }
    }
}
