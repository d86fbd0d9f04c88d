//! The sRGB transfer function and 8- and 16-bit quantisation.

/// Linear [0, 1] to sRGB-encoded [0, 1] (IEC 61966-2-1).
#[inline]
pub fn linear_to_srgb(x: f32) -> f32 {
    if x <= 0.003_130_8 {
        12.92 * x.max(0.0)
    } else {
        1.055 * libm::powf(x.min(1.0), 1.0 / 2.4) - 0.055
    }
}

/// Rounds an encoded [0, 1] value to 8 bits; NaN maps to 0 (callers keep
/// NaN from getting here; this only keeps a bug from wrapping around).
#[inline]
pub fn quantize(x: f32) -> u8 {
    if !(x > 0.0) {
        return 0;
    }
    (x.min(1.0) * 255.0 + 0.5) as u8
}

/// Rounds an encoded [0, 1] value to 16 bits, as [`quantize`] does to 8.
#[inline]
pub fn quantize16(x: f32) -> u16 {
    if !(x > 0.0) {
        return 0;
    }
    (x.min(1.0) * 65535.0 + 0.5) as u16
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn endpoints_and_knee() {
        assert_eq!(linear_to_srgb(0.0), 0.0);
        assert!((linear_to_srgb(1.0) - 1.0).abs() < 1e-6);
        // Continuous at the knee.
        let k = 0.003_130_8f32;
        assert!((linear_to_srgb(k) - linear_to_srgb(k.next_up())).abs() < 1e-5);
        // Mid grey 0.18 encodes to about 0.46.
        assert!((linear_to_srgb(0.18) - 0.4613).abs() < 1e-3);
    }

    #[test]
    fn quantize_rounds_and_clamps() {
        assert_eq!(quantize(0.0), 0);
        assert_eq!(quantize(1.0), 255);
        assert_eq!(quantize(2.0), 255);
        assert_eq!(quantize(-1.0), 0);
        assert_eq!(quantize(f32::NAN), 0);
        assert_eq!(quantize(0.5 / 255.0), 1);
    }

    #[test]
    fn quantize16_rounds_and_clamps() {
        assert_eq!(quantize16(0.0), 0);
        assert_eq!(quantize16(1.0), 65535);
        assert_eq!(quantize16(2.0), 65535);
        assert_eq!(quantize16(f32::NAN), 0);
        assert_eq!(quantize16(0.5), 32768);
        // The 8-bit value is the 16-bit one's nearest.
        assert_eq!(quantize16(0.2) / 257, u16::from(quantize(0.2)));
    }
}
