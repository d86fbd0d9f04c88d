//! The scene JSON loader and validator: `dusk_renderer::fuzzing::scene`.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| dusk_renderer::fuzzing::scene(data));
