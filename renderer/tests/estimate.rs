//! The per-frame Monte Carlo error estimate tracks the true error.

use std::sync::OnceLock;

use dusk_renderer::scene::Scene;
use dusk_renderer::{PreparedScene, Rect, Tile};

use crate::util::scenes_dir;

fn at(name: &str, aa: u32, passes: u32, glossy_samples: u32, seed: u64) -> Tile {
    at_with(name, aa, passes, glossy_samples, seed, None)
}

fn at_with(
    name: &str,
    aa: u32,
    passes: u32,
    glossy_samples: u32,
    seed: u64,
    target_error: Option<f64>,
) -> Tile {
    let mut s: Scene = dusk_renderer::scene::load(&scenes_dir().join(name)).unwrap();
    s.render.target_error = target_error;
    s.render.width = 64;
    s.render.height = 36;
    s.render.aa = aa;
    s.render.passes = passes;
    s.render.glossy_samples = glossy_samples;
    s.render.seed = seed;
    s.validate().unwrap();
    let p = PreparedScene::new(&s).unwrap();
    p.render_tile(s.default_time(), Rect::new(0, 0, 64, 36), &|_| {})
        .unwrap()
}

/// The converged image of a scene (12×12 samples, 4 passes, 16 glossy
/// rays), rendered once for every test that needs it.
fn reference(name: &str) -> &'static Tile {
    static GLOSSY: OnceLock<Tile> = OnceLock::new();
    static DOF: OnceLock<Tile> = OnceLock::new();
    let cell = if name == "glossy.json" { &GLOSSY } else { &DOF };
    cell.get_or_init(|| at(name, 12, 4, 16, 1000))
}

#[test]
fn estimate_is_within_a_factor_of_two_of_the_true_error() {
    for name in ["glossy.json", "dof.json"] {
        let reference = reference(name);
        // aa 1 is left out: its fixed centre ray has aliasing bias, not noise,
        // which no replicate estimate can see.
        for (aa, glossy) in [(2, 1), (2, 4), (3, 4), (4, 8)] {
            let tile = at(name, aa, 2, glossy, 7);
            let truth = dusk_renderer::estimate::rmse(&tile.pixels, &reference.pixels);
            let estimate = tile.error.rmse().unwrap();
            let ratio = estimate / truth;
            // The table in ACCURACY.md comes from these lines (--nocapture).
            eprintln!(
                "{name} aa {aa} glossy {glossy}: estimate {estimate:.2e}, true {truth:.2e}, ratio {ratio:.2}"
            );
            assert!(
                (0.5..=2.0).contains(&ratio),
                "{name} aa {aa}: estimate {estimate:.3e}, true {truth:.3e}, ratio {ratio:.2}"
            );
        }
    }
}

/// Adaptive stopping biases the estimate low (a pixel stops when its
/// estimate happens to be low); the frame's estimate must still be within
/// 2× of the truth, and the adaptive frame no worse than fixed 2 passes.
#[test]
fn adaptive_estimate_tracks_the_truth() {
    let name = "glossy.json";
    let reference = reference(name);
    let fixed = at(name, 2, 2, 4, 7);
    let fixed_truth = dusk_renderer::estimate::rmse(&fixed.pixels, &reference.pixels);
    for target in [0.1, 0.03] {
        let tile = at_with(name, 2, 2, 4, 7, Some(target));
        let truth = dusk_renderer::estimate::rmse(&tile.pixels, &reference.pixels);
        let estimate = tile.error.rmse().unwrap();
        let ratio = estimate / truth;
        let passes = tile.stats.mean_passes();
        assert!(
            (0.5..=2.0).contains(&ratio),
            "target {target}: estimate {estimate:.3e}, true {truth:.3e}, ratio {ratio:.2}, {passes:.2} passes"
        );
        assert!(passes > 3.0, "target {target}: {passes:.2} passes");
        assert!(
            truth <= fixed_truth * 1.05,
            "target {target}: true {truth:.3e} against {fixed_truth:.3e} with 2 passes"
        );
    }
}

#[test]
fn tiles_sum_to_the_frame_estimate_exactly() {
    let mut s: Scene = dusk_renderer::scene::load(&scenes_dir().join("glossy.json")).unwrap();
    s.render.width = 30;
    s.render.height = 20;
    let p = PreparedScene::new(&s).unwrap();
    let whole = p.render_tile(12.0, p.frame_rect(), &|_| {}).unwrap();
    let mut sum = dusk_renderer::ErrorSums::default();
    for (x, w) in [(0, 7), (7, 13), (20, 10)] {
        for (y, h) in [(0, 9), (9, 11)] {
            sum += p
                .render_tile(12.0, Rect::new(x, y, w, h), &|_| {})
                .unwrap()
                .error;
        }
    }
    assert_eq!(sum, whole.error);
    assert!(whole.error.rmse().unwrap() > 0.0);
}

#[test]
fn deterministic_pixels_have_zero_error_and_one_pass() {
    // One centre ray, no lens, nothing glossy: every pass would be the same.
    let mut s: Scene = dusk_renderer::scene::load(&scenes_dir().join("reflections.json")).unwrap();
    s.render.width = 16;
    s.render.height = 8;
    s.render.aa = 1;
    let p = PreparedScene::new(&s).unwrap();
    assert_eq!(p.effective_passes, 1);
    let t = p.render_tile(12.0, p.frame_rect(), &|_| {}).unwrap();
    assert_eq!(t.error.rmse(), Some(0.0));
    assert_eq!(t.stats.primary, 16 * 8);
}

/// Probe pixels (aa 2ᵏ, `estimate::Probes`) only add to the estimate:
/// the image is the one without them, pixel for pixel, their rays are
/// counted apart, and which pixels are probes does not depend on tiling.
#[test]
fn probes_leave_the_image_alone_and_tile_exactly() {
    let mut s: Scene = dusk_renderer::scene::load(&scenes_dir().join("glossy.json")).unwrap();
    s.render.width = 256;
    s.render.height = 64;
    s.render.aa = 2;
    s.render.passes = 2;
    s.validate().unwrap();
    let probed = PreparedScene::new(&s).unwrap();
    assert_eq!(probed.probes.map(|p| p.every), Some(4), "16,384 pixels");
    let mut plain = PreparedScene::new(&s).unwrap();
    plain.probes = None;
    let time = s.default_time();
    let whole = probed
        .render_tile(time, probed.frame_rect(), &|_| {})
        .unwrap();
    let without = plain
        .render_tile(time, plain.frame_rect(), &|_| {})
        .unwrap();
    assert_eq!(whole.pixels, without.pixels);
    assert_ne!(whole.error, without.error);
    assert_eq!(
        whole.stats.total_rays() - whole.stats.probe,
        without.stats.total_rays()
    );
    assert_eq!(without.stats.probe, 0);
    // About one pixel in four repeats its passes for the estimate.
    let share = whole.stats.probe as f64 / without.stats.total_rays() as f64;
    assert!(
        (0.2..0.3).contains(&share),
        "probe rays {share:.3} of the image's"
    );
    let mut sum = dusk_renderer::ErrorSums::default();
    for (x, w) in [(0, 100), (100, 37), (137, 119)] {
        for (y, h) in [(0, 21), (21, 43)] {
            sum += probed
                .render_tile(time, Rect::new(x, y, w, h), &|_| {})
                .unwrap()
                .error;
        }
    }
    assert_eq!(sum, whole.error);
}
