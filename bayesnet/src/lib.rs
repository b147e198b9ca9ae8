//! bayesnet (skeleton; see the crate's issue).
