//! Task stages (issue 5).

use engine::Registry;

/// Registers the task stage kinds.
pub fn register(_reg: &mut Registry) {}
