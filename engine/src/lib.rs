//! engine (skeleton; see the crate's issue).
