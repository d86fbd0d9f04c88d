//! Phase functions: how scattered light is spread over directions. Each
//! integrates to 1 over the sphere. μ is the cosine between the view
//! direction and the direction toward the sun, so Mie peaks toward the sun.

use std::f64::consts::PI;

/// Rayleigh: 3/(16π)(1 + μ²).
#[inline]
pub fn rayleigh(mu: f64) -> f64 {
    3.0 / (16.0 * PI) * (1.0 + mu * mu)
}

/// Cornette–Shanks (the Mie phase of Nishita 1993 and Scratchapixel):
/// 3/(8π)·(1 − g²)(1 + μ²) / ((2 + g²)(1 + g² − 2gμ)^{3/2}).
///
/// The denominator is formed as (1 − g)² + 4g·sin²(θ/2), with
/// sin²(θ/2) = (1 − μ)/2, which stays accurate as g → 1 near μ = 1 where
/// 1 + g² − 2gμ cancels.
#[inline]
pub fn cornette_shanks(mu: f64, g: f64) -> f64 {
    let sin2_half = ((1.0 - mu) * 0.5).max(0.0);
    let denom = (1.0 - g) * (1.0 - g) + 4.0 * g * sin2_half;
    let g2 = g * g;
    3.0 / (8.0 * PI) * (1.0 - g2) * (1.0 + mu * mu) / ((2.0 + g2) * denom * denom.sqrt())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// ∫ f(μ) dω = 2π ∫₋₁¹ f(μ) dμ, by composite Simpson.
    fn sphere_integral(f: impl Fn(f64) -> f64, n: usize) -> f64 {
        let h = 2.0 / n as f64;
        let mut sum = f(-1.0) + f(1.0);
        for i in 1..n {
            let mu = -1.0 + i as f64 * h;
            sum += if i % 2 == 1 { 4.0 } else { 2.0 } * f(mu);
        }
        2.0 * PI * sum * h / 3.0
    }

    #[test]
    fn phase_functions_integrate_to_one() {
        assert!((sphere_integral(rayleigh, 1000) - 1.0).abs() < 1e-9);
        for g in [0.0, 0.5, 0.76, 0.9] {
            let i = sphere_integral(|mu| cornette_shanks(mu, g), 200_000);
            assert!((i - 1.0).abs() < 1e-3, "g = {g}: {i}");
        }
    }

    #[test]
    fn extreme_anisotropy_stays_finite_and_accurate() {
        for g in [0.999, 0.9999] {
            let forward = cornette_shanks(1.0, g);
            assert!(forward.is_finite() && forward > 0.0);
            // At μ = 1: 3/(8π)·(1−g²)·2 / ((2+g²)(1−g)³).
            let exact =
                3.0 / (8.0 * PI) * (1.0 - g * g) * 2.0 / ((2.0 + g * g) * (1.0 - g).powi(3));
            assert!((forward / exact - 1.0).abs() < 1e-9, "g = {g}");
        }
        assert!(cornette_shanks(-1.0, 0.999).is_finite());
        assert!(cornette_shanks(1.0, 0.0) == cornette_shanks(-1.0, 0.0));
    }
}
