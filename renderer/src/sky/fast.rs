//! Elementary functions for the sky's per-ray lookups, inline: e^x in f32,
//! and acos, asin, atan2 and floor accurate enough to place a lookup in a
//! table.
//!
//! Every ray that leaves the scene, and every fog path, looks the sky up
//! in a table: millions a frame. `libm`'s `expf`, `acos`, `asin` and
//! `atan2` are out-of-line calls with argument reduction behind them, and
//! they were 5–7% of the cityscape's frame time. These are plain IEEE arithmetic (no
//! fused multiply-add, no table), so they give the same bits on every
//! machine, as `libm` does.
//!
//! [`exp`]: Cody and Waite's reduction, x = n·ln 2 + r with |r| ≤ ln 2 / 2
//! and ln 2 split in two so that n·ln 2 is exact, then e^r by its Taylor
//! series to r⁷ (truncation below 6e-9 relative) and 2ⁿ from the exponent
//! bits: within 2 ulp of e^x (tested against f64 below).

use std::f64::consts::{FRAC_PI_2, FRAC_PI_4, PI};

/// Below this e^x would be subnormal; it is held at e^this (1.2e-38),
/// which the table's floor (1e-30) makes no difference to.
const LOWEST: f32 = -87.3;
/// Above this 2ⁿ would overflow the exponent.
const HIGHEST: f32 = 88.0;
/// 1.5 × 2²³: adding and subtracting it rounds an f32 below 2²² to the
/// nearest integer (ties to even) without a call to `roundf`.
const ROUNDER: f32 = 12_582_912.0;
const LOG2_E: f32 = std::f32::consts::LOG2_E;
/// ln 2 in two parts: the first has 9 significant bits, so n × it is
/// exact for |n| ≤ 128.
const LN2_HIGH: f32 = 355.0 / 512.0;
const LN2_LOW: f32 = -2.121_944_4e-4;

/// e^x; NaN for NaN.
#[inline]
pub(super) fn exp(x: f32) -> f32 {
    let x = x.clamp(LOWEST, HIGHEST);
    let n = (x * LOG2_E + ROUNDER) - ROUNDER;
    let r = (x - n * LN2_HIGH) - n * LN2_LOW;
    let p = 1.0
        + r * (1.0
            + r * (0.5
                + r * (1.0 / 6.0
                    + r * (1.0 / 24.0
                        + r * (1.0 / 120.0 + r * (1.0 / 720.0 + r * (1.0 / 5040.0)))))));
    // n is in [−126, 127] here; NaN casts to 0 and stays NaN through p.
    let scale = f32::from_bits(((n as i32 + 127) as u32) << 23);
    p * scale
}

/// acos(c) within 2e-8 radians (Abramowitz and Stegun 4.4.46), without
/// `acos`'s argument reduction, for placing lookups between table nodes
/// (where 2e-8 is nothing); continuous. The polynomial is evaluated in
/// Estrin's scheme, a chain of three steps rather than Horner's eight.
#[inline]
pub(super) fn acos(c: f64) -> f64 {
    const A: [f64; 8] = [
        1.570_796_305_0,
        -0.214_598_801_6,
        0.088_978_987_4,
        -0.050_174_304_6,
        0.030_891_881_0,
        -0.017_088_125_6,
        0.006_670_090_1,
        -0.001_262_491_1,
    ];
    let x = c.abs();
    let (x2, x4) = (x * x, x * x * x * x);
    let low = (A[0] + A[1] * x) + (A[2] + A[3] * x) * x2;
    let high = (A[4] + A[5] * x) + (A[6] + A[7] * x) * x2;
    let poly = low + high * x4;
    let angle = (1.0 - x).max(0.0).sqrt() * poly;
    if c < 0.0 { PI - angle } else { angle }
}

/// asin(s) within 2e-8 radians, as π/2 − [`acos`], with its sign exact
/// (so a direction's side of the horizon is never mistaken).
#[inline]
pub(super) fn asin(s: f64) -> f64 {
    let a = FRAC_PI_2 - acos(s.abs());
    if s < 0.0 { -a } else { a }
}

/// The angle of (x, y), in [−π, π], within 3e-8 radians (Cephes' `atanf`
/// polynomial after reducing to |t| ≤ tan(π/8)), for placing a lookup
/// between table nodes 1.9° apart; continuous but for the ±π seam, which a
/// table that wraps around does not see.
#[inline]
pub(super) fn atan2(y: f64, x: f64) -> f64 {
    let (ax, ay) = (x.abs(), y.abs());
    let (num, den) = if ay > ax { (ax, ay) } else { (ay, ax) };
    if !(den > 0.0) {
        return 0.0;
    }
    let t = num / den;
    let (t, base) = if t > TAN_PI_8 {
        ((t - 1.0) / (t + 1.0), FRAC_PI_4)
    } else {
        (t, 0.0)
    };
    let z = t * t;
    let poly = ((0.080_537_444_953_8 * z - 0.138_776_856_032) * z + 0.199_777_106_478) * z
        - 0.333_329_491_539;
    let mut angle = base + (poly * z * t + t);
    if ay > ax {
        angle = FRAC_PI_2 - angle;
    }
    if x < 0.0 {
        angle = PI - angle;
    }
    if y < 0.0 { -angle } else { angle }
}

/// tan(π/8) = √2 − 1.
const TAN_PI_8: f64 = 0.414_213_562_373_095_1;

/// ⌊x⌋ for a table coordinate (|x| < 2⁶³), inline: a truncating
/// conversion and a correction, where `f64::floor` is an out-of-line call
/// without SSE4.1. NaN gives 0, which every caller then clamps into range
/// as it would NaN.
#[inline]
pub(crate) fn floor(x: f64) -> f64 {
    let t = x as i64 as f64;
    if t > x { t - 1.0 } else { t }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Units in the last place between `a` and the exact `b`.
    fn ulps(a: f32, b: f64) -> f64 {
        let spacing = f64::from(f32::EPSILON) * b.abs().max(f64::from(f32::MIN_POSITIVE));
        (f64::from(a) - b).abs() / spacing
    }

    #[test]
    fn within_two_ulp_over_the_whole_range() {
        let mut worst: f64 = 0.0;
        let steps = 2_000_000;
        for i in 0..=steps {
            let x = LOWEST + (HIGHEST - LOWEST) * i as f32 / steps as f32;
            worst = worst.max(ulps(exp(x), libm::exp(f64::from(x))));
        }
        assert!(worst <= 2.0, "{worst} ulp");
    }

    #[test]
    fn acos_and_asin_within_2e_8_radians_with_their_signs() {
        let mut worst: f64 = 0.0;
        for i in -100_000..=100_000 {
            let c = f64::from(i) / 100_000.0;
            worst = worst.max((acos(c) - libm::acos(c)).abs());
            worst = worst.max((asin(c) - libm::asin(c)).abs());
            assert_eq!(asin(c) < 0.0, c < 0.0, "{c}");
        }
        assert!(worst < 2.5e-8, "{worst}");
        assert!(asin(0.0) >= 0.0 && asin(1e-300) >= 0.0 && asin(-1e-300) <= 0.0);
    }

    #[test]
    fn atan2_within_3e_8_radians_all_around() {
        let mut worst: f64 = 0.0;
        for i in 0..100_000 {
            let a = -PI + 2.0 * PI * (f64::from(i) + 0.5) / 100_000.0;
            for r in [1e-3, 1.0, 7.0] {
                let (y, x) = (r * libm::sin(a), r * libm::cos(a));
                worst = worst.max((atan2(y, x) - libm::atan2(y, x)).abs());
            }
        }
        assert!(worst < 3e-8, "{worst}");
        assert_eq!(atan2(0.0, 0.0), 0.0);
        assert_eq!(atan2(0.0, 1.0), 0.0);
        assert!((atan2(1.0, 0.0) - FRAC_PI_2).abs() < 1e-15);
    }

    #[test]
    fn floor_is_floor_on_table_coordinates() {
        for x in [
            0.0,
            -0.0,
            0.5,
            1.0,
            1.5,
            -0.5,
            -1.0,
            -1.5,
            191.999_999,
            1e15 + 0.5,
            -7.0,
        ] {
            assert_eq!(floor(x), f64::floor(x), "{x}");
        }
        assert_eq!(floor(f64::NAN), 0.0);
    }

    #[test]
    fn exact_where_it_must_be_and_clamped_beyond_the_range() {
        assert_eq!(exp(0.0), 1.0);
        assert!(exp(f32::NAN).is_nan());
        assert_eq!(exp(-1e30), exp(LOWEST));
        assert!(exp(LOWEST) > 0.0 && exp(LOWEST).is_normal());
        assert!(exp(1e30).is_finite() && exp(1e30) == exp(HIGHEST));
        assert_eq!(exp(f32::NEG_INFINITY), exp(LOWEST));
    }
}
