//! The simulated robot world of the affordance experiments (Lopes, Melo, Montesano, IROS
//! 2007, Sec. II and V): a world declared in YAML ([`World`]), simple documented dynamics
//! that turn an action on an object into the four continuous perceptions of the Baltazar
//! robot ([`dynamics`]), trial simulation and CSV ([`trials`]), optimal 1-D k-means
//! discretization into the Baltazar table format ([`discretize`]), calibration figures
//! against the real trials ([`calibration`]), the external viewpoint of a demonstrator
//! ([`viewpoint`]) and a counting classifier to check recognition ([`recognition`]).
//!
//! Randomness comes only from the RNG the caller passes in.

pub mod calibration;
pub mod discretize;
pub mod dynamics;
pub mod kmeans;
pub mod recognition;
pub mod trials;
pub mod viewpoint;
pub mod vocab;
pub mod world;

pub use calibration::{Comparison, compare};
pub use discretize::{
    ClusterModel, DiscreteEffects, DiscreteTrial, DiscretizationSpec, DiscretizeError,
    read_baltazar, write_baltazar,
};
pub use dynamics::{Actor, Effects};
pub use kmeans::{KMeans1d, kmeans_1d};
pub use recognition::{Confusion, CountClassifier, Evidence};
pub use trials::{
    DEFAULT_TRIALS, Trial, TrialsError, simulate_demonstrations, simulate_trials, trials_from_csv,
    trials_to_csv,
};
pub use viewpoint::Viewpoint;
pub use vocab::{Action, Colour, Perception, Shape, Size};
pub use world::{DEFAULT_WORLD_YAML, World, WorldError};
