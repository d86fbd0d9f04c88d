//! Helpers shared by the scene-level tests.

use std::path::PathBuf;

use dusk_renderer::scene::Scene;
use dusk_renderer::{PreparedScene, Rect, Tile};

/// The repository's `scenes/` folder.
pub fn scenes_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../scenes")
}

/// Parses and validates, panicking with the error if the scene is bad.
pub fn scene(json: &str) -> Scene {
    Scene::from_json(json).unwrap_or_else(|e| panic!("scene rejected: {e}"))
}

/// The error message of a scene that must be rejected.
pub fn rejection(json: &str) -> String {
    match Scene::from_json(json) {
        Ok(_) => panic!("scene was accepted:\n{json}"),
        Err(e) => e.to_string(),
    }
}

/// Renders the whole frame at the scene's own time (its sky's time of day,
/// else noon).
pub fn render(scene: &Scene) -> (PreparedScene, Tile) {
    let prepared = PreparedScene::new(scene).unwrap();
    let tile = prepared
        .render_tile(scene.default_time(), prepared.frame_rect(), &|_| {})
        .unwrap();
    (prepared, tile)
}

/// Renders one rectangle at time 12.
pub fn render_rect(prepared: &PreparedScene, rect: Rect) -> Tile {
    prepared.render_tile(12.0, rect, &|_| {}).unwrap()
}

/// Asserts that every pixel is finite and non-negative and no sample was
/// non-finite.
pub fn assert_finite(tile: &Tile, what: &str) {
    assert_eq!(tile.stats.non_finite, 0, "{what}: non-finite samples");
    for (i, p) in tile.pixels.iter().enumerate() {
        assert!(
            p.is_finite() && p.min_element() >= 0.0,
            "{what}: pixel {i} is {p}"
        );
    }
}
