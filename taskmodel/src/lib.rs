//! The task model of "Affordance-based imitation learning in robots" (Lopes, Melo, Montesano,
//! IROS 2007): a declarative task (the recycling game or any other slot task), the
//! extraction of its transition model `P[a][x][y]` from an effect model (the affordance
//! network, reached through [`EffectModel`]), the normalisation or Clarabel QP projection that
//! makes it row-stochastic, the simulated true world with the declared quirks, tables and
//! Fig. 6-style diagrams, the Table I demonstrations, and policies executed in a world
//! (sampled rollouts and the exact time-to-goal distribution).
//!
//! ```no_run
//! use taskmodel::{Task, DemoTable, Projection, extract};
//! # struct Net;
//! # impl taskmodel::EffectModel for Net {
//! #     fn predict(&self, _: &[(&str, &str)], _: &[&str]) -> Result<Vec<(Vec<String>, f64)>, String> { unimplemented!() }
//! # }
//! let task = Task::from_path("datasets/recycling/task.yaml")?;
//! let model = extract(&task, &Net, Projection::Qp)?;
//! let demos = DemoTable::from_path("datasets/recycling/demos.yaml", &task)?;
//! let pairs = demos.pairs("Demo1")?;              // 21 (state, action) pairs
//! let truth = demos.optimal_sets();               // Demo1's sets per state
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

pub mod ablation;
pub mod demos;
pub mod extract;
pub mod outcome;
pub mod perturb;
pub mod projection;
pub mod relearn;
pub mod report;
pub mod rollout;
pub mod task;
pub mod tensor;
pub mod world;

pub use ablation::{uniform_outcome_model, uniform_outcome_table};
pub use demos::{
    ActionSets, ColumnKind, DemoColumn, DemoError, DemoRow, DemoTable, ErrorModel, NoisyPair,
    PolicyScore,
};
pub use extract::{
    EffectModel, ExtractError, Extracted, NamedEntry, OutcomeEntry, OutcomeSource, OutcomeTable,
    Projection, ProjectionReport, Projector, equality_groups, extract, extract_with, project,
    raw_tensor, slot_outcomes, structural_support, successor, tensor_from_probabilities,
};
pub use outcome::{OutcomeDist, SlotOutcome};
pub use perturb::perturb_model;
pub use projection::{
    EqualityGroup, ProjectionError, RowQp, normalize_rows, project_rows_qp, project_simplex_exact,
};
pub use relearn::{
    EffectLearner, LearningEffectModel, RelearnConfig, RelearnError, RelearnStats, Trial,
    TrialSource,
};
pub use report::{
    DiagramEdge, DiagramNode, DiagramNodeKind, SlotDiagram, outcome_table_csv,
    outcome_table_markdown, slot_diagrams,
};
pub use rollout::{
    GoalTime, Rollout, RolloutEnd, RolloutStep, best_goal_probability, goal_state, goal_time,
    rollout, step_outcome,
};
pub use task::{
    EffectCase, Equality, EqualityKind, NetworkVocabulary, OutcomeMapping, OutcomeRule, Primitive,
    Quirk, Task, TaskAction, TaskError, TaskObject, TransitionEntry,
};
pub use tensor::{TensorError, TransitionTensor};
pub use world::{
    WorldError, applicable_quirk, sample_true_step, true_outcome_distribution, true_world,
};
