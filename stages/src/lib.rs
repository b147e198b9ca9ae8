//! stages (skeleton; see the crate's issue).
