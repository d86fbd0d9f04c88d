//! Hable's filmic tone curve with piecewise power curves (2017).
//!
//! John Hable, "Filmic Tonemapping with Piecewise Power Curves", Filmic
//! Worlds, 2017: a toe (a power curve through the origin), a linear section
//! (with an optional gamma) and a shoulder (a mirrored power curve), joined
//! with matching slopes and normalised so that the white point W maps to 1.
//!
//! The user parameters and their defaults (`render.toneMap` in a scene):
//!
//! | parameter          | default | range     | meaning                                  |
//! |--------------------|---------|-----------|------------------------------------------|
//! | `toeStrength`      | 0.5     | [0, 1]    | how far the toe pulls the blacks down    |
//! | `toeLength`        | 0.5     | [0, 1]    | how much of the range the toe spans      |
//! | `shoulderStrength` | 2.0     | [0, 16]   | headroom above the linear part, in stops |
//! | `shoulderLength`   | 0.5     | [0, 1]    | how much of the output the shoulder takes|
//! | `shoulderAngle`    | 0       | [0, 1]    | overshoot of the shoulder past W         |
//! | `gamma`            | 1       | [0.1, 10] | power applied to the linear section      |
//!
//! With the defaults the linear section has slope 1 from 0.11 to 0.58,
//! scene value 0.18 (mid grey) maps to 0.126 and the white point is 4.05.
//!
//! Guards, where the published code divides by zero or takes log 0:
//! a toe of zero length is left out; a toe of full strength (y0 = 0) is the
//! constant 0; the shoulder length is kept at least 1e-5 (as in Hable's
//! code); the input is clamped to [0, ∞) with NaN mapped to 0, and the
//! output to [0, 1] (with a shoulder angle it would exceed 1 past W).

use glam::Vec3;

use super::{linear_to_srgb, quantize, quantize16};
use crate::scene::ToneMapSettings;

/// One power segment: y = exp(ln_a + b·ln((x − offset_x)·scale_x))·scale_y
/// + offset_y, and 0 for the power part where its argument is not positive.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Segment {
    offset_x: f32,
    offset_y: f32,
    scale_x: f32,
    scale_y: f32,
    ln_a: f32,
    b: f32,
}

impl Segment {
    /// A segment that is the constant `y`.
    fn constant(y: f32) -> Self {
        Self {
            offset_x: 0.0,
            offset_y: y,
            scale_x: 1.0,
            scale_y: 1.0,
            ln_a: f32::NEG_INFINITY,
            b: 0.0,
        }
    }

    fn eval(&self, x: f32) -> f32 {
        let x0 = (x - self.offset_x) * self.scale_x;
        let y0 = if x0 > 0.0 && self.ln_a > f32::NEG_INFINITY {
            libm::expf(self.ln_a + self.b * libm::logf(x0))
        } else {
            0.0
        };
        y0 * self.scale_y + self.offset_y
    }
}

/// The curve, evaluated on scene-referred values (after exposure).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FilmicCurve {
    /// White point: the input that maps to 1.
    pub white: f32,
    inv_white: f32,
    /// Joints in normalised input (x / W).
    x0: f32,
    x1: f32,
    segments: [Segment; 3],
}

/// Fits y = exp(ln_a + b ln x) through (x0, y0) with slope m there.
fn solve_ab(x0: f32, y0: f32, m: f32) -> (f32, f32) {
    let b = m * x0 / y0;
    (libm::logf(y0) - b * libm::logf(x0), b)
}

impl FilmicCurve {
    pub fn new(p: &ToneMapSettings) -> Self {
        // Hable's user-parameter constraints.
        let toe_length = libm::powf(p.toe_length.clamp(0.0, 1.0), 2.2);
        let toe_strength = p.toe_strength.clamp(0.0, 1.0);
        let shoulder_angle = p.shoulder_angle.clamp(0.0, 1.0);
        let shoulder_length = p.shoulder_length.clamp(1e-5, 1.0);
        let shoulder_strength = p.shoulder_strength.max(0.0);
        let g = p.gamma;

        // Direct parameters: joints (x0, y0), (x1, y1) and white point W.
        let x0 = toe_length * 0.5;
        let y0 = (1.0 - toe_strength) * x0;
        let remaining_y = 1.0 - y0;
        let y1_offset = (1.0 - shoulder_length) * remaining_y;
        let (x1, y1) = (x0 + y1_offset, y0 + y1_offset);
        let white = x0 + remaining_y + libm::exp2f(shoulder_strength) - 1.0;
        let overshoot_x = white * 2.0 * shoulder_angle * shoulder_strength;
        let overshoot_y = 0.5 * shoulder_angle * shoulder_strength;

        // Normalise x to [0, 1] over [0, W].
        let (nx0, nx1, nov_x) = (x0 / white, x1 / white, overshoot_x / white);

        // Linear section y = (m x + b)^g.
        let dx = nx1 - nx0;
        let m = if dx == 0.0 { 1.0 } else { (y1 - y0) / dx };
        let b = y0 - nx0 * m;
        let mid = Segment {
            offset_x: -b / m,
            offset_y: 0.0,
            scale_x: 1.0,
            scale_y: 1.0,
            ln_a: g * libm::logf(m),
            b: g,
        };
        let slope_at = |x: f32| g * m * libm::powf(m * x + b, g - 1.0);
        let (toe_m, shoulder_m) = (slope_at(nx0), slope_at(nx1));
        let gy0 = libm::powf(y0, g).max(0.0);
        let gy1 = libm::powf(y1, g).max(1e-5);
        let gov_y = libm::powf(1.0 + overshoot_y, g) - 1.0;

        // Toe through the origin to (x0, y0); left out or flat where the
        // power fit would divide by zero.
        let toe = if nx0 > 0.0 && gy0 > 0.0 && toe_m.is_finite() {
            let (ln_a, b) = solve_ab(nx0, gy0, toe_m);
            Segment {
                ln_a,
                b,
                ..Segment::constant(0.0)
            }
        } else {
            Segment::constant(gy0)
        };

        // Shoulder: the toe's form mirrored about (1 + overshoot).
        let (sx0, sy0) = ((1.0 + nov_x) - nx1, (1.0 + gov_y) - gy1);
        let shoulder = if sx0 > 0.0 && sy0 > 0.0 {
            let (ln_a, b) = solve_ab(sx0, sy0, shoulder_m);
            Segment {
                offset_x: 1.0 + nov_x,
                offset_y: 1.0 + gov_y,
                scale_x: -1.0,
                scale_y: -1.0,
                ln_a,
                b,
            }
        } else {
            Segment::constant(gy1)
        };

        let mut segments = [toe, mid, shoulder];
        // Normalise so that the white point maps to exactly 1.
        let scale = segments[2].eval(1.0);
        if scale > 0.0 && scale.is_finite() {
            for s in &mut segments {
                s.offset_y /= scale;
                s.scale_y /= scale;
            }
        }
        Self {
            white,
            inv_white: 1.0 / white,
            x0: nx0,
            x1: nx1,
            segments,
        }
    }

    /// The curve at scene value `x`, in [0, 1]; NaN and negatives give 0.
    pub fn eval(&self, x: f32) -> f32 {
        if !(x > 0.0) {
            return 0.0;
        }
        let nx = x * self.inv_white;
        let segment = if nx < self.x0 {
            &self.segments[0]
        } else if nx < self.x1 {
            &self.segments[1]
        } else {
            &self.segments[2]
        };
        let y = segment.eval(nx);
        if y.is_nan() {
            return 0.0;
        }
        y.clamp(0.0, 1.0)
    }
}

/// Exposure, filmic curve and sRGB encoding: linear radiance to 8 bits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ToneMapper {
    pub curve: FilmicCurve,
    pub exposure: f32,
    levels: Levels,
}

impl ToneMapper {
    pub fn new(settings: &ToneMapSettings, exposure: f32) -> Self {
        let curve = FilmicCurve::new(settings);
        Self {
            curve,
            exposure,
            levels: Levels::of(&curve),
        }
    }

    /// One pixel's 8-bit sRGB value: the curve, the sRGB encoding and the
    /// rounding of [`Self::map_exactly`], read from the thresholds between
    /// levels.
    #[inline]
    pub fn map(&self, radiance: Vec3) -> [u8; 3] {
        let c = radiance * self.exposure;
        [c.x, c.y, c.z].map(|x| self.levels.level(x))
    }

    /// [`Self::map`] evaluated from the curve itself (three `libm` calls a
    /// channel): what the thresholds are found from, and the tests' check.
    pub fn map_exactly(&self, radiance: Vec3) -> [u8; 3] {
        let c = radiance * self.exposure;
        [c.x, c.y, c.z].map(|x| encode8(&self.curve, x))
    }

    /// One pixel's 16-bit sRGB value: the same curve as [`Self::map`].
    #[inline]
    pub fn map16(&self, radiance: Vec3) -> [u16; 3] {
        let c = radiance * self.exposure;
        [c.x, c.y, c.z].map(|x| quantize16(linear_to_srgb(self.curve.eval(x))))
    }
}

/// A scene value (after exposure) to its 8-bit level, evaluated directly.
fn encode8(curve: &FilmicCurve, x: f32) -> u8 {
    quantize(linear_to_srgb(curve.eval(x)))
}

/// The 8-bit tone map as the 255 thresholds between its levels.
///
/// The map from a scene value to its 8-bit level is a step function: the
/// curve and the sRGB encoding rise with the value and the rounding keeps
/// their order. So it is known exactly by where each step starts,
/// `start[k - 1]`, the least value whose level is k, and a channel's level
/// is the number of steps at or below it: a binary search of 255 floats,
/// in place of three `libm` calls (about 5% of a cityscape frame's CPU,
/// measured in BENCHMARKS.md). Each start is found by bisecting the
/// non-negative floats in their bit order, which is their numeric order,
/// with the direct evaluation, so the table is the curve's own: the
/// thresholds depend only on the settings, and every tile and worker
/// builds the same ones. NaN and negative values are below every start
/// (level 0), +∞ above every finite one, as the direct map has them.
#[derive(Clone, Copy, PartialEq)]
struct Levels {
    start: [f32; 255],
}

impl Levels {
    fn of(curve: &FilmicCurve) -> Self {
        let mut start = [f32::INFINITY; 255];
        let mut low = 0u32; // a value's bits, at level below k
        let top = f32::MAX.to_bits();
        // Levels above the largest value's are never reached.
        for k in 1..=encode8(curve, f32::MAX) {
            // encode8(low) < k <= encode8(high), and each start is at or
            // above the one before.
            let mut high = top;
            while high - low > 1 {
                let mid = low + (high - low) / 2;
                if encode8(curve, f32::from_bits(mid)) >= k {
                    high = mid;
                } else {
                    low = mid;
                }
            }
            start[usize::from(k - 1)] = f32::from_bits(high);
        }
        Self { start }
    }

    #[inline]
    fn level(&self, x: f32) -> u8 {
        // At most 255 starts are at or below x.
        self.start.partition_point(|&s| s <= x) as u8
    }
}

impl std::fmt::Debug for Levels {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "Levels {{ 1 from {:e}, 255 from {:e} }}",
            self.start[0], self.start[254]
        )
    }
}

#[cfg(test)]
// Tests compute expected values with std's functions; pixels never do.
#[allow(clippy::disallowed_methods)]
mod tests {
    use super::*;

    fn curve(edit: impl FnOnce(&mut ToneMapSettings)) -> FilmicCurve {
        let mut p = ToneMapSettings::default();
        edit(&mut p);
        FilmicCurve::new(&p)
    }

    /// Inputs from 0 to 1e8 on a log scale.
    fn inputs() -> impl Iterator<Item = f32> {
        std::iter::once(0.0).chain((0..=1100).map(|i| 10f32.powf(-3.0 + i as f32 * 0.01)))
    }

    #[test]
    fn defaults_as_documented() {
        let c = curve(|_| {});
        assert!((c.white - 4.05).abs() < 0.01, "W = {}", c.white);
        assert_eq!(c.eval(0.0), 0.0);
        assert!((c.eval(c.white) - 1.0).abs() < 1e-5);
        assert!((c.eval(0.18) - 0.126).abs() < 2e-3, "{}", c.eval(0.18));
    }

    #[test]
    fn monotone_and_bounded() {
        for c in [
            curve(|_| {}),
            curve(|p| p.gamma = 2.2),
            curve(|p| p.shoulder_angle = 1.0),
            curve(|p| p.shoulder_strength = 0.0),
        ] {
            let mut last = 0.0;
            for x in inputs() {
                let y = c.eval(x);
                assert!((0.0..=1.0).contains(&y), "f({x}) = {y}");
                assert!(y >= last - 1e-6, "not monotone at {x}: {y} < {last}");
                last = y;
            }
            assert_eq!(c.eval(1e8), 1.0);
        }
    }

    #[test]
    fn continuous_at_the_joints() {
        let c = curve(|_| {});
        for joint in [c.x0, c.x1] {
            let x = joint * c.white;
            let (below, above) = (c.eval(x * (1.0 - 1e-5)), c.eval(x * (1.0 + 1e-5)));
            assert!(
                (below - above).abs() < 1e-4,
                "jump at {x}: {below} vs {above}"
            );
        }
    }

    #[test]
    fn degenerate_parameters_stay_finite() {
        let cases: [fn(&mut ToneMapSettings); 7] = [
            |p| p.toe_strength = 1.0,
            |p| p.toe_length = 0.0,
            |p| p.shoulder_length = 0.0,
            |p| p.shoulder_length = 1.0,
            |p| p.shoulder_strength = 16.0,
            |p| p.gamma = 0.1,
            |p| {
                p.toe_strength = 1.0;
                p.toe_length = 1.0;
                p.shoulder_length = 0.0;
                p.shoulder_angle = 1.0;
                p.gamma = 10.0;
            },
        ];
        for edit in cases {
            let c = curve(edit);
            for x in inputs().chain([f32::INFINITY, f32::NAN, -1.0, f32::MAX]) {
                let y = c.eval(x);
                assert!(y.is_finite() && (0.0..=1.0).contains(&y), "f({x}) = {y}");
            }
        }
    }

    /// The thresholds give the level the curve gives, for every setting
    /// tried: at and around each step (where a slip would show) and over
    /// a dense sweep of values from 0 to far past white.
    #[test]
    fn levels_read_from_thresholds_are_the_curves() {
        let settings: [fn(&mut ToneMapSettings); 4] = [
            |_| {},
            |p| p.gamma = 2.2,
            |p| p.shoulder_angle = 1.0,
            |p| {
                p.toe_strength = 1.0;
                p.shoulder_length = 0.0;
            },
        ];
        for (edit, exposure) in settings.into_iter().zip([1.0, 0.5, 2.0, 1.0]) {
            let mut p = ToneMapSettings::default();
            edit(&mut p);
            let m = ToneMapper::new(&p, exposure);
            let check = |x: f32| {
                let v = Vec3::new(x, x * 0.5, x * 2.0);
                assert_eq!(
                    m.map(v),
                    m.map_exactly(v),
                    "at {x:e} ({p:?}, exposure {exposure})"
                );
            };
            for start in m.levels.start.iter().filter(|s| s.is_finite()) {
                for d in -64i32..=64 {
                    check(f32::from_bits(start.to_bits().saturating_add_signed(d)) / exposure);
                }
            }
            // Every 4096th float from 0 to 1e4: about 280,000 values.
            for bits in (0..1e4f32.to_bits()).step_by(4096) {
                check(f32::from_bits(bits));
            }
            for x in [
                0.0,
                -1.0,
                -0.0,
                f32::NAN,
                f32::INFINITY,
                f32::MAX,
                f32::MIN_POSITIVE,
            ] {
                check(x);
            }
        }
    }

    #[test]
    fn thresholds_rise() {
        let m = ToneMapper::new(&ToneMapSettings::default(), 1.0);
        assert!(m.levels.start.windows(2).all(|w| w[0] <= w[1]));
        assert!(m.levels.start.iter().all(|s| s.is_finite() && *s > 0.0));
    }

    #[test]
    fn mapper_quantises_extremes() {
        let m = ToneMapper::new(&ToneMapSettings::default(), 1.0);
        assert_eq!(m.map(Vec3::ZERO), [0, 0, 0]);
        assert_eq!(m.map(Vec3::splat(1e8)), [255, 255, 255]);
        assert_eq!(m.map(Vec3::splat(f32::INFINITY)), [255, 255, 255]);
        let grey = m.map(Vec3::splat(0.18));
        assert!(grey[0] > 80 && grey[0] < 110, "{grey:?}");
    }
}
