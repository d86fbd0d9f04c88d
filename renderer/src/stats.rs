//! Counters of the work a render did.

use std::ops::{Add, AddAssign};

/// Rays cast, by kind. Integer sums, so the totals of a frame are the same
/// however it was split into tiles or threads.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct RayStats {
    /// Camera rays.
    pub primary: u64,
    /// Rays toward lights.
    pub shadow: u64,
    /// Mirror rays.
    pub reflected: u64,
    /// Refracted rays.
    pub refracted: u64,
    /// Perturbed (glossy) reflected and refracted rays.
    pub glossy: u64,
    /// Camera rays from a lens position (depth of field); part of `primary`.
    pub lens: u64,
    /// Sky evaluations (rays that left the scene under a sky).
    pub sky: u64,
    /// Fog (aerial perspective) evaluations, one per hit under a fogged sky.
    pub fog: u64,
    /// Samples whose radiance came out NaN or infinite (a bug; written as
    /// black and counted here so that tests and the CLI can see it).
    pub non_finite: u64,
    /// Pixels rendered.
    pub pixels: u64,
    /// Passes taken, summed over pixels (with adaptive sampling they vary).
    pub passes: u64,
    /// Rays of the probe pixels' second estimates, which only the error
    /// estimate reads (`estimate::Probes`); not in the counts above.
    pub probe: u64,
}

impl RayStats {
    pub fn total_rays(&self) -> u64 {
        self.primary + self.shadow + self.reflected + self.refracted + self.glossy + self.probe
    }

    /// Mean passes per pixel (0 before any pixel).
    pub fn mean_passes(&self) -> f64 {
        self.passes as f64 / self.pixels.max(1) as f64
    }

    /// The counts on one line, as `dusk-render` and the workers' render
    /// logs print them.
    pub fn summary(&self) -> String {
        format!(
            "rays: {} primary ({} through the lens), {} shadow, {} reflected, {} refracted, {} glossy, {} for the error's probes ({} total); sky {}, fog {} evaluations; {:.2} passes per pixel",
            self.primary,
            self.lens,
            self.shadow,
            self.reflected,
            self.refracted,
            self.glossy,
            self.probe,
            self.total_rays(),
            self.sky,
            self.fog,
            self.mean_passes()
        )
    }
}

impl AddAssign for RayStats {
    fn add_assign(&mut self, o: Self) {
        self.primary += o.primary;
        self.shadow += o.shadow;
        self.reflected += o.reflected;
        self.refracted += o.refracted;
        self.glossy += o.glossy;
        self.lens += o.lens;
        self.sky += o.sky;
        self.fog += o.fog;
        self.non_finite += o.non_finite;
        self.probe += o.probe;
        self.pixels += o.pixels;
        self.passes += o.passes;
    }
}

impl Add for RayStats {
    type Output = Self;
    fn add(mut self, o: Self) -> Self {
        self += o;
        self
    }
}
