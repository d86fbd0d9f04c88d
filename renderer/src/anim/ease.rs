//! Easing functions and a keyframe's eased fraction at a time.

use crate::scene::Ease;

/// The easing curve at x in [0, 1] (easings.net): linear x, easeInQuad x²,
/// easeOutQuad 1 − (1 − x)², easeInOutQuad 2x² below ½ and
/// 1 − (−2x + 2)²/2 above.
pub fn ease(kind: Ease, x: f64) -> f64 {
    let x = x.clamp(0.0, 1.0);
    match kind {
        Ease::Linear => x,
        Ease::EaseInQuad => x * x,
        Ease::EaseOutQuad => 1.0 - (1.0 - x) * (1.0 - x),
        Ease::EaseInOutQuad => {
            if x < 0.5 {
                2.0 * x * x
            } else {
                1.0 - (-2.0 * x + 2.0).powi(2) / 2.0
            }
        }
    }
}

/// How far a keyframe from t0 to t1 has come at `time`: 0 before t0, 1
/// after t1, eased in between. t0 = t1 is a step at t0 (no division).
pub fn keyframe_fraction(t0: f64, t1: f64, kind: Ease, time: f64) -> f64 {
    if time <= t0 {
        return if time == t0 && t1 == t0 { 1.0 } else { 0.0 };
    }
    if time >= t1 {
        return 1.0;
    }
    ease(kind, (time - t0) / (t1 - t0))
}

#[cfg(test)]
mod tests {
    use super::*;

    const ALL: [Ease; 4] = [
        Ease::Linear,
        Ease::EaseInQuad,
        Ease::EaseOutQuad,
        Ease::EaseInOutQuad,
    ];

    #[test]
    fn exact_endpoints_and_monotone() {
        for kind in ALL {
            assert_eq!(ease(kind, 0.0), 0.0, "{kind:?}");
            assert_eq!(ease(kind, 1.0), 1.0, "{kind:?}");
            let mut last = 0.0;
            for i in 0..=1000 {
                let y = ease(kind, f64::from(i) / 1000.0);
                assert!(y >= last, "{kind:?} not monotone at {i}");
                last = y;
            }
        }
    }

    #[test]
    fn the_easings_net_definitions() {
        assert_eq!(ease(Ease::Linear, 0.3), 0.3);
        assert!((ease(Ease::EaseInQuad, 0.3) - 0.09).abs() < 1e-15);
        assert!((ease(Ease::EaseOutQuad, 0.3) - 0.51).abs() < 1e-15);
        assert!((ease(Ease::EaseInOutQuad, 0.25) - 0.125).abs() < 1e-15);
        assert!((ease(Ease::EaseInOutQuad, 0.75) - 0.875).abs() < 1e-15);
        assert_eq!(ease(Ease::EaseInOutQuad, 0.5), 0.5);
    }

    #[test]
    fn times_outside_clamp_and_equal_times_step() {
        assert_eq!(keyframe_fraction(16.8, 17.2, Ease::EaseOutQuad, 10.0), 0.0);
        assert_eq!(keyframe_fraction(16.8, 17.2, Ease::EaseOutQuad, 20.0), 1.0);
        assert!((keyframe_fraction(16.8, 17.2, Ease::Linear, 17.0) - 0.5).abs() < 1e-12);
        assert_eq!(keyframe_fraction(5.0, 5.0, Ease::Linear, 4.999), 0.0);
        assert_eq!(keyframe_fraction(5.0, 5.0, Ease::Linear, 5.0), 1.0);
        assert_eq!(keyframe_fraction(5.0, 5.0, Ease::EaseInOutQuad, 5.001), 1.0);
    }
}
