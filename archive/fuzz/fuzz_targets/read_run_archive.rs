//! Fuzz target: `read_run_archive` must return Ok or an error for any bytes, never panic.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let _ = archive::read_run_archive(data);
});
