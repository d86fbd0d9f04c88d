//! The job submission body: `dusk_coordinator::fuzzing::submission`.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| dusk_coordinator::fuzzing::submission(data));
