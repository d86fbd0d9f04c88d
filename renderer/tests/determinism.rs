//! A pixel depends only on the scene, the time, the settings and its
//! position: never on tiling, thread count or order.

use dusk_renderer::film::encode_png;
use dusk_renderer::scene::Scene;
use dusk_renderer::{PreparedScene, RayStats, Rect};
use glam::Vec3;

use crate::util::{render_rect, scenes_dir};

fn small_refractions() -> Scene {
    let mut scene = dusk_renderer::scene::load(&scenes_dir().join("refractions.json")).unwrap();
    scene.render.width = 61;
    scene.render.height = 37;
    scene.render.aa = 2;
    scene.validate().unwrap();
    scene
}

/// Renders the frame as a grid of tiles of at most `tw`×`th` (uneven at the
/// edges) and reassembles it.
pub(crate) fn tiled(prepared: &PreparedScene, tw: u32, th: u32) -> (Vec<Vec3>, RayStats) {
    let (w, h) = (prepared.width, prepared.height);
    let mut frame = vec![Vec3::NAN; (w * h) as usize];
    let mut stats = RayStats::default();
    for y in (0..h).step_by(th as usize) {
        for x in (0..w).step_by(tw as usize) {
            let rect = Rect::new(x, y, tw.min(w - x), th.min(h - y));
            let tile = render_rect(prepared, rect);
            stats += tile.stats;
            for row in 0..rect.height {
                for col in 0..rect.width {
                    frame[((y + row) * w + x + col) as usize] =
                        tile.pixels[(row * rect.width + col) as usize];
                }
            }
        }
    }
    (frame, stats)
}

pub(crate) fn bits(pixels: &[Vec3]) -> Vec<u32> {
    pixels
        .iter()
        .flat_map(|p| p.to_array().map(f32::to_bits))
        .collect()
}

#[test]
fn tiles_assemble_into_the_identical_frame() {
    let prepared = PreparedScene::new(&small_refractions()).unwrap();
    let whole = render_rect(&prepared, prepared.frame_rect());
    for (tw, th) in [(7, 5), (16, 16), (61, 1), (1, 37)] {
        let (frame, stats) = tiled(&prepared, tw, th);
        assert_eq!(bits(&frame), bits(&whole.pixels), "{tw}×{th} tiles differ");
        assert_eq!(stats, whole.stats, "{tw}×{th} tiles cast different rays");
    }
}

#[test]
fn adaptive_tiles_assemble_into_the_identical_frame() {
    let mut scene = small_refractions();
    scene.render.target_error = Some(0.01);
    scene.render.max_passes = Some(6);
    scene.validate().unwrap();
    let prepared = PreparedScene::new(&scene).unwrap();
    let whole = render_rect(&prepared, prepared.frame_rect());
    let mean = whole.stats.mean_passes();
    assert!(
        mean > 3.0 && mean < 6.0,
        "pixels stop at different passes: mean {mean}"
    );
    for (tw, th) in [(7, 5), (61, 1), (1, 37)] {
        let (frame, stats) = tiled(&prepared, tw, th);
        assert_eq!(bits(&frame), bits(&whole.pixels), "{tw}×{th} tiles differ");
        assert_eq!(stats, whole.stats, "{tw}×{th} tiles cast different rays");
    }
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap()
        .install(|| render_rect(&prepared, prepared.frame_rect()));
    assert_eq!(bits(&one.pixels), bits(&whole.pixels), "threads differ");
}

#[test]
fn png_of_assembled_tiles_is_byte_identical() {
    let prepared = PreparedScene::new(&small_refractions()).unwrap();
    let whole = render_rect(&prepared, prepared.frame_rect());
    let (frame, _) = tiled(&prepared, 7, 5);
    let tone = |pixels: &[Vec3]| -> Vec<u8> {
        pixels
            .iter()
            .flat_map(|p| prepared.tone_mapper.map(*p))
            .collect()
    };
    let (w, h) = (prepared.width, prepared.height);
    assert_eq!(
        encode_png(w, h, &tone(&frame)).unwrap(),
        encode_png(w, h, &whole.to_rgb8(&prepared)).unwrap()
    );
}

#[test]
fn thread_count_does_not_matter() {
    let prepared = PreparedScene::new(&small_refractions()).unwrap();
    let with_threads = |n: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build()
            .unwrap();
        pool.install(|| render_rect(&prepared, prepared.frame_rect()))
    };
    let one = with_threads(1);
    let three = with_threads(3);
    assert_eq!(bits(&one.pixels), bits(&three.pixels));
    assert_eq!(one.stats, three.stats);
}

#[test]
fn seed_and_time_change_the_noise_but_not_the_picture() {
    let scene = small_refractions();
    let a = PreparedScene::new(&scene).unwrap();
    let mut reseeded = scene.clone();
    reseeded.render.seed = 99;
    let b = PreparedScene::new(&reseeded).unwrap();
    let pa = render_rect(&a, a.frame_rect()).pixels;
    let pb = render_rect(&b, b.frame_rect()).pixels;
    let pt = a.render_tile(13.0, a.frame_rect(), &|_| {}).unwrap().pixels;
    assert_ne!(bits(&pa), bits(&pb), "the seed drives the jitter");
    assert_ne!(bits(&pa), bits(&pt), "the frame time drives the jitter");
    let mean = |p: &[Vec3]| p.iter().copied().sum::<Vec3>() / p.len() as f32;
    assert!(
        (mean(&pa) - mean(&pb)).length() < 0.01,
        "same picture on average"
    );
}

#[test]
fn tiles_outside_the_frame_are_refused() {
    let prepared = PreparedScene::new(&small_refractions()).unwrap();
    for rect in [
        Rect::new(60, 0, 2, 1),
        Rect::new(0, 0, 0, 5),
        Rect::new(u32::MAX, 0, 2, 2),
    ] {
        assert!(
            prepared.render_tile(12.0, rect, &|_| {}).is_err(),
            "{rect:?}"
        );
    }
    assert!(
        prepared
            .render_tile(f64::NAN, prepared.frame_rect(), &|_| {})
            .is_err()
    );
}
