//! archive (skeleton; see issue 6).
