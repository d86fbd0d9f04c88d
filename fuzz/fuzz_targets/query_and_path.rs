//! The API's query and path parsing: `dusk_coordinator::fuzzing::query_and_path`.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| dusk_coordinator::fuzzing::query_and_path(data));
