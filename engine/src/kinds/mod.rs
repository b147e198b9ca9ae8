//! The engine's own stage kinds: `command` (any program as a stage, see [`command`]) and the
//! small kinds for tests, demos and benchmarks ([`builtin`]). Each digests its own source
//! for its code identity ([`code`], written by `engine/build.rs`).

pub mod builtin;
pub mod command;

/// Digests of the engine's own kinds' source (see `StageKind::code`), written by `build.rs`.
pub mod code {
    include!(concat!(env!("OUT_DIR"), "/engine_code.rs"));
}

use crate::kind::registry::Registry;

/// Registers the engine's kinds: `random_vector`, `combine`, `sleep`, `fail` and `command`
/// always, `test_nondeterministic` only when the environment variable `PIPELINE_TEST_KINDS=1`
/// is set.
pub fn register(reg: &mut Registry) {
    reg.register_stage(builtin::RandomVector);
    reg.register_stage(builtin::Combine);
    reg.register_stage(builtin::Sleep);
    reg.register_stage(builtin::Fail);
    reg.register(command::registered());
    if std::env::var("PIPELINE_TEST_KINDS").as_deref() == Ok("1") {
        reg.register_stage(builtin::Nondeterministic);
    }
}
