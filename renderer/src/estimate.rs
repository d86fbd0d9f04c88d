//! The Monte Carlo error of a rendered frame, estimated from independent
//! replicate passes.
//!
//! Stratified samples are not independent, so their sample variance
//! overstates the error of their mean. Instead each pixel is rendered as K
//! passes (`render.passes`), each a full stratified set with its own random
//! streams; with jittered grids the pass means are independent and
//! identically distributed, so the variance of the pixel's value (their
//! mean) is estimated without bias by Σ(mₖ − m̄)² / (K(K − 1)). A frame's
//! estimate is the root of the mean of that over pixels and colour
//! channels: the expected RMSE of the frame against the converged image, in
//! linear radiance.
//!
//! With Sobol positions (`crate::sampler::sobol`, grids of 2ᵏ) the passes
//! fill each other's gaps, their means are negatively correlated, and the
//! same formula overstates the error (1.3–2.2× the truth on the
//! cityscape). Independent replicates would fix the estimate, but only by
//! giving up that stratification in the image itself. So the image keeps
//! it, and the frame's estimate comes from [`Probes`] instead: a random
//! one pixel in 16 renders a second, independent copy of itself that only
//! the estimate reads.
//!
//! A tile returns the sum behind its estimate as a fixed-point integer, so
//! the sums of any tiling of a frame add up to exactly the whole frame's
//! (floating-point sums would depend on the order).
//!
//! With `render.targetError` ([`Adaptive`]) a pixel stops taking passes as
//! soon as its own estimate says its value is good enough. The decision
//! reads only that pixel's own samples, so it is as deterministic as the
//! pixel itself. Stopping when the estimate happens to be low biases the
//! frame's estimate downward; ACCURACY.md ("Adaptive sampling") measures by
//! how much, and the test `adaptive_estimate_tracks_the_truth` keeps it
//! within 2× of the true error.

use std::ops::{Add, AddAssign};

use glam::Vec3;

use crate::film::ToneMapper;
use crate::sampler::SampleKey;

/// Rec. 709 luminance weights: the stopping rule is on luminance, the
/// quantity the eye (and the 8-bit image) is most sensitive to.
const LUMA: [f64; 3] = [0.2126, 0.7152, 0.0722];

/// The mean of K pass means and the estimated variance of that mean (mean
/// over channels of Σ(mₖ − m̄)² / (K(K − 1)); 0 with one pass).
pub(crate) fn mean_and_variance(means: &[Vec3]) -> (Vec3, f64) {
    let k = means.len() as u32;
    let mut sum = Vec3::ZERO;
    for m in means {
        sum += *m;
    }
    let value = sum / k as f32;
    let variance = if k >= 2 {
        let ss: f64 = means
            .iter()
            .map(|m| f64::from((*m - value).length_squared()) / 3.0)
            .sum();
        ss / f64::from(k * (k - 1))
    } else {
        0.0
    };
    (value, variance)
}

/// Probe pixels: the frame's error estimate under Sobol positions.
///
/// A probe pixel renders, besides its value v (K passes of its own
/// sequence, stopped as any pixel's are), a second estimate w of K passes
/// from a sequence scrambled independently, with independent random
/// streams ([`SampleKey::probe`]). The two are independent and estimate the
/// same thing, so E[(v − w)²] = 2 var v: (v − w)²/2, mean over channels,
/// is an unbiased estimate of the variance of the pixel's value, whatever
/// the sequence does across passes. w is never written to the image.
///
/// A pixel is a probe by a draw from its own key, one in `every`, so the
/// frame's variance sum takes each probe's estimate times `every` and 0
/// from the others (Horvitz and Thompson 1952): unbiased for the sum over
/// all pixels, and like every pixel's decision, independent of tiling.
/// One in 16 costs about 6% more rays. A frame with fewer than 16 × 4096
/// pixels probes more of them (every pixel below 4096), so that small
/// frames and tiles' tests still get thousands of probes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Probes {
    /// One pixel in this many is a probe.
    pub every: u32,
}

/// At most one pixel in this many is a probe.
const PROBE_EVERY: u64 = 16;
/// A frame gets at least this many probes where it has the pixels.
const MIN_PROBES: u64 = 4096;

impl Probes {
    /// The probes of a `width` × `height` frame.
    pub fn new(width: u32, height: u32) -> Self {
        let pixels = u64::from(width) * u64::from(height);
        Self {
            every: (pixels / MIN_PROBES).clamp(1, PROBE_EVERY) as u32,
        }
    }

    /// Whether the pixel of `key` is a probe.
    pub fn takes(&self, key: SampleKey) -> bool {
        key.probe()
            .rng()
            .next_u64()
            .is_multiple_of(u64::from(self.every))
    }

    /// A probe's term of the frame's variance sum, from its value and its
    /// second, independent estimate.
    pub fn variance(&self, value: Vec3, second: Vec3) -> f64 {
        f64::from((value - second).length_squared()) / 3.0 / 2.0 * f64::from(self.every)
    }
}

/// Adaptive sampling to an error target (`render.targetError`).
///
/// A pixel has taken enough passes when the standard error of its mean
/// luminance Y is at most `max(target × Ȳ, floor)`. The standard error is
/// the larger of two estimates: from its pass means (as above; unbiased,
/// but with only K − 1 degrees of freedom it often reads low after two or
/// three passes), and from its individual samples as if they were
/// independent (σ²/n: stratified samples make the true error smaller, so
/// this one can only overstate it, and with n − 1 degrees of freedom it
/// rarely reads low). The second catches the edge whose passes agree by
/// luck, the pixels where most of a frame's error lives.
///
/// The absolute `floor` lets dark pixels stop: it is half the linear
/// radiance that the scene's tone mapper (with its exposure) turns into
/// the first 8-bit level above black, so noise there is below half an
/// output level where a relative target would never be met.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Adaptive {
    /// Relative standard error of the pixel's luminance.
    pub target: f64,
    /// Absolute standard error (linear luminance) that is always enough.
    pub floor: f64,
    pub min_passes: u32,
    pub max_passes: u32,
}

impl Adaptive {
    pub fn new(target: f64, min_passes: u32, max_passes: u32, tone: &ToneMapper) -> Self {
        Self {
            target,
            floor: 0.5 * first_level(tone),
            min_passes,
            max_passes,
        }
    }

    /// Whether a pixel with these pass means and samples may stop.
    pub fn met(&self, means: &[Vec3], samples: &SampleMoments) -> bool {
        let k = means.len();
        if k < 2 {
            return false;
        }
        let mean = means.iter().map(|m| luminance(*m)).sum::<f64>() / k as f64;
        let ss: f64 = means
            .iter()
            .map(|m| (luminance(*m) - mean) * (luminance(*m) - mean))
            .sum();
        let variance = (ss / (k * (k - 1)) as f64).max(samples.variance_of_mean());
        let allowed = (self.target * mean).max(self.floor);
        variance <= allowed * allowed
    }
}

/// The luminance moments of a pixel's individual samples.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct SampleMoments {
    count: u32,
    sum: f64,
    squares: f64,
}

impl SampleMoments {
    /// Adds one sample's radiance.
    pub fn add(&mut self, radiance: Vec3) {
        let y = luminance(radiance);
        self.count += 1;
        self.sum += y;
        self.squares += y * y;
    }

    /// The variance of the samples' mean were they independent: σ²/n with
    /// the unbiased σ² (0 below two samples).
    pub fn variance_of_mean(&self) -> f64 {
        if self.count < 2 {
            return 0.0;
        }
        let n = f64::from(self.count);
        let mean = self.sum / n;
        ((self.squares - n * mean * mean) / (n - 1.0)).max(0.0) / n
    }
}

fn luminance(c: Vec3) -> f64 {
    LUMA[0] * f64::from(c.x) + LUMA[1] * f64::from(c.y) + LUMA[2] * f64::from(c.z)
}

/// The smallest grey radiance the tone mapper writes as 8-bit level 1 or
/// more (bisection; the curve is monotonic).
fn first_level(tone: &ToneMapper) -> f64 {
    let (mut lo, mut hi) = (0.0f32, 1.0f32);
    while tone.map(Vec3::splat(hi))[0] == 0 && hi < 1e6 {
        hi *= 2.0;
    }
    for _ in 0..40 {
        let mid = 0.5 * (lo + hi);
        if tone.map(Vec3::splat(mid))[0] == 0 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    f64::from(hi)
}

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
    /// Passes a pixel may take (with adaptive sampling the most; the mean
    /// taken is in the ray statistics). Below two there is no estimate.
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
    fn probes_are_one_pixel_in_sixteen_and_more_in_small_frames() {
        assert_eq!(Probes::new(1024, 1024).every, 16);
        assert_eq!(Probes::new(256, 256).every, 16);
        assert_eq!(Probes::new(128, 128).every, 4);
        assert_eq!(Probes::new(64, 36).every, 1);
        let p = Probes::new(1024, 1024);
        let taken = (0..256u32)
            .flat_map(|y| (0..256u32).map(move |x| SampleKey::pixel(7, 17.0, x, y)))
            .filter(|k| p.takes(*k))
            .count();
        // 65,536 draws at 1/16: 4096 ± 3σ (σ = 62).
        assert!((3900..=4290).contains(&taken), "{taken} probes");
        assert!((0..100).all(|x| Probes::new(64, 36).takes(SampleKey::pixel(1, 0.0, x, 0))));
    }

    #[test]
    fn a_probes_variance_is_half_the_squared_gap_times_its_weight() {
        let p = Probes { every: 16 };
        let v = p.variance(Vec3::new(1.0, 2.0, 3.0), Vec3::new(1.0, 2.0, 1.0));
        assert!((v - 4.0 / 3.0 / 2.0 * 16.0).abs() < 1e-12, "{v}");
        assert_eq!(p.variance(Vec3::ONE, Vec3::ONE), 0.0);
    }

    #[test]
    fn mean_and_variance_of_passes() {
        let (m, v) = mean_and_variance(&[Vec3::splat(1.0), Vec3::splat(3.0)]);
        assert_eq!(m, Vec3::splat(2.0));
        assert!((v - 1.0).abs() < 1e-12, "(1 + 1) / (2 × 1) = 1, got {v}");
        assert_eq!(mean_and_variance(&[Vec3::ONE]), (Vec3::ONE, 0.0));
    }

    #[test]
    fn adaptive_stops_on_relative_error_or_the_floor() {
        let tone = ToneMapper::new(&Default::default(), 1.0);
        let a = Adaptive::new(0.05, 2, 8, &tone);
        // The floor: below one 8-bit level near black, above zero.
        assert!(a.floor > 0.0 && tone.map(Vec3::splat(a.floor as f32)) == [0, 0, 0]);
        let noisy = [Vec3::splat(1.0), Vec3::splat(1.4)];
        let calm = [Vec3::splat(1.0), Vec3::splat(1.02)];
        assert!(
            !a.met(&noisy, &SampleMoments::default()),
            "SE 0.2 on a mean of 1.2"
        );
        assert!(
            a.met(&calm, &SampleMoments::default()),
            "SE 0.01 on a mean of 1.01"
        );
        assert!(
            !a.met(&calm[..1], &SampleMoments::default()),
            "one pass has no estimate"
        );
        // Dark and relatively noisy, but within the absolute floor.
        let f = a.floor as f32;
        assert!(a.met(
            &[Vec3::splat(0.1 * f), Vec3::splat(1.5 * f)],
            &SampleMoments::default()
        ));
        assert!(!a.met(
            &[Vec3::splat(0.0), Vec3::splat(4.0 * f)],
            &SampleMoments::default()
        ));
    }

    #[test]
    fn an_edge_whose_passes_agree_keeps_sampling() {
        // Two passes of four samples over an edge between radiance 0 and
        // 4, each pass with two samples on either side: the pass means
        // agree exactly, so their estimate is zero, but the samples' own
        // spread says a pass of four cannot resolve the edge.
        let tone = ToneMapper::new(&Default::default(), 1.0);
        let a = Adaptive::new(0.05, 2, 8, &tone);
        let passes = [Vec3::splat(2.0), Vec3::splat(2.0)];
        let mut edge = SampleMoments::default();
        for v in [0.0, 4.0, 0.0, 4.0, 4.0, 0.0, 4.0, 0.0] {
            edge.add(Vec3::splat(v));
        }
        let y = luminance(Vec3::splat(4.0));
        // σ² = 8/7 · (y/2)²; its mean's variance is that over 8.
        let expected = 8.0 / 7.0 * (y / 2.0) * (y / 2.0) / 8.0;
        assert!((edge.variance_of_mean() - expected).abs() < 1e-9 * expected);
        assert!(!a.met(&passes, &edge), "an unresolved edge");
        let mut flat = SampleMoments::default();
        for _ in 0..8 {
            flat.add(Vec3::splat(2.0));
        }
        assert!(a.met(&passes, &flat), "a flat pixel");
        assert_eq!(SampleMoments::default().variance_of_mean(), 0.0);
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
