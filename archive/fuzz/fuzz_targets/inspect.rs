//! Fuzz target: `inspect` (and rendering its report) must never panic.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(report) = archive::inspect(data) {
        let _ = report.to_string();
    }
});
