//! taskmodel (skeleton; see the crate's issue).
