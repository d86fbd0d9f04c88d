//! Sky light on surfaces (`"ambientLight": "sky"`, issue 19): the frame's
//! sky irradiance as a function of the surface normal, from spherical
//! harmonics (Ramamoorthi and Hanrahan 2001).
//!
//! The radiance arriving at the eye from every direction, sky above and
//! the planet's ground below (without the sun's disc, whose light is the
//! sun's direct term), is projected once per frame onto the real SH
//! functions Y_lm of bands 0, 1, 2 and 4. The irradiance of a surface of
//! normal n is then E(n) = Σ Â_l·L_lm·Y_lm(n), with Â₀ = π, Â₁ = 2π/3,
//! Â₂ = π/4, Â₃ = 0 and Â₄ = −π/24: a polynomial in n, 18 multiply-adds
//! per shading point. Ramamoorthi and Hanrahan stop at band 2, which
//! keeps natural environments' irradiance within a few percent. Here the
//! sunlit ground below the horizon is up to 5× brighter than the sky, a
//! step that bands 0-2 ring on: upward surfaces came out 7% too bright at
//! 17:30. Band 4 brings that to 2.7%, and sideways surfaces to 1.3%
//! (`renderer/tests/sky_light.rs`, ACCURACY.md). A uniform sky is exact.
//!
//! A surface gets kd·E(n)/π, on the scale of the sun's Phong term
//! (dusk's ÷π convention, `sunlight`): a uniform sky of radiance L lights
//! a white surface exactly as `"ambientLight": [L, L, L]` does.
//!
//! Occlusion is not handled: like the seed's constant ambient, sky light
//! reaches every surface whatever stands above it, so a street between
//! towers gets the open sky's. Ambient occlusion would cost rays at every
//! hit; it is left out (scenes/README.md).

use std::f64::consts::PI;
use std::ops::{Add, Mul, Sub};

use glam::{DVec3, Vec3};

use super::grid;

/// Elevation rows per hemisphere (squared spacing, dense at the horizon,
/// where the sky is brightest and changes fastest) and azimuths of the
/// projection's quadrature: 4,096 directions a frame.
const ROWS: usize = 32;
const AZIMUTHS: usize = 64;

/// The frame's sky irradiance, ready to evaluate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SkyIrradiance {
    /// Â_l·L_lm/π per basis function, in the order of [`basis`].
    coefficients: [Vec3; FUNCTIONS],
}

/// Basis functions used: bands 0, 1, 2 and 4. Band 3 is left out because
/// the clamped cosine's Â₃ is 0, so it adds nothing to irradiance.
const FUNCTIONS: usize = 18;

/// The arithmetic [`basis`] runs in: f64 for the projection, f32 at every
/// shading point.
trait Real: Copy + Add<Output = Self> + Sub<Output = Self> + Mul<Output = Self> {
    fn of(c: f64) -> Self;
}

impl Real for f64 {
    #[inline]
    fn of(c: f64) -> f64 {
        c
    }
}

impl Real for f32 {
    #[inline]
    fn of(c: f64) -> f32 {
        c as f32
    }
}

/// The real, orthonormal SH functions of bands 0, 1, 2 and 4 at the unit
/// vector (x, y, z). Any labelling of the axes gives an orthonormal basis.
#[inline]
fn basis<T: Real>(x: T, y: T, z: T) -> [T; FUNCTIONS] {
    let c = T::of;
    let (x2, y2, z2) = (x * x, y * y, z * z);
    [
        c(0.282_094_791_773_878_1),
        c(0.488_602_511_902_919_9) * y,
        c(0.488_602_511_902_919_9) * z,
        c(0.488_602_511_902_919_9) * x,
        c(1.092_548_430_592_079_2) * x * y,
        c(1.092_548_430_592_079_2) * y * z,
        c(0.315_391_565_252_52) * (c(3.0) * z2 - c(1.0)),
        c(1.092_548_430_592_079_2) * x * z,
        c(0.546_274_215_296_039_6) * (x2 - y2),
        c(2.5033429417967) * x * y * (x2 - y2),
        c(1.77013076977993) * (c(3.0) * x2 - y2) * y * z,
        c(0.94617469575756) * x * y * (c(7.0) * z2 - c(1.0)),
        c(0.669046543557289) * y * z * (c(7.0) * z2 - c(3.0)),
        c(0.105785546915204) * (c(35.0) * z2 * z2 - c(30.0) * z2 + c(3.0)),
        c(0.669046543557289) * x * z * (c(7.0) * z2 - c(3.0)),
        c(0.47308734787878) * (x2 - y2) * (c(7.0) * z2 - c(1.0)),
        c(1.77013076977993) * (x2 - c(3.0) * y2) * x * z,
        c(0.625835735449176) * (x2 * (x2 - c(3.0) * y2) - y2 * (c(3.0) * x2 - y2)),
    ]
}

/// Â_l / π for each basis function's band l (the convolution with the
/// clamped cosine, with the ÷π of the surface's reflectance): 1, 2/3, 1/4
/// and −1/24.
const BAND_WEIGHTS: [f64; FUNCTIONS] = [
    1.0,
    2.0 / 3.0,
    2.0 / 3.0,
    2.0 / 3.0,
    0.25,
    0.25,
    0.25,
    0.25,
    0.25,
    -1.0 / 24.0,
    -1.0 / 24.0,
    -1.0 / 24.0,
    -1.0 / 24.0,
    -1.0 / 24.0,
    -1.0 / 24.0,
    -1.0 / 24.0,
    -1.0 / 24.0,
    -1.0 / 24.0,
];

impl SkyIrradiance {
    /// Projects `radiance` (arriving from unit direction d) onto the
    /// basis: the midpoint rule on the cells of the squared-elevation grid
    /// ([`super::grid`]) over both hemispheres, each cell weighted by its
    /// exact solid angle. The sum runs in a fixed order,
    /// so the result depends on nothing but `radiance`.
    pub fn project(radiance: impl Fn(DVec3) -> DVec3) -> Self {
        let mut sums = [DVec3::ZERO; FUNCTIONS];
        for row in grid::rows(ROWS) {
            let e = row.middle;
            let (d_phi, azimuths) = grid::azimuths(AZIMUTHS, 2.0 * PI);
            let solid_angle = row.solid_angle() * d_phi;
            for sign in [1.0, -1.0] {
                for phi in azimuths.clone() {
                    let d = DVec3::new(
                        libm::sin(phi) * libm::cos(e),
                        sign * libm::sin(e),
                        -libm::cos(phi) * libm::cos(e),
                    );
                    let l = radiance(d) * solid_angle;
                    for (sum, y) in sums.iter_mut().zip(basis(d.x, d.y, d.z)) {
                        *sum += l * y;
                    }
                }
            }
        }
        let mut coefficients = [Vec3::ZERO; FUNCTIONS];
        for ((c, sum), w) in coefficients.iter_mut().zip(sums).zip(BAND_WEIGHTS) {
            *c = (sum * w).as_vec3();
        }
        Self { coefficients }
    }

    /// E(n)/π for unit normal `n`: the light a surface of kd 1 reflects,
    /// never negative (a truncated series can ring below 0 facing away
    /// from a bright horizon) and never NaN.
    #[inline]
    pub fn ambient(&self, n: Vec3) -> Vec3 {
        let y = basis(n.x, n.y, n.z);
        let mut e = Vec3::ZERO;
        for (c, y) in self.coefficients.iter().zip(y) {
            e += *c * y;
        }
        Vec3::select(e.is_finite_mask(), e.max(Vec3::ZERO), Vec3::ZERO)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_basis_is_orthonormal_under_the_quadrature() {
        for k in 0..FUNCTIONS {
            let sky = SkyIrradiance::project(|d| DVec3::splat(basis(d.x, d.y, d.z)[k]));
            for (j, (c, w)) in sky.coefficients.iter().zip(BAND_WEIGHTS).enumerate() {
                let inner = f64::from(c.x) / w;
                let want = if j == k { 1.0 } else { 0.0 };
                assert!((inner - want).abs() < 2e-3, "<Y{k}, Y{j}> = {inner}");
            }
        }
    }

    #[test]
    fn a_uniform_sky_gives_the_uniform_ambient_in_every_direction() {
        let l = DVec3::new(0.3, 0.5, 0.9);
        let sky = SkyIrradiance::project(|_| l);
        for n in [
            Vec3::Y,
            -Vec3::Y,
            Vec3::X,
            Vec3::new(0.3, -0.5, 0.8).normalize(),
        ] {
            let e = sky.ambient(n);
            for c in 0..3 {
                let rel = (f64::from(e[c]) - l[c]).abs() / l[c];
                assert!(rel < 1e-3, "{n}: {e} against {l}");
            }
        }
    }

    #[test]
    fn a_bright_upper_half_lights_up_facing_surfaces_most() {
        // Radiance 1 above the horizon, 0 below: E(up) = π, E(side) = π/2,
        // E(down) = 0; the truncated series gets them within its error.
        let sky = SkyIrradiance::project(|d| DVec3::splat(f64::from(d.y > 0.0)));
        let (up, side, down) = (
            sky.ambient(Vec3::Y).x,
            sky.ambient(Vec3::X).x,
            sky.ambient(-Vec3::Y).x,
        );
        assert!((up - 1.0).abs() < 0.07, "{up}");
        assert!((side - 0.5).abs() < 0.01, "{side}");
        assert!(down < 0.07, "{down}");
    }

    #[test]
    fn a_point_of_light_follows_the_cosine_law_smoothed() {
        // A narrow bright patch toward +x: E(n) is about its power times
        // max(n·x, 0), which the series smooths but keeps ordered.
        let sky = SkyIrradiance::project(|d| DVec3::splat(if d.x > 0.99 { 1.0 } else { 0.0 }));
        let e = |n: Vec3| sky.ambient(n.normalize()).x;
        assert!(e(Vec3::X) > e(Vec3::new(1.0, 1.0, 0.0)));
        assert!(e(Vec3::new(1.0, 1.0, 0.0)) > e(Vec3::Y));
        assert!(e(Vec3::Y) > e(-Vec3::X) && e(-Vec3::X) >= 0.0);
    }

    #[test]
    fn nonsense_never_reaches_a_pixel() {
        let sky = SkyIrradiance::project(|_| DVec3::splat(f64::NAN));
        assert_eq!(sky.ambient(Vec3::Y), Vec3::ZERO);
        let sky = SkyIrradiance::project(|d| DVec3::splat(-d.y));
        assert!(sky.ambient(Vec3::Y).min_element() >= 0.0);
    }
}
