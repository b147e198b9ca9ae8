//! Phase timings for profiling the engine itself: with `PIPELINE_TIMINGS=1` in the
//! environment, each named phase of a run prints its wall time to stderr. Diagnostics only;
//! nothing here reaches an artifact, a lock or a run record.

use std::sync::OnceLock;
use std::time::Instant;

/// Whether `PIPELINE_TIMINGS` asks for timings (set and not `0`).
pub fn enabled() -> bool {
    static ON: OnceLock<bool> = OnceLock::new();
    *ON.get_or_init(|| std::env::var_os("PIPELINE_TIMINGS").is_some_and(|v| v != "0"))
}

/// A stopwatch over consecutive phases: [`Phases::mark`] prints the time since the previous
/// mark (or since [`Phases::start`]).
pub struct Phases {
    last: Instant,
}

impl Phases {
    pub fn start() -> Self {
        Phases {
            last: Instant::now(),
        }
    }

    /// Ends phase `name`, printing `timing: NAME MS` when enabled.
    pub fn mark(&mut self, name: &str) {
        if enabled() {
            let now = Instant::now();
            eprintln!(
                "timing: {name} {:.1} ms",
                (now - self.last).as_secs_f64() * 1000.0
            );
            self.last = now;
        }
    }
}
