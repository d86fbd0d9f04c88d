//! The latitude-longitude grid both hemisphere quadratures of issue 19
//! integrate over: the planet ground's sky irradiance (`ground.rs`) and the
//! sky light's spherical-harmonic projection (`irradiance.rs`).
//!
//! Its rows are spaced as the square of the elevation, dense at the
//! horizon, where the sky is brightest and changes fastest. Each cell is
//! sampled once at its middle and weighted by its exact measure, so a
//! uniform sky integrates exactly; the cells come in a fixed order, so a
//! sum over them depends on nothing else.

use std::f64::consts::FRAC_PI_2;

/// One row of the grid: a band of elevations (radians, 0 at the horizon).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Row {
    /// Its lower edge.
    pub low: f64,
    /// Its upper edge.
    pub high: f64,
    /// Where its cells are sampled.
    pub middle: f64,
}

impl Row {
    /// The row's solid angle per radian of azimuth: sin e₁ − sin e₀.
    pub fn solid_angle(&self) -> f64 {
        libm::sin(self.high) - libm::sin(self.low)
    }

    /// Its cosine-weighted solid angle per radian of azimuth (the measure
    /// of irradiance on level ground): (sin² e₁ − sin² e₀)/2.
    pub fn projected_solid_angle(&self) -> f64 {
        let sin2 = |x: f64| libm::sin(x) * libm::sin(x);
        (sin2(self.high) - sin2(self.low)) / 2.0
    }
}

/// The `rows` rows from the horizon to the zenith, upward.
pub(super) fn rows(rows: usize) -> impl Iterator<Item = Row> {
    let at = move |k: f64| FRAC_PI_2 * (k / rows as f64).powi(2);
    (0..rows).map(move |row| Row {
        low: at(row as f64),
        high: at(row as f64 + 1.0),
        middle: at(row as f64 + 0.5),
    })
}

/// The middles of `count` equal cells of azimuth over `span` radians, and
/// the cells' width.
pub(super) fn azimuths(count: usize, span: f64) -> (f64, impl Iterator<Item = f64> + Clone) {
    let width = span / count as f64;
    (width, (0..count).map(move |a| (a as f64 + 0.5) * width))
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    #[test]
    fn the_rows_tile_the_hemisphere_and_its_measures_sum_exactly() {
        let all: Vec<Row> = rows(24).collect();
        assert_eq!(all[0].low, 0.0);
        assert!((all[23].high - FRAC_PI_2).abs() < 1e-15);
        for pair in all.windows(2) {
            assert_eq!(pair[0].high, pair[1].low);
            assert!(pair[0].low < pair[0].middle && pair[0].middle < pair[0].high);
        }
        let solid: f64 = all.iter().map(|r| r.solid_angle() * 2.0 * PI).sum();
        let projected: f64 = all
            .iter()
            .map(|r| r.projected_solid_angle() * 2.0 * PI)
            .sum();
        assert!((solid - 2.0 * PI).abs() < 1e-12, "{solid}");
        assert!((projected - PI).abs() < 1e-12, "{projected}");
    }

    #[test]
    fn azimuths_are_cell_middles() {
        let (width, middles) = azimuths(4, PI);
        assert_eq!(width, PI / 4.0);
        let middles: Vec<f64> = middles.collect();
        assert_eq!(
            middles,
            [PI / 8.0, 3.0 * PI / 8.0, 5.0 * PI / 8.0, 7.0 * PI / 8.0]
        );
    }
}
