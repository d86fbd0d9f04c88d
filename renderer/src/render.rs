//! Rendering a rectangle of a frame: the tile loop and anti-aliasing.
//!
//! A pixel's value depends only on the prepared scene, the frame time and
//! the pixel's position: its random numbers come from [`SampleKey`], its
//! samples are summed in a fixed order, and threads only decide which rows
//! are computed when. So a frame rendered whole and one assembled from any
//! tiling are byte-identical.

use glam::Vec3;
use rayon::prelude::*;

use crate::prepare::PreparedScene;
use crate::sampler::SampleKey;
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
        let frame = Frame {
            scene: self,
            geometry: self.geometry_at(time),
            sky: self.sky.as_ref().map(|sky| sky.at(time)),
        };
        let mut pixels = vec![Vec3::ZERO; rect.pixel_count()];
        let stats = pixels
            .par_chunks_mut(rect.width as usize)
            .enumerate()
            .map(|(row, out)| {
                let mut stats = RayStats::default();
                let y = rect.y + row as u32;
                for (col, pixel) in out.iter_mut().enumerate() {
                    *pixel = frame.pixel(time, rect.x + col as u32, y, &mut stats);
                }
                progress(u64::from(rect.width));
                stats
            })
            .reduce(RayStats::default, |a, b| a + b);
        Ok(Tile {
            rect,
            pixels,
            stats,
        })
    }
}

impl Frame<'_> {
    /// The radiance of pixel (x, y): the mean of an n×n grid of jittered
    /// samples, or the single ray through the centre when n = 1. With depth
    /// of field, each anti-aliasing sample takes one random lens position;
    /// without anti-aliasing, the lens is sampled on a jittered m×m grid
    /// (m = `dofSamples`) through the pixel centre (the seed's scheme).
    fn pixel(&self, time: f64, x: u32, y: u32, stats: &mut RayStats) -> Vec3 {
        let key = SampleKey::pixel(self.scene.seed, time, x, y);
        let camera = &self.scene.camera;
        let n = self.scene.aa;
        let lens_grid = if n == 1 && camera.has_lens() {
            self.scene.dof_samples
        } else {
            1
        };
        let per_axis = n.max(lens_grid);
        let mut sum = Vec3::ZERO;
        for j in 0..per_axis {
            for i in 0..per_axis {
                let sample = key.sample(j * per_axis + i);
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
        sum / (per_axis * per_axis) as f32
    }
}
