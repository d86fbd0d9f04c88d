//! Physical checks and numerical stability of the sky.

// Tests compute expected values with std's functions; pixels never do.
#![allow(clippy::disallowed_methods)]

use glam::DVec3;

use super::*;

const METHODS: [Method; 3] = [
    Method::Seed { view: 8, light: 16 },
    Method::Table { view: 32 },
    Method::Reference { view: 512 },
];

fn atm() -> Atmosphere {
    Atmosphere::new(1.0, 0.76, 20.0)
}

fn at_height(h: f64) -> DVec3 {
    DVec3::new(0.0, PLANET_RADIUS + h, 0.0)
}

fn sun_at(elevation_deg: f64) -> DVec3 {
    let e = elevation_deg.to_radians();
    DVec3::new(0.0, e.sin(), -e.cos())
}

fn sky(method: Method, atm: &Atmosphere, h: f64, d: DVec3, sun: DVec3) -> Scatter {
    scatter(
        atm,
        method,
        at_height(h),
        h,
        d.normalize(),
        f64::INFINITY,
        sun,
    )
}

#[test]
fn no_air_means_black_sky_and_full_transmittance() {
    let empty = Atmosphere {
        rayleigh: DVec3::ZERO,
        mie: 0.0,
        mie_extinction: 0.0,
        ..atm()
    };
    for m in METHODS {
        let s = sky(m, &empty, 1.0, DVec3::new(0.3, 0.5, -1.0), sun_at(30.0));
        assert_eq!(s.inscatter, DVec3::ZERO);
        assert_eq!(s.transmittance, DVec3::ONE);
    }
}

#[test]
fn rayleigh_sky_is_blue_at_zenith_and_whiter_at_the_horizon() {
    let no_mie = Atmosphere {
        mie: 0.0,
        mie_extinction: 0.0,
        ..atm()
    };
    let sun = DVec3::Y;
    for m in METHODS {
        let zenith = sky(m, &no_mie, 1.0, DVec3::Y, sun).inscatter;
        let horizon = sky(m, &no_mie, 1.0, DVec3::new(1.0, 0.02, 0.0), sun).inscatter;
        assert!(
            zenith.z > zenith.y && zenith.y > zenith.x,
            "{m:?}: zenith {zenith}"
        );
        assert!(luminance(horizon) > luminance(zenith), "{m:?}");
        let blue_share = |c: DVec3| c.z / (c.x + c.y + c.z);
        assert!(
            blue_share(horizon) < blue_share(zenith),
            "{m:?}: horizon whiter"
        );
    }
}

#[test]
fn zenith_darkens_and_horizon_reddens_as_the_sun_sets() {
    let m = Method::Table { view: 32 };
    let a = atm();
    let mut last = f64::INFINITY;
    for time in [12.0, 14.0, 16.0, 17.0, 17.5, 18.0, 18.5] {
        let z = luminance(sky(m, &a, 1.0, DVec3::Y, sun_direction(time)).inscatter);
        assert!(z < last, "zenith at {time} is {z}, not below {last}");
        last = z;
    }
    let redness = |time: f64| {
        let sun = sun_direction(time);
        let toward = DVec3::new(0.0, 0.03, -1.0);
        let h = sky(m, &a, 1.0, toward, sun).inscatter;
        let z = sky(m, &a, 1.0, DVec3::Y, sun).inscatter;
        (h.x / h.z) / (z.x / z.z)
    };
    assert!(
        redness(17.9) > 2.0 * redness(14.0),
        "{} vs {}",
        redness(17.9),
        redness(14.0)
    );
}

#[test]
fn transmittance_is_bounded_and_falls_with_distance() {
    let a = atm();
    let sun = sun_at(10.0);
    for m in METHODS {
        for d in [
            DVec3::X,
            DVec3::new(1.0, 0.1, 0.0),
            DVec3::new(1.0, -0.05, 0.3),
        ] {
            let d = d.normalize();
            let mut last = DVec3::ONE;
            for t in [0.0, 1.0, 100.0, 1e4, 1e5, 1e6, 1e9] {
                let s = scatter(&a, m, at_height(2.0), 2.0, d, t, sun);
                let tr = s.transmittance;
                assert!(
                    tr.min_element() >= 0.0 && tr.max_element() <= 1.0,
                    "{m:?} {t}: {tr}"
                );
                assert!(
                    tr.cmple(last + 1e-12).all(),
                    "{m:?}: rises at {t}: {tr} > {last}"
                );
                last = tr;
            }
        }
    }
}

#[test]
fn fog_limits() {
    let a = atm();
    let sun = sun_at(20.0);
    let d = DVec3::new(1.0, 0.05, 0.2).normalize();
    for m in METHODS {
        let zero = scatter(&a, m, at_height(1.0), 1.0, d, 0.0, sun);
        assert_eq!(zero.transmittance, DVec3::ONE, "t = 0 is the identity");
        assert_eq!(zero.inscatter, DVec3::ZERO);
        let tiny = scatter(&a, m, at_height(1.0), 1.0, d, 1e-6, sun);
        assert!((tiny.transmittance - DVec3::ONE).abs().max_element() < 1e-9);
        let far = scatter(&a, m, at_height(1.0), 1.0, d, 1e9, sun);
        let sky_all = scatter(&a, m, at_height(1.0), 1.0, d, f64::INFINITY, sun);
        assert_eq!(far, sky_all, "beyond the atmosphere fog is the whole sky");
    }
    // Blue transmittance over 1 km and 10 km near the ground (notes: about
    // 5.5% and 43% extinction).
    let m = Method::Reference { view: 512 };
    let one = scatter(&a, m, at_height(1.0), 1.0, DVec3::X, 1000.0, sun).transmittance;
    let ten = scatter(&a, m, at_height(1.0), 1.0, DVec3::X, 10_000.0, sun).transmittance;
    assert!((1.0 - one.z - 0.035).abs() < 0.02, "1 km: {}", 1.0 - one.z);
    assert!((1.0 - ten.z - 0.30).abs() < 0.12, "10 km: {}", 1.0 - ten.z);
}

#[test]
fn stiff_and_extreme_cases_stay_finite() {
    let views = [
        DVec3::Y,
        -DVec3::Y,
        DVec3::X,
        DVec3::new(1.0, -1e-7, 0.0),
        DVec3::new(1.0, -0.01, 0.0),
        DVec3::new(0.0, 0.001, -1.0),
    ];
    for g in [0.0, 0.76, 0.999] {
        let a = Atmosphere::new(1.0, g, 20.0);
        for m in METHODS {
            for h in [0.0, 1.0, 10_000.0, 100_000.0] {
                for elevation in [90.0, 10.0, 0.0, -3.0, -8.0, -18.0] {
                    for d in views {
                        let s = sky(m, &a, h, d, sun_at(elevation));
                        let ok = s.inscatter.is_finite()
                            && s.inscatter.min_element() >= 0.0
                            && s.transmittance.is_finite();
                        assert!(ok, "{m:?} g {g} h {h} sun {elevation}° d {d}: {s:?}");
                    }
                }
            }
        }
    }
}

#[test]
fn outside_the_atmosphere_rays_that_miss_it_are_black() {
    let a = atm();
    for m in METHODS {
        let away = sky(m, &a, 100_000.0, DVec3::Y, sun_at(30.0));
        assert_eq!(away.inscatter, DVec3::ZERO);
        let into = sky(m, &a, 100_000.0, DVec3::new(1.0, -0.3, 0.0), sun_at(30.0));
        assert!(luminance(into.inscatter) > 0.0, "{m:?}");
    }
}

#[test]
fn a_million_random_directions_and_suns_are_finite() {
    let a = atm();
    let m = Method::Table { view: 32 };
    let mut rng = crate::sampler::SampleKey::pixel(5, 0.0, 0, 0).rng();
    let mut unit = || loop {
        let v = DVec3::new(
            f64::from(rng.next_f32()) * 2.0 - 1.0,
            f64::from(rng.next_f32()) * 2.0 - 1.0,
            f64::from(rng.next_f32()) * 2.0 - 1.0,
        );
        if v.length_squared() > 1e-9 && v.length_squared() <= 1.0 {
            break v.normalize();
        }
    };
    for _ in 0..1_000_000 {
        let (d, s) = (unit(), unit());
        let r = sky(m, &a, 1.0, d, s);
        assert!(
            r.inscatter.is_finite() && r.inscatter.min_element() >= 0.0,
            "{d} {s}"
        );
    }
}

#[test]
fn table_method_is_close_to_the_reference_above_the_horizon() {
    let a = atm();
    let table = Method::Table { view: 32 };
    let reference = Method::Reference { view: 2048 };
    let mut worst: f64 = 0.0;
    for elevation in [90.0, 30.0, 10.0, 3.0] {
        let sun = sun_at(elevation);
        for az in 0..8 {
            for el in [0.5f64, 2.0, 10.0, 45.0, 89.0] {
                let (az, el) = ((f64::from(az) * 45.0).to_radians(), el.to_radians());
                let d = DVec3::new(az.sin() * el.cos(), el.sin(), az.cos() * el.cos());
                let t = luminance(sky(table, &a, 1.0, d, sun).inscatter);
                let r = luminance(sky(reference, &a, 1.0, d, sun).inscatter);
                worst = worst.max((t / r - 1.0).abs());
            }
        }
    }
    assert!(worst < 0.02, "worst relative luminance error {worst}");
}

#[test]
fn the_sun_disc_is_drawn_only_when_asked() {
    let settings = |disc: bool| -> crate::scene::SkySettings {
        serde_json::from_str(&format!(r#"{{"timeOfDay": 15, "sunDisc": {disc}}}"#)).unwrap()
    };
    let toward_sun = |disc: bool| {
        let sky = SkyModel::new(&settings(disc)).at(15.0, 1.0);
        let d = sky.sun.as_vec3();
        (
            sky.radiance(glam::Vec3::new(0.0, 1.0, 0.0), d),
            sky.radiance(glam::Vec3::Y, (d + glam::Vec3::X * 0.05).normalize()),
        )
    };
    let (with_disc, beside_with) = toward_sun(true);
    let (without, beside_without) = toward_sun(false);
    assert!(
        with_disc.x > 1000.0 * without.x,
        "disc {with_disc} vs sky {without}"
    );
    assert_eq!(beside_with, beside_without, "only the disc itself changes");
    assert!(with_disc.is_finite());
}

#[test]
fn the_sky_view_table_serves_frames_when_asked() {
    let settings = |view: bool| -> crate::scene::SkySettings {
        serde_json::from_str(&format!(r#"{{"timeOfDay": 16, "skyView": {view}}}"#)).unwrap()
    };
    let with = SkyModel::new(&settings(true)).at(16.0, 1.7);
    let without = SkyModel::new(&settings(false)).at(16.0, 1.7);
    assert!(with.view.is_some() && without.view.is_none());
    let eye = glam::Vec3::new(0.0, 1.7, 0.0);
    for d in [
        glam::Vec3::Y,
        glam::Vec3::new(0.3, 0.2, -1.0).normalize(),
        glam::Vec3::new(-1.0, 0.05, 0.2).normalize(),
    ] {
        let (a, b) = (with.radiance(eye, d), without.radiance(eye, d));
        assert!((a - b).length() / b.length() < 0.02, "{d}: {a} vs {b}");
    }
}

/// In twilight, a pixel's camera rays in the table's guarded cells share
/// one integration at the pixel's centre, which is within 0.3% of the mean
/// over the pixel's footprint (0.088°, the cityscape's) where the sky
/// changes by several percent across the pixel; below the horizontal and
/// on the sun's disc, rays are their own.
#[test]
fn a_pixels_rays_share_the_sky_at_its_centre() {
    let settings: crate::scene::SkySettings = serde_json::from_str(
        r#"{"timeOfDay": 18.1, "skyView": true, "sunDisc": true, "groundAlbedo": 0.1}"#,
    )
    .unwrap();
    let sky = SkyModel::new(&settings).at(18.1, 50.0);
    let eye = glam::Vec3::new(0.0, 50.0, 0.0);
    let table = sky.view.as_ref().unwrap();
    let unit = |az: f64, el: f64| {
        let (az, el) = (az.to_radians(), el.to_radians());
        glam::Vec3::new(
            (az.sin() * el.cos()) as f32,
            el.sin() as f32,
            (-az.cos() * el.cos()) as f32,
        )
    };
    let l = |c: glam::Vec3| 0.2126 * c.x + 0.7152 * c.y + 0.0722 * c.z;
    const PIXEL: f64 = 0.088;
    let guarded: Vec<(f64, f64)> = (0..72)
        .flat_map(|a| [0.3, 1.0, 2.5, 6.0, 12.0].map(|e| (f64::from(a) * 5.0, e)))
        .filter(|&(a, e)| table.sums(50.0, unit(a, e).as_dvec3()).is_none())
        .collect();
    assert!(guarded.len() > 10, "{} guarded directions", guarded.len());
    let (mut worst, mut across): (f32, f32) = (0.0, 0.0);
    for &(a, e) in &guarded {
        let offsets = (0..8).map(|i| (f64::from(i) + 0.5) / 8.0 * PIXEL - PIXEL / 2.0);
        let footprint: Vec<glam::Vec3> = offsets
            .clone()
            .flat_map(|da| offsets.clone().map(move |de| unit(a + da, e + de)))
            .collect();
        let p = DVec3::new(0.0, PLANET_RADIUS + 50.0, 0.0);
        let own: Vec<f32> = footprint
            .iter()
            .map(|&d| l(sky.integrate(p, 50.0, d.as_dvec3()).unwrap().0.as_vec3()))
            .collect();
        let mean = own.iter().sum::<f32>() / own.len() as f32;
        let mut pixel = PixelSky::new(unit(a, e));
        let shared = l(sky.radiance_in_pixel(eye, footprint[0], &mut pixel));
        assert_eq!(
            l(sky.radiance_in_pixel(eye, footprint[63], &mut pixel)),
            shared
        );
        // Within 0.3% of the mean, or two millionths (against this sky's
        // brightest 0.6: nothing after any tone curve) deep in the earth's
        // shadow, where the sky falls twofold to fivefold across a pixel.
        worst = worst.max((shared - mean).abs() / (0.003 * mean + 2e-6));
        across = across.max((own[63] / own[0] - 1.0).abs());
    }
    assert!(
        worst <= 1.0,
        "the centre against the footprint's mean: {worst}"
    );
    assert!(
        across > 0.02,
        "the sky changes by {across} across a pixel here"
    );
    // Below the horizontal, toward the limb (0.23° down from 50 m), and on
    // the sun's disc, rays are their own.
    let mut pixel = PixelSky::new(unit(180.0, 0.02));
    let above = sky.radiance_in_pixel(eye, unit(180.0, 0.02), &mut pixel);
    let below = sky.radiance_in_pixel(eye, unit(180.0, -0.1), &mut pixel);
    assert_eq!(below, sky.radiance(eye, unit(180.0, -0.1)));
    assert_ne!(above, below);
    let sun = sky.sun.as_vec3();
    let mut pixel = PixelSky::new((sun + glam::Vec3::Y * 0.01).normalize());
    assert_eq!(
        sky.radiance_in_pixel(eye, sun, &mut pixel),
        sky.radiance(eye, sun)
    );
}
