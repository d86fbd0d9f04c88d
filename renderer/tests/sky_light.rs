//! Sky light (`"ambientLight": "sky"`) and the planet's ground
//! (`sky.groundAlbedo`), issue 19: the horizon without a seam, the sky's
//! light falling with the sun, byte-identical tiles with both on.

use dusk_renderer::scene::{AmbientLight, Scene};
use dusk_renderer::sky::SkyModel;
use dusk_renderer::{PreparedScene, Rect};
use glam::Vec3;

use crate::determinism::{bits, tiled};
use crate::util::{assert_finite, scene};

const GRASS: [f32; 3] = [0.28, 0.56, 0.24];

/// A one-pixel-wide column of `rows` rows seen by a camera 50 m up looking
/// level toward −z, `fov` degrees tall, over a ground plane of half-side
/// `ground` (0: none) and kd [`GRASS`], under a sky at 17:00 whose ground
/// has `albedo`, at the cityscape's fog scale.
fn column(fov: f32, rows: u32, ground: f32, albedo: [f32; 3]) -> Vec<Vec3> {
    let ground_node = if ground > 0.0 {
        format!(r#"{{"type": "plane", "mat": "g", "sca": {ground}}}"#)
    } else {
        r#"{"type": "group"}"#.to_string()
    };
    let json = format!(
        r#"{{
        "materials": {{"g": {{"kd": {GRASS:?}}}}},
        "root": {{"children": [{ground_node}]}},
        "ambientLight": "sky",
        "camera": {{"pos": [0, 50, 0], "dir": [0, 0, -1], "up": [0, 1, 0], "fov": {fov}}},
        "render": {{"width": 1, "height": {rows}, "aa": 1}},
        "sky": {{"timeOfDay": 17, "skyView": true, "fog": true, "fogScale": 20, "groundAlbedo": {albedo:?}}}
    }}"#
    );
    let prepared = PreparedScene::new(&scene(&json)).unwrap();
    let tile = prepared
        .render_tile(17.0, Rect::new(0, 0, 1, rows), &|_| {})
        .unwrap();
    assert_finite(&tile, "column");
    tile.pixels
}

fn luminance(c: Vec3) -> f32 {
    0.2126 * c.x + 0.7152 * c.y + 0.0722 * c.z
}

/// The cityscape's ground plane (10,000 units) ends 0.29° below the
/// horizontal from 50 m; the planet's limb is 0.23° down. Below the edge
/// the plane must render as the planet's ground would at the same
/// directions, so that nothing marks where one ends and the other begins.
#[test]
fn a_ground_plane_of_the_ground_albedo_continues_into_the_planet() {
    // 2° over 128 rows: 0.016° a row (the cityscape's pixels are 0.088°).
    let planet = column(2.0, 128, 0.0, GRASS);
    let plane = column(2.0, 128, 10_000.0, GRASS);
    let black = column(2.0, 128, 0.0, [0.0; 3]);
    let edge = 82; // the first row on the plane (−0.289°)
    for row in edge..128 {
        let (a, b) = (luminance(plane[row]), luminance(planet[row]));
        assert!((a - b).abs() < 0.01 * b, "row {row}: plane {a} planet {b}");
    }
    // A black planet (the ground before issue 19) leaves a dark band.
    let (a, b) = (luminance(plane[edge]), luminance(black[edge]));
    assert!(b < 0.8 * a, "black ground {b} against the plane's {a}");
}

/// The deepest valley of a column: the most any row falls short of the
/// dimmer of the brightest rows above it and below it, as a share of that
/// (0 when the column has no valley at all).
fn deepest_valley(l: &[f32]) -> f32 {
    (1..l.len() - 1)
        .map(|r| {
            let above = l[..r].iter().copied().fold(0.0, f32::max);
            let below = l[r + 1..].iter().copied().fold(0.0, f32::max);
            1.0 - l[r] / above.min(below)
        })
        .fold(0.0, f32::max)
}

/// From the horizontal (0°) down, past the sky under it, the planet's limb
/// (0.23° down), its ground and onto the plane (from 0.29°), no band of
/// rows is darker than what lies on both sides of it. With a black planet
/// ground (as before issue 19) the ground between the limb and the plane
/// is such a band.
#[test]
fn below_the_horizontal_no_band_is_darker_than_both_its_sides() {
    let valley = |albedo| {
        let l: Vec<f32> = column(2.0, 128, 10_000.0, albedo)
            .iter()
            .map(|&p| luminance(p))
            .collect();
        deepest_valley(&l[64..])
    };
    let grass = valley(GRASS);
    assert!(grass < 0.01, "a band {grass} darker than its sides");
    let black = valley([0.0; 3]);
    assert!(black > 0.1, "the black ground's band is only {black} deep");
}

/// The issue's literal check: across the horizontal (0°) the two rows
/// beside it differ by no more than the sky changes over the three rows
/// above them, with a ground plane and without. (It would have held before
/// issue 19 too, since no band stood at 0°; the test above is the one that
/// tells the planet's ground from none.)
#[test]
fn across_the_horizontal_the_sky_goes_on() {
    for ground in [0.0, 10_000.0] {
        let px = column(2.0, 128, ground, GRASS);
        let l: Vec<f32> = px.iter().map(|&p| luminance(p)).collect();
        let across = (l[63] - l[64]).abs();
        let above = (l[60] - l[63]).abs();
        assert!(
            across <= above,
            "ground {ground}: {across} across against {above} above"
        );
    }
}

/// Sky light of a level surface facing up (E/π, luminance) at `time`.
fn sky_light_up(time: f64) -> f32 {
    let s = scene(r#"{"root": {}, "ambientLight": "sky", "sky": {"skyView": true}}"#);
    let model = SkyModel::new(s.sky.as_ref().unwrap()).with_sky_light(true);
    luminance(model.at(time, 50.0).ambient(Vec3::Y))
}

#[test]
fn sky_light_falls_below_a_hundredth_of_noons_twelve_degrees_after_sunset() {
    // 18:48 puts the sun 12° below the horizon (the seed's clock).
    let (noon, night) = (sky_light_up(12.0), sky_light_up(18.8));
    assert!(noon > 0.0);
    assert!(night < 0.01 * noon, "{night} against noon's {noon}");
}

/// A white diffuse box on a grey ground, lit only by the sun and the sky,
/// from 17:30 to 18:30: its brightness falls at every step.
#[test]
fn a_white_box_darkens_steadily_through_twilight() {
    let json = r#"{
        "materials": {"white": {"kd": [1, 1, 1]}, "ground": {"kd": [0.3, 0.3, 0.3]}},
        "root": {"children": [
            {"type": "cube", "mat": "white", "tra": [0, 1, 0]},
            {"type": "plane", "mat": "ground", "sca": 100}
        ]},
        "ambientLight": "sky",
        "camera": {"pos": [4, 3, 6], "dir": [-4, -2, -6], "fov": 30},
        "render": {"width": 16, "height": 16, "aa": 1},
        "sky": {"skyView": true, "fog": false}
    }"#;
    let prepared = PreparedScene::new(&scene(json)).unwrap();
    let mut last = f32::INFINITY;
    for step in 0..=10 {
        let time = 17.5 + f64::from(step) * 0.1;
        let tile = prepared
            .render_tile(time, prepared.frame_rect(), &|_| {})
            .unwrap();
        assert_finite(&tile, "box");
        let mean = tile.pixels.iter().map(|&p| luminance(p)).sum::<f32>() / 256.0;
        assert!(mean < last, "{time}: {mean} after {last}");
        last = mean;
    }
}

/// Everything of issue 19 on, with glossy reflections and a lens: tiles
/// of any shape assemble into the frame bit for bit.
#[test]
fn tiles_with_sky_light_and_the_ground_assemble_into_the_identical_frame() {
    let json = r#"{
        "materials": {
            "gloss": {"kd": [0.5, 0.5, 0.6], "reflectivity": 0.5, "glossiness": 0.1},
            "water": {"kd": [0.02, 0.03, 0.035], "transparency": 1, "refractiveIndex": 1.33}
        },
        "root": {"children": [
            {"type": "sphere", "mat": "gloss", "tra": [0, 1, 0]},
            {"type": "cube", "mat": "water", "tra": [2, 0.2, 0], "sca": [1, 0.2, 1]}
        ]},
        "ambientLight": "sky",
        "camera": {"pos": [0, 1.5, 8], "dir": [0, -0.1, -1], "fov": 70, "blurAmount": 0.05, "focalDistance": 8},
        "render": {"width": 29, "height": 23, "aa": 2},
        "sky": {"timeOfDay": 17.6, "skyView": true, "sunDisc": true, "fog": true, "fogScale": 20}
    }"#;
    let s: Scene = scene(json);
    assert_eq!(s.ambient_light, AmbientLight::Sky);
    let prepared = PreparedScene::new(&s).unwrap();
    let whole = prepared
        .render_tile(12.0, prepared.frame_rect(), &|_| {})
        .unwrap();
    assert_finite(&whole, "whole");
    for (tw, th) in [(7, 5), (16, 16), (1, 23)] {
        let (frame, stats) = tiled(&prepared, tw, th);
        assert_eq!(bits(&frame), bits(&whole.pixels), "{tw}×{th} tiles");
        assert_eq!(stats.total_rays(), whole.stats.total_rays());
    }
}

/// The projection against the irradiance integrated directly
/// (E(n)/π = ∫ L(d)·max(n·d, 0) dω / π over a 256 × 512 grid of the same
/// radiance) for the real sky over a grey 0.3 ground, through the afternoon:
/// within 3.5% facing up (2.7% at worst, 17:30) and 2% facing sideways
/// (ACCURACY.md, "Sky light"). Bands 0-2 alone were 7% off facing up:
/// the sunlit ground below is a step at the horizon they ring on.
#[test]
fn sky_light_is_close_to_the_directly_integrated_irradiance() {
    // A 0.3 ground (3x the default): the brighter the ground, the larger
    // the step at the horizon and the error.
    let s = scene(
        r#"{"root": {}, "ambientLight": "sky", "sky": {"skyView": true, "groundAlbedo": 0.3}}"#,
    );
    let model = SkyModel::new(s.sky.as_ref().unwrap()).with_sky_light(true);
    let eye = Vec3::new(0.0, 50.0, 0.0);
    let normals = [
        ("up", Vec3::Y, 0.035),
        ("toward the sun", -Vec3::Z, 0.02),
        ("away", Vec3::Z, 0.02),
        ("across", Vec3::X, 0.02),
    ];
    for time in [12.0, 16.5, 17.5, 18.0] {
        let frame = model.at(time, 50.0);
        let (rows, cols) = (256, 512);
        let mut direct = [0.0f64; 4];
        for i in 0..rows {
            let (e0, e1) = (
                -std::f64::consts::FRAC_PI_2 + std::f64::consts::PI * i as f64 / rows as f64,
                -std::f64::consts::FRAC_PI_2 + std::f64::consts::PI * (i + 1) as f64 / rows as f64,
            );
            let e = 0.5 * (e0 + e1);
            let weight = (libm::sin(e1) - libm::sin(e0)) * 2.0 * std::f64::consts::PI / cols as f64;
            for j in 0..cols {
                let phi = 2.0 * std::f64::consts::PI * (j as f64 + 0.5) / cols as f64;
                let d = Vec3::new(
                    (libm::sin(phi) * libm::cos(e)) as f32,
                    libm::sin(e) as f32,
                    (-libm::cos(phi) * libm::cos(e)) as f32,
                );
                let l = f64::from(luminance(frame.radiance(eye, d)));
                for (k, (_, n, _)) in normals.iter().enumerate() {
                    direct[k] += l * f64::from(n.dot(d).max(0.0)) * weight;
                }
            }
        }
        for (k, (name, n, tolerance)) in normals.iter().enumerate() {
            let exact = direct[k] / std::f64::consts::PI;
            let sh = f64::from(luminance(frame.ambient(*n)));
            let error = (sh - exact).abs() / exact;
            println!(
                "{time:5}: {name:15} SH {sh:.4e} direct {exact:.4e} error {:.2}%",
                error * 100.0
            );
            assert!(error < *tolerance, "{time} {name}: {sh} against {exact}");
        }
    }
}
