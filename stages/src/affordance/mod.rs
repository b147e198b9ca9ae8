//! Affordance stages (issue 4).

use engine::Registry;

/// Registers the affordance stage kinds.
pub fn register(_reg: &mut Registry) {}
