//! Entry points for fuzzing the renderer's parsers of untrusted input.
//!
//! Scenes and meshes come from strangers on the farm: a worker parses
//! whatever scene a job was submitted with and whatever OBJ file it
//! names. These functions take arbitrary bytes through the same code the
//! renderer uses on them and check what must hold for any input; they
//! never panic except when one of those checks (or the code under test)
//! fails, which is the bug a fuzzer looks for.
//!
//! They live here, not in the fuzz crate (`fuzz/`, cargo-fuzz on a nightly
//! toolchain), so that the fuzz targets and the stable test that replays
//! their committed corpora (`coordinator/tests/fuzz_corpora.rs`) call the
//! very same function: a regression input is caught by `cargo test`.

use glam::Vec3;

use crate::film::ToneMapper;
use crate::mesh::parse_obj;
use crate::scene::Scene;
use crate::{PreparedScene, Rect};

/// The side of the image an accepted scene is rendered at.
const SIDE: u32 = 4;

/// A scene file's bytes through [`Scene::from_json`] (parsing and
/// validation). An accepted scene must pass validation again unchanged,
/// and, with its costs capped ([`cheap`]), prepare or be refused with an
/// error, and render a 4×4 tile of finite radiance that tone-maps
/// without a panic.
pub fn scene(data: &[u8]) {
    // `scene::load` reads the file as UTF-8 text, as the coordinator does.
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let Ok(scene) = Scene::from_json(text) else {
        return;
    };
    if let Err(e) = scene.validate() {
        panic!("an accepted scene fails validation again: {e}");
    }
    render(&cheap(scene));
}

/// `scene` with the settings that only cost time (never correctness)
/// capped: a scene may ask for 16×16 samples a pixel over 16 passes with
/// 256 glossy samples, and that is slow, not wrong.
fn cheap(mut scene: Scene) -> Scene {
    let r = &mut scene.render;
    r.width = SIDE;
    r.height = SIDE;
    r.aa = r.aa.min(2);
    r.passes = 1;
    r.target_error = None;
    r.min_passes = None;
    r.max_passes = None;
    r.glossy_samples = r.glossy_samples.min(2);
    r.dof_samples = r.dof_samples.min(2);
    r.max_depth = r.max_depth.min(3);
    if let Some(sky) = &mut scene.sky {
        sky.view_samples = Some(sky.view_samples.map_or(4, |n| n.min(4)));
        sky.fog_samples = Some(sky.fog_samples.map_or(4, |n| n.min(4)));
        sky.light_samples = sky.light_samples.map(|n| n.min(4));
    }
    if let Err(e) = scene.validate() {
        panic!("capping a valid scene's costs made it invalid: {e}");
    }
    scene
}

/// Prepares and renders `scene` at its first and last frame times.
fn render(scene: &Scene) {
    // Meshes: the scene has no folder to read them from (an error).
    let Ok(prepared) = PreparedScene::new(scene) else {
        return;
    };
    let last = scene.animation.as_ref().map_or(0, |a| a.num_frames - 1);
    let tone = ToneMapper::new(&scene.render.tone_map, scene.render.exposure);
    for frame in [0, last] {
        let time = scene.frame_time(frame);
        let tile = prepared
            .render_tile(time, Rect::new(0, 0, SIDE, SIDE), &|_| {})
            .unwrap_or_else(|e| panic!("frame {frame} (time {time}) did not render: {e}"));
        assert_eq!(tile.pixels.len(), (SIDE * SIDE) as usize);
        for (i, p) in tile.pixels.iter().enumerate() {
            assert!(
                p.is_finite() && p.min_element() >= 0.0,
                "pixel {i} of frame {frame} is {p}: radiance must be finite and not negative"
            );
            tone.map(*p);
            tone.map16(*p);
        }
    }
}

/// An OBJ file's bytes through [`parse_obj`], as a worker loads a job's
/// mesh (and the coordinator checks an uploaded asset). An accepted mesh
/// has triangles and finite bounds, and a ray at its centre from outside
/// its bounds finds it at a finite distance or not at all.
pub fn obj(data: &[u8]) {
    let Ok(mesh) = parse_obj(data) else {
        return;
    };
    assert!(mesh.triangle_count() > 0, "an accepted mesh has triangles");
    let bounds = mesh.bounds();
    assert!(
        bounds.min.is_finite() && bounds.max.is_finite() && bounds.min.cmple(bounds.max).all(),
        "the bounds of an accepted mesh are {bounds:?}"
    );
    let centre = (bounds.min + bounds.max) * 0.5;
    let extent = (bounds.max - bounds.min).max_element().max(1.0);
    for d in [Vec3::NEG_Z, Vec3::X, Vec3::new(0.3, -0.5, 0.8).normalize()] {
        let o = centre - d * extent * 2.0;
        if !o.is_finite() {
            continue;
        }
        if let Some(hit) = mesh.closest(o, d, f32::INFINITY, None) {
            assert!(
                hit.hit.t.is_finite() && hit.hit.t > 0.0,
                "a hit at t = {}",
                hit.hit.t
            );
            let surface = mesh.surface(&hit);
            assert!(surface.p.is_finite(), "a hit at {}", surface.p);
        }
    }
}
