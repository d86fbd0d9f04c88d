//! Depth of field: the focal plane stays sharp, the rest blurs.

use glam::Vec3;

use crate::util::{render, scene};

/// A checkered wall of 10×10 tiles facing the camera at distance `wall`,
/// seen through a lens focused at `focus` with `blur`.
fn wall(wall: f32, focus: f32, blur: f32, aa: u32) -> Vec<Vec3> {
    let tiles: String = (0..100)
        .map(|k| {
            let (i, j) = (k % 10, k / 10);
            let mat = if (i + j) % 2 == 0 { "light" } else { "dark" };
            let s = 0.06 * wall;
            format!(
                r#"{{"type": "cube", "mat": "{mat}", "tra": [{}, {}, {}], "sca": [{s}, {s}, 0.01]}}"#,
                (f64::from(i) - 4.5) * 2.0 * f64::from(s),
                (f64::from(j) - 4.5) * 2.0 * f64::from(s),
                -wall
            )
        })
        .collect::<Vec<_>>()
        .join(",");
    let json = format!(
        r#"{{"materials": {{"light": {{"kd": [0.9, 0.9, 0.9]}}, "dark": {{"kd": [0.05, 0.05, 0.05]}}}},
            "root": {{"children": [{tiles}]}},
            "ambientLight": [1, 1, 1],
            "camera": {{"pos": [0, 0, 0], "fov": 40, "focalDistance": {focus}, "blurAmount": {blur}}},
            "render": {{"width": 40, "height": 40, "aa": {aa}, "dofSamples": 4}}}}"#
    );
    render(&scene(&json)).1.pixels
}

fn mean_difference(a: &[Vec3], b: &[Vec3]) -> f32 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (*x - *y).abs().max_element())
        .sum::<f32>()
        / a.len() as f32
}

#[test]
fn zero_blur_is_exactly_the_pinhole() {
    let pinhole = wall(10.0, 10.0, 0.0, 2);
    let json_default = wall(10.0, 3.0, 0.0, 2);
    assert_eq!(
        pinhole, json_default,
        "the focal distance does not matter without blur"
    );
}

#[test]
fn the_focal_plane_stays_sharp_and_the_far_plane_blurs() {
    for aa in [1, 2] {
        let sharp_in_focus = wall(10.0, 10.0, 0.0, aa);
        let lens_in_focus = wall(10.0, 10.0, 0.05, aa);
        let sharp_far = wall(30.0, 10.0, 0.0, aa);
        let lens_far = wall(30.0, 10.0, 0.05, aa);
        let in_focus = mean_difference(&sharp_in_focus, &lens_in_focus);
        let far = mean_difference(&sharp_far, &lens_far);
        assert!(
            in_focus < 0.03,
            "aa {aa}: the focal plane changed by {in_focus}"
        );
        assert!(
            far > 5.0 * in_focus && far > 0.05,
            "aa {aa}: far {far} vs in focus {in_focus}"
        );
    }
}
