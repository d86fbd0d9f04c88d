//! Glossy reflection and refraction in rendered scenes.

use crate::util::{render, scene};

fn spheres(glossiness: &str, extra: &str) -> String {
    format!(
        r#"{{"materials": {{
            "mirror": {{"kd": [0.2, 0.2, 0.2], "reflectivity": 0.9 {glossiness}}},
            "glass": {{"kd": [0.1, 0.1, 0.1], "transparency": 0.9, "refractiveIndex": 1.5 {glossiness}}},
            "floor": {{"kd": [0.8, 0.8, 0.8]}}}},
            "root": {{"children": [
                {{"type": "plane", "mat": "floor", "sca": 20}},
                {{"type": "sphere", "mat": "mirror", "tra": [-1.1, 1, 0]}},
                {{"type": "sphere", "mat": "glass", "tra": [1.1, 1, 0]}}]}},
            "lights": [{{"pos": [3, 6, 5]}}],
            "camera": {{"pos": [0, 1.5, 6], "lookAt": [0, 1, 0]}},
            "render": {{"width": 32, "height": 20, "aa": 2, "maxDepth": 12,
                        "background": {{"top": [0.3, 0.5, 1], "bottom": [1, 1, 1]}} {extra}}}}}"#
    )
}

fn bits(p: &[glam::Vec3]) -> Vec<u32> {
    p.iter()
        .flat_map(|v| v.to_array().map(f32::to_bits))
        .collect()
}

#[test]
fn zero_glossiness_is_exactly_the_mirror() {
    let (_, plain) = render(&scene(&spheres("", "")));
    let (_, zero) = render(&scene(&spheres(r#", "glossiness": 0"#, "")));
    assert_eq!(bits(&plain.pixels), bits(&zero.pixels));
    assert_eq!(zero.stats.glossy, 0);
}

#[test]
fn glossy_materials_blur_and_count_their_rays() {
    let (_, sharp) = render(&scene(&spheres("", "")));
    let (_, glossy) = render(&scene(&spheres(r#", "glossiness": 0.3"#, "")));
    assert!(glossy.stats.glossy > 0);
    assert_ne!(bits(&sharp.pixels), bits(&glossy.pixels));
    let mean = |p: &[glam::Vec3]| p.iter().copied().sum::<glam::Vec3>() / p.len() as f32;
    assert!(
        (mean(&sharp.pixels) - mean(&glossy.pixels)).length() < 0.1,
        "same picture, blurred"
    );
}

#[test]
fn nested_glossy_glass_does_not_multiply_rays_per_level() {
    // Glossy glass spheres inside each other: without the split rule the
    // ray count would grow as glossySamples^depth. With it, a glossy scene
    // casts at most glossySamples times the secondary rays of the same
    // scene without glossiness (one split, then the Whitted tree as usual,
    // each split path carrying 1/glossySamples of the weight).
    let nested = |glossiness: f32| {
        let shells: String = (0..6)
            .map(|i| {
                format!(
                    r#", {{"type": "sphere", "mat": "glass", "tra": [0, 1, 0], "sca": {}}}"#,
                    1.0 - 0.12 * i as f32
                )
            })
            .collect();
        let json = format!(
            r#"{{"materials": {{"glass": {{"kd": [0.1, 0.1, 0.1], "reflectivity": 0.1, "transparency": 0.9,
                  "refractiveIndex": 1.3, "glossiness": {glossiness}}}}},
                "root": {{"children": [{{"type": "plane", "sca": 20}} {shells}]}},
                "lights": [{{"pos": [3, 6, 5]}}],
                "camera": {{"pos": [0, 1, 4], "lookAt": [0, 1, 0], "fov": 30}},
                "render": {{"width": 12, "height": 12, "aa": 1, "maxDepth": 24, "glossySamples": 16}}}}"#
        );
        render(&scene(&json)).1
    };
    let (plain, glossy) = (nested(0.0), nested(0.1));
    let plain_secondary = plain.stats.reflected + plain.stats.refracted;
    assert!(glossy.stats.glossy > plain_secondary, "the split happened");
    assert!(
        glossy.stats.glossy <= 16 * plain_secondary,
        "{} glossy rays against {plain_secondary} mirror and refracted rays",
        glossy.stats.glossy
    );
    assert!(glossy.pixels.iter().all(|p| p.is_finite()));
}
