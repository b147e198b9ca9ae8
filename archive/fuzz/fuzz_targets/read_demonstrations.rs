//! Fuzz target: the demonstrations readers (MCAP, and the YAML and CSV text forms through
//! `load_demonstrations`) must never panic.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let _ = archive::read_demonstrations(data);
    let _ = archive::load_demonstrations(data, "fuzz.csv");
    let _ = archive::load_demonstrations(data, "fuzz.yaml");
});
