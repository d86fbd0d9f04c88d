//! The OBJ loader: `dusk_renderer::fuzzing::obj`.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| dusk_renderer::fuzzing::obj(data));
