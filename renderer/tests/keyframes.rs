//! Keyframe animation: the seed's train and cube.

use glam::Vec3;

use crate::util::scene;
use dusk_renderer::PreparedScene;

/// The seed's train: arrive 16.8–17.2 (easeOutQuad) by −200 in z, leave
/// 17.4–18.2 (easeInQuad) by −500, nested as in its script.
const TRAIN: &str = r#"{"root": {"children": [{
    "name": "node_train", "tra": [-25, 0.5, 200],
    "children": [{
        "name": "keyframe_trainArrive", "type": "keyframe",
        "t0": 16.8, "t1": 17.2, "ease": "easeOutQuad", "tra": [0, 0, -200],
        "children": [{
            "name": "keyframe_trainLeave", "type": "keyframe",
            "t0": 17.4, "t1": 18.2, "ease": "easeInQuad", "tra": [0, 0, -500],
            "children": [{"type": "cube", "sca": 5}]}]}]}]}}"#;

fn train_at(time: f64) -> Vec3 {
    let prepared = PreparedScene::new(&scene(TRAIN)).unwrap();
    assert!(prepared.is_animated());
    prepared.primitive_origins(time)[0]
}

#[test]
fn nested_keyframes_compose_as_in_the_seed() {
    let close = |a: Vec3, b: Vec3| (a - b).length() < 1e-4;
    assert!(
        close(train_at(16.5), Vec3::new(-25.0, 0.5, 200.0)),
        "before: at rest"
    );
    // Halfway through arriving, easeOutQuad(0.5) = 0.75 of the way.
    assert!(
        close(train_at(17.0), Vec3::new(-25.0, 0.5, 50.0)),
        "{}",
        train_at(17.0)
    );
    assert!(
        close(train_at(17.3), Vec3::new(-25.0, 0.5, 0.0)),
        "arrived and waiting"
    );
    // Halfway through leaving, easeInQuad(0.5) = 0.25 of −500.
    assert!(
        close(train_at(17.8), Vec3::new(-25.0, 0.5, -125.0)),
        "{}",
        train_at(17.8)
    );
    assert!(close(train_at(18.2), Vec3::new(-25.0, 0.5, -500.0)));
    assert!(
        close(train_at(30.0), Vec3::new(-25.0, 0.5, -500.0)),
        "after: clamps"
    );
}

#[test]
fn rotation_and_scale_interpolate_separately() {
    let json = r#"{"root": {"children": [{
        "type": "keyframe", "t0": 10, "t1": 12, "ease": "linear",
        "rot": ["y", 90], "sca": 3, "tra": [4, 0, 0],
        "children": [{"type": "sphere", "tra": [1, 0, 0]}]}]}}"#;
    let prepared = PreparedScene::new(&scene(json)).unwrap();
    let at = |t: f64| prepared.primitive_origins(t)[0];
    // At the midpoint: scale 2, 45° about y, translation (2, 0, 0):
    // (1, 0, 0) scaled to (2, 0, 0), turned 45°, moved by 2 in x.
    let h = 2f32.sqrt();
    let expect = Vec3::new(2.0 + h, 0.0, -h);
    assert!((at(11.0) - expect).length() < 1e-4, "{}", at(11.0));
    assert!((at(9.0) - Vec3::X).length() < 1e-6, "identity before t0");
}

#[test]
fn static_scenes_are_not_animated() {
    let prepared =
        PreparedScene::new(&scene(r#"{"root": {"children": [{"type": "cube"}]}}"#)).unwrap();
    assert!(!prepared.is_animated());
    assert_eq!(
        prepared.primitive_origins(1.0),
        prepared.primitive_origins(20.0)
    );
}

#[test]
fn keyframe_fields_are_checked() {
    let bad = [
        (r#"{"type": "keyframe", "t0": 1}"#, "needs `t0` and `t1`"),
        (
            r#"{"type": "keyframe", "t0": 2, "t1": 1}"#,
            "must not be before t0",
        ),
        (r#"{"type": "cube", "t0": 1}"#, "only keyframe nodes"),
        (
            r#"{"type": "keyframe", "t0": 1, "t1": 2, "ease": "bounce"}"#,
            "unknown variant",
        ),
    ];
    for (node, words) in bad {
        let json = format!(r#"{{"root": {{"children": [{node}]}}}}"#);
        let err = dusk_renderer::scene::Scene::from_json(&json)
            .unwrap_err()
            .to_string();
        assert!(
            err.starts_with("root.children[0]") && err.contains(words),
            "{node}: {err}"
        );
    }
}

#[test]
fn animation_block_gives_frame_times() {
    let json = r#"{"root": {}, "sky": {"timeOfDay": 16.5},
        "animation": {"timeIncrement": 0.0033333333333333335, "numFrames": 510}}"#;
    let s = scene(json);
    assert_eq!(s.frame_time(0), 16.5);
    assert!((s.frame_time(509) - (16.5 + 509.0 / 300.0)).abs() < 1e-12);
    let err = dusk_renderer::scene::Scene::from_json(
        r#"{"root": {}, "animation": {"timeIncrement": 1, "numFrames": 0}}"#,
    )
    .unwrap_err()
    .to_string();
    assert!(err.starts_with("animation.numFrames"), "{err}");
}
