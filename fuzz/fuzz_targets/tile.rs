//! Tile decoding and acceptance: `dusk_coordinator::fuzzing::tile`.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| dusk_coordinator::fuzzing::tile(data));
