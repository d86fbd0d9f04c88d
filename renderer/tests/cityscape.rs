//! The flagship scene, `scenes/cityscape.json` (generated from
//! `scenes/cityscape.py`): it loads with its meshes, its train is where
//! the seed's keyframes put it, and its first and last frames render
//! without a non-finite sample.

use glam::Vec3;

use dusk_renderer::scene::{self, Scene};
use dusk_renderer::{PreparedScene, Rect};

fn cityscape() -> Scene {
    let file = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenes/cityscape.json");
    scene::load(&file).expect("scenes/cityscape.json loads")
}

/// The origins of the train's two meshes (body and glass) at `time`.
fn train(prepared: &PreparedScene, start: &[Vec3], time: f64) -> Vec<Vec3> {
    let at = prepared.primitive_origins(time);
    start
        .iter()
        .zip(&at)
        .filter(|(s, _)| (**s - Vec3::new(-25.0, 0.5, 200.0)).length() < 1e-3)
        .map(|(_, a)| *a)
        .collect()
}

#[test]
fn the_train_follows_the_seeds_keyframes() {
    let scene = cityscape();
    let prepared = PreparedScene::new(&scene).unwrap();
    let start = prepared.primitive_origins(16.8);
    let at = |t: f64| train(&prepared, &start, t);
    assert_eq!(
        at(16.8).len(),
        2,
        "the body and the glass start at (−25, 0.5, 200)"
    );
    let close = |got: Vec<Vec3>, want: Vec3| {
        got.len() == 2 && got.iter().all(|g| (*g - want).length() < 1e-3)
    };
    // Arrived (t1 = 17.2) and waiting until 17.4.
    assert!(
        close(at(17.3), Vec3::new(-25.0, 0.5, 0.0)),
        "{:?}",
        at(17.3)
    );
    // Halfway through the arrival, easeOutQuad: 1 − (1 − ½)² = ¾ of −200.
    assert!(
        close(at(17.0), Vec3::new(-25.0, 0.5, 50.0)),
        "{:?}",
        at(17.0)
    );
    // Gone: −500 more at t1 = 18.2.
    assert!(
        close(at(18.2), Vec3::new(-25.0, 0.5, -500.0)),
        "{:?}",
        at(18.2)
    );
}

#[test]
fn first_and_last_frames_render_finite_at_64() {
    let mut scene = cityscape();
    scene.render.width = 64;
    scene.render.height = 64;
    scene.validate().unwrap();
    let animation = scene.animation.expect("the cityscape is animated");
    assert_eq!(animation.num_frames, 510);
    let prepared = PreparedScene::new(&scene).unwrap();
    for frame in [0, animation.num_frames - 1] {
        let time = scene.frame_time(frame);
        let tile = prepared
            .render_tile(time, Rect::new(0, 0, 64, 64), &|_| {})
            .unwrap();
        assert_eq!(tile.stats.non_finite, 0, "frame {frame} at {time}");
        assert!(tile.pixels.iter().all(|p| p.is_finite()));
        assert!(
            tile.pixels.iter().any(|p| p.max_element() > 0.0),
            "frame {frame} is not black"
        );
    }
}
