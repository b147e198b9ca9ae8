//! The pages of the view, one module each; every one renders to a whole HTML document.

pub mod compare;
pub mod experiments;
pub mod graph;
pub mod report;
pub mod stage;
