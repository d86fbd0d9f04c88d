//! The per-frame Monte Carlo error estimate tracks the true error.

use dusk_renderer::scene::Scene;
use dusk_renderer::{PreparedScene, Rect, Tile};

use crate::util::scenes_dir;

fn at(name: &str, aa: u32, passes: u32, glossy_samples: u32, seed: u64) -> Tile {
    let mut s: Scene = dusk_renderer::scene::load(&scenes_dir().join(name)).unwrap();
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

#[test]
fn estimate_is_within_a_factor_of_two_of_the_true_error() {
    for name in ["glossy.json", "dof.json"] {
        let reference = at(name, 12, 4, 16, 1000);
        // aa 1 is left out: its fixed centre ray has aliasing bias, not noise,
        // which no replicate estimate can see.
        for (aa, glossy) in [(2, 1), (2, 4), (3, 4), (4, 8)] {
            let tile = at(name, aa, 2, glossy, 7);
            let truth = dusk_renderer::estimate::rmse(&tile.pixels, &reference.pixels);
            let estimate = tile.error.rmse().unwrap();
            let ratio = estimate / truth;
            assert!(
                (0.5..=2.0).contains(&ratio),
                "{name} aa {aa}: estimate {estimate:.3e}, true {truth:.3e}, ratio {ratio:.2}"
            );
        }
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
