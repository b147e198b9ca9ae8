//! irl (skeleton; see the crate's issue).
