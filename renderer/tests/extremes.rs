//! Extreme but legal scenes render finite, non-negative pixels.

use crate::util::{assert_finite, render, scene, scenes_dir};

/// A small frame of a sphere-and-floor scene with `nodes` added and
/// `settings` merged into `render`.
fn scene_with(materials: &str, nodes: &str, camera: &str, settings: &str) -> String {
    format!(
        r#"{{"materials": {{"floor": {{"kd": [0.7, 0.7, 0.7], "ks": [0.2, 0.2, 0.2], "shininess": 10}} {materials}}},
            "root": {{"children": [{{"type": "plane", "mat": "floor", "sca": 50}} {nodes}]}},
            "lights": [{{"pos": [3, 6, 5]}}, {{"pos": [-4, 2, 3], "color": [0.3, 0.3, 0.5], "falloff": [0, 0, 1]}}],
            "camera": {camera},
            "render": {{"width": 24, "height": 16, "aa": 2,
                        "background": {{"top": [0.3, 0.5, 1], "bottom": [1, 1, 1]}} {settings}}}}}"#
    )
}

const CAMERA: &str = r#"{"pos": [0, 1.5, 5], "lookAt": [0, 0.7, 0]}"#;

fn assert_renders(json: &str, what: &str) {
    let (_, tile) = render(&scene(json));
    assert_finite(&tile, what);
}

#[test]
fn zero_and_tiny_scales() {
    for sca in [
        "0",
        "[1, 0, 1]",
        "1e-20",
        "[1e-30, 1, 1]",
        "1e-38",
        "[1e20, 1e-20, 1]",
    ] {
        let nodes = format!(
            r#", {{"type": "sphere", "tra": [0, 1, 0], "sca": {sca}}}, {{"type": "cube", "sca": {sca}}}"#
        );
        assert_renders(&scene_with("", &nodes, CAMERA, ""), &format!("sca {sca}"));
    }
}

#[test]
fn field_of_view_extremes() {
    for fov in ["179.99", "0.001"] {
        let camera = format!(r#"{{"pos": [0, 1.5, 5], "lookAt": [0, 0.7, 0], "fov": {fov}}}"#);
        assert_renders(
            &scene_with("", r#", {"type": "sphere", "tra": [0, 1, 0]}"#, &camera, ""),
            fov,
        );
    }
}

#[test]
fn refractive_index_extremes_and_critical_angles() {
    for ior in ["1.0", "1.0001", "3.0", "10"] {
        let materials = format!(
            r#", "glass": {{"kd": [0.1, 0.1, 0.1], "reflectivity": 0.1, "transparency": 0.9, "refractiveIndex": {ior}}}"#
        );
        // A sphere, a rotated cube and a cylinder seen at grazing angles
        // cover rays on both sides of the critical angle.
        let nodes = r#", {"type": "sphere", "mat": "glass", "tra": [-1.2, 1, 0]},
            {"type": "cube", "mat": "glass", "tra": [1.2, 0.8, 0], "rot": [["y", 40], ["x", 30]], "sca": 0.7},
            {"type": "cylinder", "mat": "glass", "tra": [0, 0.5, 1.5], "rot": ["z", 89.9], "sca": [0.3, 2, 0.3]}"#;
        assert_renders(
            &scene_with(&materials, nodes, CAMERA, r#", "maxDepth": 30"#),
            ior,
        );
    }
}

#[test]
fn specular_with_zero_shininess() {
    let materials = r#", "flat": {"kd": [0.2, 0.2, 0.2], "ks": [1, 1, 1], "shininess": 0}"#;
    assert_renders(
        &scene_with(
            materials,
            r#", {"type": "sphere", "mat": "flat", "tra": [0, 1, 0]}"#,
            CAMERA,
            "",
        ),
        "shininess 0",
    );
}

#[test]
fn trace_depth_extremes() {
    let materials = r#", "mirror": {"kd": [0, 0, 0], "reflectivity": 1}"#;
    // Two facing mirrors: a ray can bounce the full depth.
    let nodes = r#", {"type": "cube", "mat": "mirror", "tra": [-3, 1, 0], "sca": [0.1, 3, 3]},
                   {"type": "cube", "mat": "mirror", "tra": [3, 1, 0], "sca": [0.1, 3, 3]}"#;
    let camera = r#"{"pos": [0, 1, 2], "lookAt": [-3, 1, -0.5]}"#;
    for depth in [0, 1, 64] {
        let json = scene_with(
            materials,
            nodes,
            camera,
            &format!(r#", "maxDepth": {depth}"#),
        );
        let (_, tile) = render(&scene(&json));
        assert_finite(&tile, &format!("maxDepth {depth}"));
        if depth == 0 {
            assert_eq!(tile.stats.reflected + tile.stats.refracted, 0);
        }
    }
}

#[test]
fn stack_of_glass_spheres_keeps_the_ray_tree_bounded() {
    let materials = r#", "glass": {"kd": [0.1, 0.1, 0.1], "ks": [0.5, 0.5, 0.5], "shininess": 50,
                          "reflectivity": 0.2, "transparency": 0.8, "refractiveIndex": 1.5}"#;
    let spheres: String = (0..40)
        .map(|i| {
            let r = 0.3 + 0.02 * i as f32;
            format!(
                r#", {{"type": "sphere", "mat": "glass", "tra": [0, {}, {}], "sca": {r}}}"#,
                0.3 + 0.1 * i as f32,
                -0.05 * i as f32
            )
        })
        .collect();
    let json = scene_with(materials, &spheres, CAMERA, r#", "maxDepth": 64"#);
    let (prepared, tile) = render(&scene(&json));
    assert_finite(&tile, "glass stack");
    let per_sample = tile.stats.total_rays() as f64 / tile.stats.primary as f64;
    assert!(per_sample < 2000.0, "{per_sample} rays per camera ray");
    assert_eq!(prepared.primitive_count(), 41);
}

#[test]
fn camera_and_light_inside_objects_and_far_away() {
    let materials =
        r#", "glass": {"kd": [0.3, 0.3, 0.3], "transparency": 0.7, "refractiveIndex": 1.5}"#;
    let nodes = r#", {"type": "sphere", "mat": "glass", "tra": [0, 1.5, 5], "sca": 2},
                   {"type": "cube", "tra": [3, 6, 5], "sca": 0.5}"#;
    assert_renders(&scene_with(materials, nodes, CAMERA, ""), "inside");
    let far = r#"{"pos": [1e6, 1e5, 1e6], "lookAt": [0, 0, 0], "fov": 1}"#;
    assert_renders(&scene_with(materials, nodes, far, ""), "far away");
}

#[test]
fn every_sample_scene_renders_finite_pixels() {
    for entry in std::fs::read_dir(scenes_dir()).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_none_or(|e| e != "json") {
            continue;
        }
        let mut s = dusk_renderer::scene::load(&path).unwrap();
        s.render.width = 48;
        s.render.height = 32;
        s.render.aa = 2;
        let (_, tile) = render(&s);
        assert_finite(&tile, &path.display().to_string());
    }
}
