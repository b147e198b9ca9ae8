//! stub
pub mod layered;
pub mod transition;
