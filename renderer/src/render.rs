//! Rendering a rectangle of a frame: the tile loop and anti-aliasing.
//!
//! A pixel's value depends only on the prepared scene, the frame time and
//! the pixel's position: its random numbers come from [`SampleKey`], its
//! samples are summed in a fixed order, and threads only decide which rows
//! are computed when. So a frame rendered whole and one assembled from any
//! tiling are byte-identical.
//!
//! A frame's time-dependent state (animated instances placed and their
//! top-level BVH, the sky's tables for that sun) can cost as much as a
//! small tile, so it is built once by [`PreparedScene::frame`] and shared
//! by all the tiles rendered from the [`PreparedFrame`]; since it depends
//! only on the scene and the time, a tile is the same whichever frame
//! value it was rendered from.

use glam::Vec3;
use rayon::prelude::*;

use std::sync::Arc;
use std::time::Instant;

use crate::estimate::{ErrorSums, SampleMoments, mean_and_variance};
use crate::prepare::{PreparedScene, SceneGeometry};
use crate::sampler::{SampleKey, sobol};
use crate::scene::MAX_PASSES;
use crate::sky::{FrameSky, PixelSky};
use crate::stats::RayStats;
use crate::trace::{Frame, PathState};

/// A rectangle of the frame, in pixels from the top-left corner.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Rect {
    pub x: u32,
    pub y: u32,
    pub width: u32,
    pub height: u32,
}

impl Rect {
    pub fn new(x: u32, y: u32, width: u32, height: u32) -> Self {
        Self {
            x,
            y,
            width,
            height,
        }
    }

    pub fn pixel_count(&self) -> usize {
        self.width as usize * self.height as usize
    }
}

/// A rendered rectangle: linear radiance, row-major, top row first.
#[derive(Debug, Clone)]
pub struct Tile {
    pub rect: Rect,
    pub pixels: Vec<Vec3>,
    pub stats: RayStats,
    /// The sums behind the tile's Monte Carlo error estimate.
    pub error: ErrorSums,
    /// Wall-clock seconds the tile took.
    pub wall_seconds: f64,
    /// Seconds of computing summed over threads (rows' render times).
    pub cpu_seconds: f64,
    /// Of the wall time, seconds spent preparing the frame's time-dependent
    /// state (placing animated instances, the sky and its sun) for this
    /// tile: the whole cost with [`PreparedScene::render_tile`], 0 for a
    /// tile of a [`PreparedFrame`] made earlier (the cost was the frame's:
    /// [`PreparedFrame::prepare_seconds`]).
    pub prepare_seconds: f64,
}

/// A tile that cannot be rendered.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum RenderError {
    #[error(
        "tile {x},{y},{width},{height} is empty or reaches outside the {frame_width}×{frame_height} frame"
    )]
    TileOutside {
        x: u32,
        y: u32,
        width: u32,
        height: u32,
        frame_width: u32,
        frame_height: u32,
    },
    #[error("frame time {0} is not finite")]
    BadTime(f64),
}

impl Tile {
    /// The tile's pixels as 8-bit sRGB, through the scene's tone mapper.
    pub fn to_rgb8(&self, scene: &PreparedScene) -> Vec<u8> {
        self.pixels
            .par_iter()
            .flat_map_iter(|p| scene.tone_mapper.map(*p))
            .collect()
    }
}

impl Tile {
    /// The tile encoded in `format`, through the scene's tone mapper.
    pub fn encode(
        &self,
        format: crate::film::Format,
        scene: &PreparedScene,
    ) -> Result<Vec<u8>, crate::film::OutputError> {
        format.encode(
            self.rect.width,
            self.rect.height,
            &self.pixels,
            &scene.tone_mapper,
        )
    }
}

impl PreparedScene {
    /// The whole frame as one rectangle.
    pub fn frame_rect(&self) -> Rect {
        Rect::new(0, 0, self.width, self.height)
    }

    /// Prepares the frame at `time` (hours of the day): everything that
    /// depends on the time but not on the pixel, built once for all of the
    /// frame's tiles. This is the one place that per-frame state is built.
    pub fn frame(&self, time: f64) -> Result<PreparedFrame, RenderError> {
        if !time.is_finite() {
            return Err(RenderError::BadTime(time));
        }
        let started = Instant::now();
        let geometry = self.geometry_at(time);
        let sky = self.sky.as_ref().map(|sky| {
            let extent = self.fog_extent(&geometry, sky.fog_scale);
            Arc::new(sky.frame(time, f64::from(self.camera.position().y), extent))
        });
        Ok(PreparedFrame {
            time,
            geometry,
            sky,
            prepare_seconds: started.elapsed().as_secs_f64(),
        })
    }

    /// Renders `rect` of the frame at `time` (hours of the day) on the
    /// current rayon pool, preparing the frame for this tile alone (see
    /// [`PreparedScene::frame`] to share that work between tiles). The
    /// tile's `prepare_seconds` is what preparing the frame took, and its
    /// `wall_seconds` include it. `progress` is called with a pixel count
    /// as rows finish, from any thread.
    pub fn render_tile(
        &self,
        time: f64,
        rect: Rect,
        progress: &(dyn Fn(u64) + Sync),
    ) -> Result<Tile, RenderError> {
        self.check_rect(rect)?;
        let frame = self.frame(time)?;
        let tile = frame.render_tile(self, rect, progress)?;
        Ok(tile.with_preparation(frame.prepare_seconds))
    }

    /// An error unless `rect` is a non-empty part of the frame.
    fn check_rect(&self, rect: Rect) -> Result<(), RenderError> {
        let inside = rect.width > 0
            && rect.height > 0
            && rect
                .x
                .checked_add(rect.width)
                .is_some_and(|r| r <= self.width)
            && rect
                .y
                .checked_add(rect.height)
                .is_some_and(|b| b <= self.height);
        if inside {
            Ok(())
        } else {
            Err(RenderError::TileOutside {
                x: rect.x,
                y: rect.y,
                width: rect.width,
                height: rect.height,
                frame_width: self.width,
                frame_height: self.height,
            })
        }
    }
}

/// A frame of a prepared scene at one time, made ready for any number of
/// its tiles: the geometry at that time (for an animated scene, every
/// instance placed and a new top-level BVH) and the sky of that time (its
/// sun and tables). Rendering a tile of it repeats none of that work, and
/// gives the same bytes as [`PreparedScene::render_tile`] at its time.
///
/// It holds no reference to its scene, so that it can be kept beside it
/// (the farm's worker keeps the frames it is rendering); the scene is
/// passed to [`PreparedFrame::render_tile`] and must be the one that made
/// it.
#[derive(Debug, Clone)]
pub struct PreparedFrame {
    time: f64,
    geometry: Arc<SceneGeometry>,
    sky: Option<Arc<FrameSky>>,
    prepare_seconds: f64,
}

impl PreparedFrame {
    /// The frame's time, hours of the day.
    pub fn time(&self) -> f64 {
        self.time
    }

    /// Wall-clock seconds it took to prepare.
    pub fn prepare_seconds(&self) -> f64 {
        self.prepare_seconds
    }

    /// Renders `rect` of this frame of `scene` (the scene that made it) on
    /// the current rayon pool. The tile's `prepare_seconds` is 0 and its
    /// `wall_seconds` are the pixels' alone: the frame was prepared before.
    /// `progress` is called with a pixel count as rows finish, from any
    /// thread.
    pub fn render_tile(
        &self,
        scene: &PreparedScene,
        rect: Rect,
        progress: &(dyn Fn(u64) + Sync),
    ) -> Result<Tile, RenderError> {
        scene.check_rect(rect)?;
        let started = Instant::now();
        let frame = Frame {
            scene,
            geometry: Arc::clone(&self.geometry),
            sky: self.sky.clone(),
        };
        let time = self.time;
        let mut pixels = vec![Vec3::ZERO; rect.pixel_count()];
        let empty = || {
            (
                RayStats::default(),
                ErrorSums {
                    passes: scene.passes,
                    ..Default::default()
                },
                0.0f64,
            )
        };
        let (stats, error, cpu_seconds) = pixels
            .par_chunks_mut(rect.width as usize)
            .enumerate()
            .map(|(row, out)| {
                let row_started = Instant::now();
                let (mut stats, mut error, _) = empty();
                let y = rect.y + row as u32;
                for (col, pixel) in out.iter_mut().enumerate() {
                    let (value, variance) = frame.pixel(time, rect.x + col as u32, y, &mut stats);
                    *pixel = value;
                    error.add_pixel(variance);
                }
                progress(u64::from(rect.width));
                (stats, error, row_started.elapsed().as_secs_f64())
            })
            .reduce(empty, |a, b| (a.0 + b.0, a.1 + b.1, a.2 + b.2));
        Ok(Tile {
            rect,
            pixels,
            stats,
            error,
            wall_seconds: started.elapsed().as_secs_f64(),
            cpu_seconds,
            prepare_seconds: 0.0,
        })
    }
}

impl Tile {
    /// The tile as rendered with `seconds` of frame preparation of its
    /// own: they are added to its wall time and reported as its
    /// `prepare_seconds`.
    pub fn with_preparation(mut self, seconds: f64) -> Self {
        self.wall_seconds += seconds;
        self.prepare_seconds = seconds;
        self
    }
}

impl Frame<'_> {
    /// The radiance of pixel (x, y) and the estimated variance of that
    /// value: the mean of `passes` independent passes (see
    /// [`crate::estimate`]), each the mean of an n×n grid of jittered
    /// samples, or of the single ray through the centre when n = 1. With
    /// adaptive sampling, passes stop once the pixel's own estimate meets
    /// the target ([`crate::estimate::Adaptive`]).
    fn pixel(&self, time: f64, x: u32, y: u32, stats: &mut RayStats) -> (Vec3, f64) {
        let key = SampleKey::pixel(self.scene.seed, time, x, y);
        let adaptive = self.scene.adaptive;
        let (min, max) = match adaptive {
            Some(a) => (a.min_passes, a.max_passes),
            None => (self.scene.effective_passes, self.scene.effective_passes),
        };
        let mut means = [Vec3::ZERO; MAX_PASSES as usize];
        let mut samples = SampleMoments::default();
        let mut sky = self.pixel_sky(x, y);
        let mut k = 0;
        while k < max {
            means[k as usize] = self.pass(key, k, (x, y), &mut samples, &mut sky, stats);
            k += 1;
            if k >= min && adaptive.is_some_and(|a| a.met(&means[..k as usize], &samples)) {
                break;
            }
        }
        stats.pixels += 1;
        stats.passes += u64::from(k);
        let (value, variance) = mean_and_variance(&means[..k as usize]);
        let variance = match self.scene.probes {
            None => variance,
            Some(probes) if probes.takes(key) => {
                probes.variance(value, self.probe(key, k, x, y, stats))
            }
            Some(_) => 0.0,
        };
        (value, variance)
    }

    /// The sky pixel (x, y)'s camera rays share where the sky-view table
    /// does not hold it ([`PixelSky`]).
    fn pixel_sky(&self, x: u32, y: u32) -> PixelSky {
        PixelSky::new(self.scene.camera.ray(x as f32 + 0.5, y as f32 + 0.5).dir)
    }

    /// A probe pixel's second estimate of itself (see
    /// [`crate::estimate::Probes`]): `passes` passes from its probe key,
    /// so with its own scrambling and random streams. Its rays are counted
    /// apart (`RayStats::probe`); its samples go nowhere else.
    fn probe(&self, key: SampleKey, passes: u32, x: u32, y: u32, stats: &mut RayStats) -> Vec3 {
        let key = key.probe();
        let mut samples = SampleMoments::default();
        let mut sky = self.pixel_sky(x, y);
        let mut own = RayStats::default();
        let mut sum = Vec3::ZERO;
        for pass in 0..passes {
            sum += self.pass(key, pass, (x, y), &mut samples, &mut sky, &mut own);
        }
        stats.probe += own.total_rays();
        stats.non_finite += own.non_finite;
        sum / passes as f32
    }

    /// One pass over pixel (x, y). With depth of field, each
    /// anti-aliasing sample takes one random lens position; without
    /// anti-aliasing, the lens is sampled on a jittered m×m grid
    /// (m = `dofSamples`) through the pixel centre (the seed's scheme).
    /// Positions in the pixel come from its scrambled Sobol sequence for
    /// 2ᵏ×2ᵏ grids ([`sobol`]), jittered in their cells otherwise. Every
    /// finite sample is also added to `samples` (the stopping rule's check),
    /// and the pixel's directly integrated sky is kept in `sky`.
    fn pass(
        &self,
        key: SampleKey,
        pass: u32,
        (x, y): (u32, u32),
        samples: &mut SampleMoments,
        sky: &mut PixelSky,
        stats: &mut RayStats,
    ) -> Vec3 {
        let camera = &self.scene.camera;
        let n = self.scene.aa;
        let lens_grid = if n == 1 && camera.has_lens() {
            self.scene.dof_samples
        } else {
            1
        };
        let per_axis = n.max(lens_grid);
        let per_pass = per_axis * per_axis;
        let seeds = key.scrambling_seeds();
        let mut sum = Vec3::ZERO;
        for j in 0..per_axis {
            for i in 0..per_axis {
                let sample = key.sample(pass * per_pass + j * per_axis + i);
                let mut rng = sample.rng();
                let stratum = |k: u32, u: f32| (k as f32 + u) / per_axis as f32;
                let ray = if n == 1 && !camera.has_lens() {
                    camera.ray(x as f32 + 0.5, y as f32 + 0.5)
                } else if n == 1 {
                    // Lens grid through the pixel centre.
                    let (lu, lv) = (stratum(i, rng.next_f32()), stratum(j, rng.next_f32()));
                    stats.lens += 1;
                    camera.lens_ray(
                        x as f32 + 0.5,
                        y as f32 + 0.5,
                        2.0 * lu - 1.0,
                        2.0 * lv - 1.0,
                    )
                } else {
                    let (dx, dy) = if sobol::used_for(n) {
                        sobol::position(pass * per_pass + j * per_axis + i, seeds)
                    } else {
                        (stratum(i, rng.next_f32()), stratum(j, rng.next_f32()))
                    };
                    if camera.has_lens() {
                        stats.lens += 1;
                        let (lu, lv) = (2.0 * rng.next_f32() - 1.0, 2.0 * rng.next_f32() - 1.0);
                        camera.lens_ray(x as f32 + dx, y as f32 + dy, lu, lv)
                    } else {
                        camera.ray(x as f32 + dx, y as f32 + dy)
                    }
                };
                stats.primary += 1;
                let radiance = self.trace_camera(&ray, PathState::primary(sample), stats, sky);
                if radiance.is_finite() {
                    sum += radiance;
                    samples.add(radiance);
                } else {
                    debug_assert!(false, "non-finite radiance {radiance} at pixel ({x}, {y})");
                    stats.non_finite += 1;
                }
            }
        }
        sum / per_pass as f32
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::{self, Scene};

    /// The gallery's keyframed scene (animated instances, sky with fog and
    /// its sky-view table) small enough to render whole in a unit test.
    fn animated() -> (Scene, PreparedScene) {
        let file = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../scenes/gallery_keyframes.json");
        let mut scene = scene::load(&file).unwrap();
        scene.render.width = 24;
        scene.render.height = 16;
        scene.sky.as_mut().unwrap().sky_view = true;
        scene.validate().unwrap();
        let prepared = PreparedScene::new(&scene).unwrap();
        (scene, prepared)
    }

    /// The tiles of a 3×2 tiling of the frame, in no particular order.
    fn tiling(scene: &PreparedScene) -> Vec<Rect> {
        let (w, h) = (scene.width / 3, scene.height / 2);
        (0..2)
            .flat_map(|j| (0..3).map(move |i| Rect::new(i * w, j * h, w, h)))
            .rev()
            .collect()
    }

    #[test]
    fn a_tile_of_a_reused_frame_equals_one_rendered_on_its_own() {
        let (scene, prepared) = animated();
        let time = scene.frame_time(7);
        let frame = prepared.frame(time).unwrap();
        assert_eq!(frame.time(), time);
        let rect = Rect::new(5, 3, 11, 9);
        // The frame serves other tiles first, then this one.
        frame
            .render_tile(&prepared, Rect::new(0, 0, 4, 4), &|_| {})
            .unwrap();
        let reused = frame.render_tile(&prepared, rect, &|_| {}).unwrap();
        let alone = prepared.render_tile(time, rect, &|_| {}).unwrap();
        assert_eq!(reused.to_rgb8(&prepared), alone.to_rgb8(&prepared));
        let bits = |t: &Tile| {
            t.pixels
                .iter()
                .map(|p| p.to_array().map(f32::to_bits))
                .collect::<Vec<_>>()
        };
        assert_eq!(bits(&reused), bits(&alone));
        assert_eq!(reused.stats, alone.stats);
        assert_eq!(
            reused.prepare_seconds, 0.0,
            "a reused frame costs the tile nothing"
        );
        assert!(alone.prepare_seconds > 0.0 && alone.wall_seconds >= alone.prepare_seconds);
    }

    #[test]
    fn a_frame_assembled_from_one_prepared_frame_equals_the_whole_render() {
        let (scene, prepared) = animated();
        let time = scene.frame_time(12);
        let whole = prepared
            .render_tile(time, prepared.frame_rect(), &|_| {})
            .unwrap();
        let frame = prepared.frame(time).unwrap();
        let mut assembled = vec![Vec3::NAN; prepared.frame_rect().pixel_count()];
        for rect in tiling(&prepared) {
            let tile = frame.render_tile(&prepared, rect, &|_| {}).unwrap();
            for (row, line) in tile.pixels.chunks(rect.width as usize).enumerate() {
                let start = (rect.y as usize + row) * prepared.width as usize + rect.x as usize;
                assembled[start..start + line.len()].copy_from_slice(line);
            }
        }
        let bits = |p: &[Vec3]| {
            p.iter()
                .map(|v| v.to_array().map(f32::to_bits))
                .collect::<Vec<_>>()
        };
        assert_eq!(bits(&assembled), bits(&whole.pixels));
    }

    #[test]
    fn frames_at_other_times_differ() {
        // Guards the tests above against a scene whose frames are all alike.
        let (scene, prepared) = animated();
        let rect = prepared.frame_rect();
        let at = |frame| {
            let f = prepared.frame(scene.frame_time(frame)).unwrap();
            f.render_tile(&prepared, rect, &|_| {}).unwrap().pixels
        };
        assert_ne!(at(0), at(19));
    }

    #[test]
    fn a_bad_time_or_rect_is_refused() {
        let (_, prepared) = animated();
        assert!(matches!(
            prepared.frame(f64::INFINITY),
            Err(RenderError::BadTime(_))
        ));
        let frame = prepared.frame(17.0).unwrap();
        let outside = Rect::new(20, 0, 8, 8);
        assert!(matches!(
            frame.render_tile(&prepared, outside, &|_| {}),
            Err(RenderError::TileOutside { .. })
        ));
    }
}
