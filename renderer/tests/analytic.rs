//! Renders whose pixels are known in closed form.

use glam::Vec3;

use crate::util::{render, scene};

/// Linear radiance of pixel (x, y).
fn pixel(json: &str, x: u32, y: u32) -> Vec3 {
    let (prepared, tile) = render(&scene(json));
    tile.pixels[(y * prepared.width + x) as usize]
}

#[test]
fn lambert_plane_under_a_point_light() {
    // Camera straight down on a plane, light 4 above the centre with
    // inverse-square falloff: L = kd·ambient + kd·I·cos θ / d².
    let json = r#"{
        "materials": {"m": {"kd": [0.5, 0.25, 1.0]}},
        "root": {"children": [{"type": "plane", "mat": "m", "sca": 100}]},
        "lights": [{"pos": [0, 4, 0], "color": [2, 2, 2], "falloff": [0, 0, 1]}],
        "ambientLight": [0.1, 0.1, 0.1],
        "camera": {"pos": [0, 10, 0], "dir": [0, -1, 0], "up": [0, 0, -1], "fov": 30},
        "render": {"width": 3, "height": 3, "aa": 1}}"#;
    let p = pixel(json, 1, 1);
    let kd = Vec3::new(0.5, 0.25, 1.0);
    let expect = kd * 0.1 + kd * 2.0 / 16.0;
    assert!((p - expect).length() < 1e-6, "{p} vs {expect}");
}

#[test]
fn mirror_reflects_the_background_in_proportion() {
    // Looking straight at a sphere: the mirror ray goes back to the
    // background behind the camera. No lights, no ambient: L = r·B.
    for r in [0.0f32, 0.25, 0.5, 0.75, 1.0] {
        let json = format!(
            r#"{{"materials": {{"m": {{"kd": [1, 1, 1], "reflectivity": {r}}}}},
                "root": {{"children": [{{"type": "sphere", "mat": "m"}}]}},
                "ambientLight": [0, 0, 0],
                "camera": {{"pos": [0, 0, 5], "fov": 10}},
                "render": {{"width": 5, "height": 5, "aa": 1, "background": [0.2, 0.4, 0.8]}}}}"#
        );
        let p = pixel(&json, 2, 2);
        let expect = Vec3::new(0.2, 0.4, 0.8) * r;
        assert!((p - expect).length() < 1e-6, "r = {r}: {p} vs {expect}");
    }
}

#[test]
fn glass_slab_at_normal_incidence_is_a_geometric_series() {
    // A clear slab (IOR 1.5) in front of a white ambient-lit wall, black
    // behind the camera. Each face transmits 1 − F₀ and reflects F₀ = 0.04;
    // light bouncing inside the slab adds (1 − F₀)²·F₀^(2k):
    // L = (1 − F₀)² / (1 − F₀²).
    let json = r#"{
        "materials": {
            "glass": {"kd": [0, 0, 0], "transparency": 1, "refractiveIndex": 1.5},
            "wall": {"kd": [1, 1, 1]}},
        "root": {"children": [
            {"type": "cube", "mat": "glass", "sca": [10, 10, 0.5]},
            {"type": "cube", "mat": "wall", "tra": [0, 0, -5], "sca": [20, 20, 0.5]}]},
        "ambientLight": [1, 1, 1],
        "camera": {"pos": [0, 0, 5], "fov": 10},
        "render": {"width": 3, "height": 3, "aa": 1, "maxDepth": 30}}"#;
    let p = pixel(json, 1, 1);
    let f0 = 0.04f32;
    let expect = (1.0 - f0).powi(2) / (1.0 - f0 * f0);
    // The weight cut-off drops bounces below 1e-4 of the pixel.
    assert!((p.x - expect).abs() < 2e-4, "{} vs {expect}", p.x);
    assert_eq!(p.x, p.y);
}

#[test]
fn clear_sphere_of_index_one_changes_nothing() {
    let base = r#""materials": {
            "red": {"kd": [0.8, 0.2, 0.1], "ks": [0.5, 0.5, 0.5], "shininess": 30},
            "floor": {"kd": [0.7, 0.7, 0.7]},
            "air": {"kd": [0.3, 0.9, 0.3], "transparency": 1, "refractiveIndex": 1.0}},
        "lights": [{"pos": [3, 6, 6]}],
        "camera": {"pos": [0, 1.5, 6], "lookAt": [0, 0.5, 0]},
        "render": {"width": 48, "height": 32, "aa": 2, "background": {"top": [0.3, 0.5, 0.9], "bottom": [1, 1, 1]}}"#;
    let without = format!(
        r#"{{{base}, "root": {{"children": [
            {{"type": "plane", "mat": "floor", "sca": 10}},
            {{"type": "sphere", "mat": "red", "tra": [0.6, 0.5, -1.5], "sca": 0.5}}]}}}}"#
    );
    let with = format!(
        r#"{{{base}, "root": {{"children": [
            {{"type": "plane", "mat": "floor", "sca": 10}},
            {{"type": "sphere", "mat": "red", "tra": [0.6, 0.5, -1.5], "sca": 0.5}},
            {{"type": "sphere", "mat": "air", "tra": [0, 0.8, 1], "sca": 0.8}}]}}}}"#
    );
    let (_, a) = render(&scene(&without));
    let (_, b) = render(&scene(&with));
    assert!(b.stats.refracted > 0, "the clear sphere is in view");
    for (i, (pa, pb)) in a.pixels.iter().zip(&b.pixels).enumerate() {
        let diff = (*pa - *pb).abs().max_element();
        assert!(
            diff <= 1e-4 * (1.0 + pa.max_element()),
            "pixel {i}: {pa} vs {pb}"
        );
    }
}

#[test]
fn a_closed_room_does_not_leak_light_at_any_scale() {
    // Six overlapping wall boxes around the camera, the light outside:
    // every pixel must be the ambient term only, at tiny and huge scales.
    for scale in [0.01f32, 1.0, 10_000.0] {
        let wall = |tra: [f32; 3], sca: [f32; 3]| {
            let [a, b, c] = tra.map(|v| v * scale);
            let [x, y, z] = sca.map(|v| v * scale);
            format!(
                r#"{{"type": "cube", "mat": "wall", "tra": [{a}, {b}, {c}], "sca": [{x}, {y}, {z}]}}"#
            )
        };
        let walls = [
            wall([0.0, -1.0, 0.0], [1.1, 0.1, 1.1]),
            wall([0.0, 1.0, 0.0], [1.1, 0.1, 1.1]),
            wall([-1.0, 0.0, 0.0], [0.1, 1.1, 1.1]),
            wall([1.0, 0.0, 0.0], [0.1, 1.1, 1.1]),
            wall([0.0, 0.0, -1.0], [1.1, 1.1, 0.1]),
            wall([0.0, 0.0, 1.0], [1.1, 1.1, 0.1]),
        ]
        .join(",");
        let json = format!(
            r#"{{"materials": {{"wall": {{"kd": [1, 1, 1], "ks": [1, 1, 1], "shininess": 5}}}},
                "root": {{"children": [{walls}]}},
                "lights": [{{"pos": [{l}, {l}, {l}], "color": [100, 100, 100]}}],
                "ambientLight": [0.25, 0.25, 0.25],
                "camera": {{"pos": [{c}, {c}, {c}], "lookAt": [-{scale}, -{scale}, -{scale}], "fov": 120}},
                "render": {{"width": 40, "height": 40, "aa": 2}}}}"#,
            l = 3.0 * scale,
            c = 0.3 * scale,
        );
        let (_, tile) = render(&scene(&json));
        for (i, p) in tile.pixels.iter().enumerate() {
            assert!(
                (p.x - 0.25).abs() < 1e-6,
                "scale {scale}: pixel {i} is {p}, light leaks in"
            );
        }
    }
}

#[test]
fn no_acne_on_a_huge_plane_or_a_tiny_sphere() {
    // With the light at the camera, every surface the camera sees is lit:
    // a dark pixel can only be a shadow ray wrongly blocked at its own
    // surface (acne). On a 10000-unit plane: near the origin with a
    // 0.01-unit sphere, and 5000 units out (where f32 steps are half a
    // millimetre) with a 1-unit sphere seen from 10 units.
    let cases = [
        ([0.0, 0.1, 0.1], [0.0, 0.0, 0.0], 0.01),
        ([5000.0, 10.0, 5010.0], [5000.0, 0.0, 5000.0], 1.0),
    ];
    for (eye, target, radius) in cases {
        let [ex, ey, ez] = eye;
        let [tx, ty, tz] = target;
        let json = format!(
            r#"{{"materials": {{"m": {{"kd": [1, 1, 0]}}}},
                "root": {{"children": [
                    {{"type": "plane", "mat": "m", "sca": 10000}},
                    {{"type": "sphere", "mat": "m", "tra": [{tx}, {radius}, {tz}], "sca": {radius}}}]}},
                "lights": [{{"pos": [{ex}, {ey}, {ez}], "color": [1, 1, 1]}}],
                "ambientLight": [0, 0, 0],
                "camera": {{"pos": [{ex}, {ey}, {ez}], "lookAt": [{tx}, {ty}, {tz}], "fov": 40}},
                "render": {{"width": 64, "height": 64, "aa": 1, "background": [0, 0, 1]}}}}"#
        );
        let (_, tile) = render(&scene(&json));
        let mut surface = 0;
        let mut dark = vec![];
        for (i, p) in tile.pixels.iter().enumerate() {
            let background = *p == Vec3::Z;
            if !(background || p.x > 0.0) {
                dark.push((i % 64, i / 64, *p));
            }
            surface += usize::from(!background);
        }
        assert!(dark.is_empty(), "eye {eye:?}: dark pixels {dark:?}");
        assert!(surface > 2000, "eye {eye:?}: only {surface} surface pixels");
    }
}
