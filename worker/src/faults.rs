//! Fault injection for the end-to-end tests, compiled only into builds
//! with debug assertions (the test profile the tests run), never into a
//! release binary.
//!
//! `DUSK_FAULT_CORRUPT_TILES=1` makes the worker a faulty machine: every
//! tile it renders has its first pixel wrong (black if it was bright,
//! else a bright magenta, so that it differs in any format), a valid image
//! of the wrong values. The coordinator's verification by re-rendering must catch it
//! (tests/test_verification.py).

use dusk_renderer::render::Tile;

/// The switch.
pub const CORRUPT_TILES: &str = "DUSK_FAULT_CORRUPT_TILES";

/// Spoils `tile` if the switch is on.
pub fn corrupt(tile: &mut Tile) {
    if std::env::var_os(CORRUPT_TILES).is_some_and(|v| v == "1")
        && let Some(first) = tile.pixels.first_mut()
    {
        let bright = first.x + first.y + first.z > 1.5;
        let value = if bright { 0.0 } else { 1000.0 };
        (first.x, first.y, first.z) = (value, 0.0, value);
    }
}
