//! The frame-list grammar: `dusk_coordinator::fuzzing::frame_list`.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| dusk_coordinator::fuzzing::frame_list(data));
