//! Optical depth from a point to the top of the atmosphere, exactly (by
//! quadrature) and through a precomputed table.
//!
//! The table follows Bruneton (2017): it is indexed by x_r = ρ/H (ρ the
//! distance to the horizon, H its value at the top) and by
//! x_μ = (d − d_min)/(d_max − d_min) (d the distance to the top along the
//! ray), which packs resolution near the ground and near the horizon where
//! optical depth changes fastest. It stores optical depth per unit density
//! rather than transmittance, so interpolation is linear in the exponent
//! and the table does not depend on the scattering coefficients: it is
//! built once per process (about 0.1 s) and shared by every scene.

use std::sync::OnceLock;

use super::atmosphere::{OpticalDepth, PLANET_RADIUS, TOP_RADIUS, density};
use super::fast;

const NR: usize = 64;
const NMU: usize = 256;

/// Intervals per half-path of the exact quadrature (Simpson, on a
/// quadratically graded grid); the tests show 1e-7 relative accuracy.
const QUADRATURE_STEPS: usize = 128;

/// Optical depth from radius `r` along a ray with cosine `mu` to the
/// vertical, up to the top of the atmosphere. The ray must not meet the
/// ground (callers test the earth's shadow first).
pub fn optical_depth_to_top(r: f64, mu: f64) -> OpticalDepth {
    optical_depth_to_top_with(r, mu, QUADRATURE_STEPS)
}

pub fn optical_depth_to_top_with(r: f64, mu: f64, steps: usize) -> OpticalDepth {
    let r = r.max(PLANET_RADIUS);
    let disc = r * r * (mu * mu - 1.0) + TOP_RADIUS * TOP_RADIUS;
    let length = (-r * mu + disc.max(0.0).sqrt()).max(0.0);
    // The air is densest where the ray comes closest to the centre; grade
    // the grid toward that point on both sides of it.
    let closest = (-r * mu).clamp(0.0, length);
    let at = |t: f64| density((r * r + t * t + 2.0 * r * mu * t).max(0.0).sqrt() - PLANET_RADIUS);
    let mut depth = OpticalDepth::default();
    for (from, to) in [(closest, 0.0), (closest, length)] {
        let span = to - from;
        if span == 0.0 {
            continue;
        }
        // t = from + span·u², dt = 2·span·u du, Simpson over u in [0, 1].
        let f = |u: f64| at(from + span * u * u) * (2.0 * span.abs() * u);
        let n = steps;
        let h = 1.0 / n as f64;
        let mut sum = f(0.0) + f(1.0);
        for i in 1..n {
            sum = sum + f(i as f64 * h) * if i % 2 == 1 { 4.0 } else { 2.0 };
        }
        depth = depth + sum * (h / 3.0);
    }
    depth
}

/// The precomputed table.
#[derive(Debug)]
pub struct TransmittanceTable {
    depth: Vec<OpticalDepth>,
}

impl TransmittanceTable {
    /// The shared table, built on first use.
    pub fn shared() -> &'static TransmittanceTable {
        static TABLE: OnceLock<TransmittanceTable> = OnceLock::new();
        TABLE.get_or_init(Self::build)
    }

    fn build() -> Self {
        let mut depth = Vec::with_capacity(NR * NMU);
        for j in 0..NR {
            for i in 0..NMU {
                let x_r = j as f64 / (NR - 1) as f64;
                let x_mu = i as f64 / (NMU - 1) as f64;
                let (r, mu) = Self::unmap(x_r, x_mu);
                depth.push(optical_depth_to_top(r, mu));
            }
        }
        Self { depth }
    }

    fn h_top() -> f64 {
        (TOP_RADIUS * TOP_RADIUS - PLANET_RADIUS * PLANET_RADIUS).sqrt()
    }

    /// (r, μ) of texture coordinates in [0, 1]².
    fn unmap(x_r: f64, x_mu: f64) -> (f64, f64) {
        let h = Self::h_top();
        let rho = h * x_r;
        let r = (rho * rho + PLANET_RADIUS * PLANET_RADIUS).sqrt();
        let d_min = TOP_RADIUS - r;
        let d_max = rho + h;
        let d = d_min + x_mu * (d_max - d_min);
        let mu = if d == 0.0 {
            1.0
        } else {
            ((h * h - rho * rho - d * d) / (2.0 * r * d)).clamp(-1.0, 1.0)
        };
        (r, mu)
    }

    /// Optical depth from radius `r` toward cosine `mu` to the top, by
    /// bilinear interpolation. Rays that would meet the ground are clamped
    /// to the horizon: test the earth's shadow first.
    pub fn lookup(&self, r: f64, mu: f64) -> OpticalDepth {
        let h = Self::h_top();
        let r = r.clamp(PLANET_RADIUS, TOP_RADIUS);
        let rho = (r * r - PLANET_RADIUS * PLANET_RADIUS).max(0.0).sqrt();
        let disc = r * r * (mu * mu - 1.0) + TOP_RADIUS * TOP_RADIUS;
        let d = (-r * mu + disc.max(0.0).sqrt()).max(0.0);
        let d_min = TOP_RADIUS - r;
        let d_max = rho + h;
        let x_mu = if d_max > d_min {
            (d - d_min) / (d_max - d_min)
        } else {
            0.0
        };
        let x_r = rho / h;
        let fx = x_mu.clamp(0.0, 1.0) * (NMU - 1) as f64;
        let fy = x_r.clamp(0.0, 1.0) * (NR - 1) as f64;
        let (i0, j0) = (fast::floor(fx) as usize, fast::floor(fy) as usize);
        let (i1, j1) = ((i0 + 1).min(NMU - 1), (j0 + 1).min(NR - 1));
        let (wx, wy) = (fx - i0 as f64, fy - j0 as f64);
        let at = |i: usize, j: usize| self.depth[j * NMU + i];
        let top = at(i0, j0) * (1.0 - wx) + at(i1, j0) * wx;
        let bottom = at(i0, j1) * (1.0 - wx) + at(i1, j1) * wx;
        top * (1.0 - wy) + bottom * wy
    }
}

#[cfg(test)]
// Tests compute expected values with std's functions; pixels never do.
#[allow(clippy::disallowed_methods)]
mod tests {
    use super::super::atmosphere::{MIE_SCALE_HEIGHT, RAYLEIGH_SCALE_HEIGHT};
    use super::*;

    #[test]
    fn vertical_optical_depth_is_closed_form() {
        // Straight up from altitude h: H(e^(−h/H) − e^(−h_top/H)).
        let top = TOP_RADIUS - PLANET_RADIUS;
        for h in [0.0, 1.0, 1000.0, 10_000.0, 50_000.0] {
            let d = optical_depth_to_top(PLANET_RADIUS + h, 1.0);
            for (got, scale) in [
                (d.rayleigh, RAYLEIGH_SCALE_HEIGHT),
                (d.mie, MIE_SCALE_HEIGHT),
            ] {
                let exact = scale * ((-h / scale).exp() - (-top / scale).exp());
                assert!(
                    (got - exact).abs() <= 1e-6 * exact + 1e-9,
                    "h {h}: {got} vs {exact}"
                );
            }
        }
    }

    #[test]
    fn quadrature_is_converged_at_grazing_angles() {
        for (h, mu) in [(0.0, 0.0), (1.0, 0.01), (100.0, -0.005), (5000.0, 0.2)] {
            let r = PLANET_RADIUS + h;
            let a = optical_depth_to_top(r, mu);
            let b = optical_depth_to_top_with(r, mu, 4096);
            assert!((a.rayleigh / b.rayleigh - 1.0).abs() < 1e-6, "{h} {mu}");
            assert!((a.mie / b.mie - 1.0).abs() < 1e-6, "{h} {mu}");
        }
    }

    #[test]
    fn table_matches_quadrature() {
        let t = TransmittanceTable::shared();
        let mut worst: f64 = 0.0;
        for h in [0.0, 3.0, 300.0, 3000.0, 30_000.0] {
            for k in 0..50 {
                let mu = -0.02 + 1.02 * f64::from(k) / 49.0;
                let r = PLANET_RADIUS + h;
                // Only rays that clear the ground.
                let horizon = -((r * r - PLANET_RADIUS * PLANET_RADIUS).sqrt() / r);
                if mu < horizon + 1e-4 {
                    continue;
                }
                let exact = optical_depth_to_top(r, mu);
                let got = t.lookup(r, mu);
                // Compare transmittance error in blue, the stiffest channel.
                let beta = 33.1e-6;
                let err = (beta * (got.rayleigh - exact.rayleigh)).abs();
                worst = worst.max(err);
            }
        }
        // An optical-depth error of 0.01 is a 1% transmittance error.
        assert!(worst < 0.01, "worst optical depth error {worst}");
    }
}
