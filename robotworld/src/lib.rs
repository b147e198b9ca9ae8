//! robotworld (skeleton; see the crate's issue).
