//! Bounds on the work a pipeline file can ask for, checked at plan time before anything is
//! allocated or run.
//!
//! A number in a pipeline file can ask for anything (`trials: 1e12`, a 10⁴ × 10⁴ matrix). The
//! engine bounds what it allocates itself (instances per matrix stage, members per sweep);
//! stage kinds bound their own sizes in [`crate::Stage::validate`] with
//! [`ParamError::over_limit`]. An error over a limit names the field, the value, the limit
//! and the estimated cost; deliberately large work stays possible: the CLI's `--allow-large`
//! sets `PlanOptions::allow_large` for the plan, which then accepts every size a kind marked
//! as over a limit (range errors are never lifted).
//!
//! [`ParamError::over_limit`]: crate::ParamError::over_limit

/// Instances of one matrix stage (the paper's largest has 1,100).
pub const MAX_STAGE_INSTANCES: u64 = 100_000;
/// Members of one sweep (the paper's has 132).
pub const MAX_SWEEP_MEMBERS: u64 = 10_000;
/// A rough planning cost of one instance (its label, params, seed and key), for messages.
pub const BYTES_PER_INSTANCE: u64 = 2_000;

/// How to lift a limit, for messages.
pub const LIFT_HINT: &str = "pass --allow-large to run it anyway";

/// `1234567` → "1,234,567".
pub fn grouped(n: u64) -> String {
    let s = n.to_string();
    let mut out = String::new();
    for (i, c) in s.chars().enumerate() {
        if i > 0 && (s.len() - i).is_multiple_of(3) {
            out.push(',');
        }
        out.push(c);
    }
    out
}

/// A byte count for people: "1.5 GiB".
pub fn bytes(n: f64) -> String {
    const UNITS: [&str; 7] = ["B", "KiB", "MiB", "GiB", "TiB", "PiB", "EiB"];
    let mut v = n;
    let mut u = 0;
    while v >= 1024.0 && u + 1 < UNITS.len() {
        v /= 1024.0;
        u += 1;
    }
    if u == 0 {
        format!("{v:.0} {}", UNITS[u])
    } else {
        format!("{v:.1} {}", UNITS[u])
    }
}

/// A duration in seconds for people: "3.2 h".
pub fn duration(secs: f64) -> String {
    if secs < 120.0 {
        format!("{secs:.0} s")
    } else if secs < 7_200.0 {
        format!("{:.0} min", secs / 60.0)
    } else if secs < 3.0 * 86_400.0 {
        format!("{:.1} h", secs / 3_600.0)
    } else if secs < 3.0 * 365.0 * 86_400.0 {
        format!("{:.0} days", secs / 86_400.0)
    } else {
        format!("{:.1e} years", secs / (365.25 * 86_400.0))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_for_people() {
        assert_eq!(grouped(0), "0");
        assert_eq!(grouped(1_000), "1,000");
        assert_eq!(grouped(100_000_000), "100,000,000");
        assert_eq!(bytes(512.0), "512 B");
        assert_eq!(bytes(1.5 * 1024.0 * 1024.0 * 1024.0), "1.5 GiB");
        assert_eq!(duration(30.0), "30 s");
        assert_eq!(duration(7_200.0 * 2.0), "4.0 h");
    }
}
