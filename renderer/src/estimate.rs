//! The Monte Carlo error of a rendered frame, estimated from independent
//! replicate passes.
//!
//! Stratified samples are not independent, so their sample variance
//! overstates the error of their mean. Instead each pixel is rendered as K
//! passes (`render.passes`), each a full stratified set with its own random
//! streams; the pass means are independent and identically distributed, so
//! the variance of the pixel's value (their mean) is estimated without bias
//! by Σ(mₖ − m̄)² / (K(K − 1)). A frame's estimate is the root of the mean
//! of that over pixels and colour channels: the expected RMSE of the frame
//! against the converged image, in linear radiance.
//!
//! A tile returns the sum behind its estimate as a fixed-point integer, so
//! the sums of any tiling of a frame add up to exactly the whole frame's
//! (floating-point sums would depend on the order).

use std::ops::{Add, AddAssign};

use glam::Vec3;

/// Fixed-point scale of the variance sums (2⁴⁰: resolves 1e-12).
const SCALE: f64 = (1u64 << 40) as f64;
/// Per-pixel variances are capped here before summing (radiance² units),
/// so that no single pixel (a sun disc) can overflow the sum.
const CAP: f64 = 1e12;

/// The sums behind an error estimate.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ErrorSums {
    /// Σ over pixels of the estimated variance of the pixel value (mean of
    /// the three channels), in units of 2⁻⁴⁰.
    pub variance: u128,
    /// Pixels summed.
    pub pixels: u64,
    /// Passes per pixel (0 when no estimate is possible: one pass).
    pub passes: u32,
}

impl ErrorSums {
    /// Adds one pixel's variance estimate.
    pub fn add_pixel(&mut self, variance: f64) {
        let v = if variance.is_finite() {
            variance.clamp(0.0, CAP)
        } else {
            CAP
        };
        self.variance += (v * SCALE).round() as u128;
        self.pixels += 1;
    }

    /// The estimated RMSE of the pixels, or `None` with a single pass.
    pub fn rmse(&self) -> Option<f64> {
        (self.passes >= 2 && self.pixels > 0)
            .then(|| (self.variance as f64 / SCALE / self.pixels as f64).sqrt())
    }
}

impl AddAssign for ErrorSums {
    fn add_assign(&mut self, o: Self) {
        self.variance += o.variance;
        self.pixels += o.pixels;
        self.passes = self.passes.max(o.passes);
    }
}

impl Add for ErrorSums {
    type Output = Self;
    fn add(mut self, o: Self) -> Self {
        self += o;
        self
    }
}

/// The RMSE between two images of linear radiance (over pixels and
/// channels): the true error an estimate is checked against.
pub fn rmse(a: &[Vec3], b: &[Vec3]) -> f64 {
    assert_eq!(a.len(), b.len(), "images of different sizes");
    let ss: f64 = a
        .iter()
        .zip(b)
        .map(|(x, y)| f64::from((*x - *y).length_squared()) / 3.0)
        .sum();
    (ss / a.len().max(1) as f64).sqrt()
}

#[cfg(test)]
// Tests compute expected values with std's functions; pixels never do.
#[allow(clippy::disallowed_methods)]
mod tests {
    use super::*;

    #[test]
    fn sums_are_exact_in_any_order() {
        let values: Vec<f64> = (0..1000)
            .map(|i| (f64::from(i) * 0.37).sin().abs() * 1e-3)
            .collect();
        let mut forward = ErrorSums {
            passes: 2,
            ..Default::default()
        };
        values.iter().for_each(|v| forward.add_pixel(*v));
        let mut halves = [ErrorSums {
            passes: 2,
            ..Default::default()
        }; 2];
        for (i, v) in values.iter().enumerate().rev() {
            halves[i % 2].add_pixel(*v);
        }
        assert_eq!(forward, halves[0] + halves[1]);
        let mean = values.iter().sum::<f64>() / 1000.0;
        assert!((forward.rmse().unwrap() - mean.sqrt()).abs() < 1e-9);
    }

    #[test]
    fn one_pass_has_no_estimate_and_bad_values_are_capped() {
        let mut s = ErrorSums {
            passes: 1,
            ..Default::default()
        };
        s.add_pixel(1.0);
        assert_eq!(s.rmse(), None);
        let mut s = ErrorSums {
            passes: 2,
            ..Default::default()
        };
        s.add_pixel(f64::NAN);
        s.add_pixel(1e300);
        assert!(s.rmse().unwrap().is_finite());
    }
}
