//! The flagship scene, `scenes/cityscape.json` (generated from
//! `scenes/cityscape.py`): it loads with its meshes, its train is where
//! the seed's keyframes put it, and its first and last frames render
//! without a non-finite sample.

use glam::Vec3;

use dusk_renderer::scene::{self, Scene};
use dusk_renderer::{PreparedScene, Rect};

fn cityscape() -> Scene {
    load("cityscape.json")
}

fn load(name: &str) -> Scene {
    let file = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../scenes")
        .join(name);
    scene::load(&file).unwrap_or_else(|e| panic!("scenes/{name} loads: {e}"))
}

/// Mean linear luminance of the lower half of `scene` at `time`, 48×48.
fn lower_half_luminance(scene: &Scene, time: f64) -> f64 {
    let mut scene = scene.clone();
    scene.render.width = 48;
    scene.render.height = 48;
    scene.validate().unwrap();
    let prepared = PreparedScene::new(&scene).unwrap();
    let tile = prepared
        .render_tile(time, Rect::new(0, 0, 48, 48), &|_| {})
        .unwrap();
    let lower = &tile.pixels[24 * 48..];
    lower
        .iter()
        .map(|p| f64::from(0.2126 * p.x + 0.7152 * p.y + 0.0722 * p.z))
        .sum::<f64>()
        / lower.len() as f64
}

/// Issue 19: with the physical look the city goes dark after sunset; the
/// seed's constant ambient keeps it lit. At 18:48 the sun is 12° down.
#[test]
fn the_physical_look_falls_dark_after_sunset_and_the_seed_look_does_not() {
    let ratio =
        |scene: &Scene| lower_half_luminance(scene, 18.8) / lower_half_luminance(scene, 17.0);
    let physical = ratio(&cityscape());
    let seed = ratio(&load("cityscape_seed.json"));
    assert!(
        physical < 0.05,
        "physical look: 18:48 is {physical} of 17:00"
    );
    assert!(seed > 0.2, "seed look: 18:48 is {seed} of 17:00");
    println!("lower half at 18:48 against 17:00: physical {physical:.4}, seed {seed:.4}");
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
