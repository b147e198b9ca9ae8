//! figures (skeleton; see the crate's issue).
