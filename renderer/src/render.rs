//! Rendering a rectangle of a frame: the tile loop and anti-aliasing.
//!
//! A pixel's value depends only on the prepared scene, the frame time and
//! the pixel's position: its random numbers come from [`SampleKey`], its
//! samples are summed in a fixed order, and threads only decide which rows
//! are computed when. So a frame rendered whole and one assembled from any
//! tiling are byte-identical.

use glam::Vec3;
use rayon::prelude::*;

use std::time::Instant;

use crate::estimate::{ErrorSums, mean_and_variance};
use crate::prepare::PreparedScene;
use crate::sampler::SampleKey;
use crate::scene::MAX_PASSES;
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
    /// state (placing animated instances, the sun) before any pixel.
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

    /// Renders `rect` of the frame at `time` (hours of the day) on the
    /// current rayon pool. `progress` is called with a pixel count as rows
    /// finish, from any thread.
    pub fn render_tile(
        &self,
        time: f64,
        rect: Rect,
        progress: &(dyn Fn(u64) + Sync),
    ) -> Result<Tile, RenderError> {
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
        if !inside {
            return Err(RenderError::TileOutside {
                x: rect.x,
                y: rect.y,
                width: rect.width,
                height: rect.height,
                frame_width: self.width,
                frame_height: self.height,
            });
        }
        if !time.is_finite() {
            return Err(RenderError::BadTime(time));
        }
        let started = Instant::now();
        let frame = Frame {
            scene: self,
            geometry: self.geometry_at(time),
            sky: self
                .sky
                .as_ref()
                .map(|sky| sky.at(time, f64::from(self.camera.position().y))),
        };
        let prepare_seconds = started.elapsed().as_secs_f64();
        let mut pixels = vec![Vec3::ZERO; rect.pixel_count()];
        let empty = || {
            (
                RayStats::default(),
                ErrorSums {
                    passes: self.passes,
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
            prepare_seconds,
        })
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
        let mut k = 0;
        while k < max {
            means[k as usize] = self.pass(key, k, x, y, stats);
            k += 1;
            if k >= min && adaptive.is_some_and(|a| a.met(&means[..k as usize])) {
                break;
            }
        }
        stats.pixels += 1;
        stats.passes += u64::from(k);
        mean_and_variance(&means[..k as usize])
    }

    /// One pass over pixel (x, y). With depth of field, each
    /// anti-aliasing sample takes one random lens position; without
    /// anti-aliasing, the lens is sampled on a jittered m×m grid
    /// (m = `dofSamples`) through the pixel centre (the seed's scheme).
    fn pass(&self, key: SampleKey, pass: u32, x: u32, y: u32, stats: &mut RayStats) -> Vec3 {
        let camera = &self.scene.camera;
        let n = self.scene.aa;
        let lens_grid = if n == 1 && camera.has_lens() {
            self.scene.dof_samples
        } else {
            1
        };
        let per_axis = n.max(lens_grid);
        let per_pass = per_axis * per_axis;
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
                    let (dx, dy) = (stratum(i, rng.next_f32()), stratum(j, rng.next_f32()));
                    if camera.has_lens() {
                        stats.lens += 1;
                        let (lu, lv) = (2.0 * rng.next_f32() - 1.0, 2.0 * rng.next_f32() - 1.0);
                        camera.lens_ray(x as f32 + dx, y as f32 + dy, lu, lv)
                    } else {
                        camera.ray(x as f32 + dx, y as f32 + dy)
                    }
                };
                stats.primary += 1;
                let radiance = self.trace(&ray, None, PathState::primary(sample), stats);
                if radiance.is_finite() {
                    sum += radiance;
                } else {
                    debug_assert!(false, "non-finite radiance {radiance} at pixel ({x}, {y})");
                    stats.non_finite += 1;
                }
            }
        }
        sum / per_pass as f32
    }
}
