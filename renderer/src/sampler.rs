//! Reproducible random numbers, keyed by what a ray *is*, not when or
//! where it was computed.
//!
//! A [`SampleKey`] is a 64-bit hash of (render seed, frame time, pixel x,
//! y), extended by the sample index and then by the ray's place in the ray
//! tree (bounce and branch). Its [`Rng`] is a SplitMix64 stream. Nothing
//! depends on tile bounds, thread count or evaluation order, so any split of
//! a frame into tiles gives byte-identical pixels: the farm relies on this.

pub mod sobol;

/// SplitMix64's output function (Steele, Lea & Flood 2014): a bijective
/// 64-bit mixer with good avalanche.
#[inline]
const fn mix(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

const GOLDEN: u64 = 0x9e37_79b9_7f4a_7c15;

/// Identifies one random stream: a pixel, a sample within it, a ray in the
/// sample's ray tree.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct SampleKey(u64);

impl SampleKey {
    /// The key of pixel (x, y) of the frame at `time` under `seed`.
    pub fn pixel(seed: u64, time: f64, x: u32, y: u32) -> Self {
        let h = mix(seed.wrapping_add(GOLDEN));
        let h = mix(h ^ time.to_bits());
        Self(mix(h ^ ((u64::from(x) << 32) | u64::from(y))))
    }

    /// The key of sample `index` of this pixel.
    pub fn sample(self, index: u32) -> Self {
        Self(mix(
            self.0 ^ mix(u64::from(index).wrapping_add(1).wrapping_mul(GOLDEN))
        ))
    }

    /// The key of a ray one bounce further down the tree, along `branch`
    /// (e.g. 0 reflected, 1 refracted).
    pub fn child(self, branch: u32) -> Self {
        Self(mix(
            self.0.rotate_left(23) ^ u64::from(branch).wrapping_add(0x5851_f42d_4c95_7f2d)
        ))
    }

    /// A pixel key's two seeds for scrambling its sample positions
    /// ([`sobol::position`]).
    pub fn scrambling_seeds(self) -> (u32, u32) {
        let h = mix(self.0 ^ 0x2545_f491_4f6c_dd1d);
        (h as u32, (h >> 32) as u32)
    }

    /// The key of the pixel's probe: a second, independent estimate of it
    /// that only its error estimate reads (`crate::estimate::Probes`).
    pub fn probe(self) -> Self {
        Self(mix(self.0 ^ 0x6a09_e667_f3bc_c909))
    }

    /// The stream of uniform numbers for this key.
    pub fn rng(self) -> Rng {
        Rng(self.0)
    }
}

/// SplitMix64: tiny, fast, and good enough for jitter and sampling.
#[derive(Debug, Clone)]
pub struct Rng(u64);

impl Rng {
    #[inline]
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(GOLDEN);
        mix(self.0)
    }

    /// Uniform in [0, 1), with 24 random bits (every f32 step of [0, 1)).
    #[inline]
    pub fn next_f32(&mut self) -> f32 {
        (self.next_u64() >> 40) as f32 * (1.0 / (1u64 << 24) as f32)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_separate_every_input() {
        let base = SampleKey::pixel(0, 12.0, 3, 4);
        assert_eq!(base, SampleKey::pixel(0, 12.0, 3, 4));
        assert_ne!(base, SampleKey::pixel(1, 12.0, 3, 4));
        assert_ne!(base, SampleKey::pixel(0, 12.5, 3, 4));
        assert_ne!(base, SampleKey::pixel(0, 12.0, 4, 3));
        assert_ne!(base.sample(0), base.sample(1));
        assert_ne!(base.child(0), base.child(1));
        assert_ne!(base.child(0).child(1), base.child(1).child(0));
    }

    #[test]
    fn uniform_in_unit_interval() {
        let mut rng = SampleKey::pixel(7, 0.0, 0, 0).rng();
        let n = 100_000;
        let mut bins = [0u32; 10];
        for _ in 0..n {
            let u = rng.next_f32();
            assert!((0.0..1.0).contains(&u));
            bins[(u * 10.0) as usize] += 1;
        }
        // Chi-square with 9 degrees of freedom; 27.9 is the 0.1% critical value.
        let expect = n as f64 / 10.0;
        let chi2: f64 = bins
            .iter()
            .map(|&b| (f64::from(b) - expect).powi(2) / expect)
            .sum();
        assert!(chi2 < 27.9, "chi2 = {chi2}");
    }

    #[test]
    fn neighbouring_pixels_are_uncorrelated() {
        // First draws of adjacent pixels: correlation near zero.
        let n = 20_000;
        let (mut sxy, mut sx, mut sy, mut sxx, mut syy) = (0.0, 0.0, 0.0, 0.0, 0.0);
        for i in 0..n {
            let a = f64::from(SampleKey::pixel(0, 0.0, i, 0).rng().next_f32());
            let b = f64::from(SampleKey::pixel(0, 0.0, i + 1, 0).rng().next_f32());
            sxy += a * b;
            sx += a;
            sy += b;
            sxx += a * a;
            syy += b * b;
        }
        let n = f64::from(n);
        let cov = sxy / n - sx / n * sy / n;
        let corr = cov / ((sxx / n - (sx / n).powi(2)) * (syy / n - (sy / n).powi(2))).sqrt();
        assert!(corr.abs() < 0.03, "corr = {corr}");
    }
}
