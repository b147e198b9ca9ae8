//! Foundations every later phase builds on: content digests and canonical JSON, seeds,
//! parallel maps, timing, scratch directories, size limits, run events, names, URLs,
//! positions, atomic writes, the wall clock, starting a child process and waiting for it. Nothing here imports another part of the
//! engine.

pub mod atomic;
pub mod canonical;
pub mod child;
pub mod clock;
pub mod events;
pub mod limits;
pub mod names;
pub mod par;
pub mod pos;
pub mod scratch;
pub mod seed;
pub mod spawn;
pub mod timing;
pub mod tree;
pub mod url;
