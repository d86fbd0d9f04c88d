//! `dusk-render sky`: the sky alone as an equirectangular environment map.
//!
//! Orientation: column u and row v of a W×H map look along longitude
//! φ = 2π(u + ½)/W − π and latitude θ = π/2 − π(v + ½)/H, direction
//! (sin φ cos θ, sin θ, −cos φ cos θ): the top row is the zenith, the
//! middle row the horizon, the centre column looks along −Z (where the
//! sun sets; it rises at +Z, the left and right edges), +X is a quarter to
//! the right of centre. Radiance is linear, in the sky's units, seen from
//! 1.7 m above the scene origin.

use std::f64::consts::PI;

use dusk_renderer::film::{self, ToneMapper};
use dusk_renderer::scene::{self, SkySettings, ToneMapSettings};
use dusk_renderer::sky::SkyModel;
use glam::{DVec3, Vec3};
use rayon::prelude::*;

use crate::args::SkyArgs;
use crate::render::{CliError, thread_pool};

/// Eye height for the exported map (metres).
const EYE_HEIGHT: f32 = 1.7;

pub fn run(args: &SkyArgs) -> Result<(), CliError> {
    let scene = match &args.scene {
        Some(file) => Some(scene::load(file).map_err(|source| CliError::Scene {
            file: file.clone(),
            source,
        })?),
        None => None,
    };
    let settings: SkySettings = scene
        .as_ref()
        .and_then(|s| s.sky.clone())
        .unwrap_or_else(|| serde_json::from_str("{}").expect("defaults parse"));
    let tone = scene
        .as_ref()
        .map_or((ToneMapSettings::default(), 1.0), |s| {
            (s.render.tone_map, s.render.exposure)
        });
    let time = args.time.unwrap_or(settings.time_of_day);
    let (w, h) = (args.size.width, args.size.height);
    if w == 0 || h == 0 || w > 16384 || h > 16384 {
        return Err(CliError::BadSize(w, h));
    }
    let pool = thread_pool(args.threads)?;
    let sky = pool.install(|| SkyModel::new(&settings).at(time, f64::from(EYE_HEIGHT)));
    let origin = Vec3::new(0.0, EYE_HEIGHT, 0.0);
    let pixels: Vec<Vec3> = pool.install(|| {
        (0..w * h)
            .into_par_iter()
            .map(|i| sky.radiance(origin, direction(i % w, i / w, w, h)))
            .collect()
    });
    film::write_exr(&args.output, w, h, &pixels)?;
    let mapper = ToneMapper::new(&tone.0, tone.1);
    let rgb: Vec<u8> = pixels.iter().flat_map(|p| mapper.map(*p)).collect();
    let png = args.output.with_extension("png");
    film::write_png(&png, w, h, &rgb)?;
    out!(
        "wrote {} (linear) and {} ({w}×{h}, time {time})",
        args.output.display(),
        png.display()
    );
    Ok(())
}

/// The unit direction of map pixel (u, v).
fn direction(u: u32, v: u32, w: u32, h: u32) -> Vec3 {
    let phi = 2.0 * PI * (f64::from(u) + 0.5) / f64::from(w) - PI;
    let theta = PI / 2.0 - PI * (f64::from(v) + 0.5) / f64::from(h);
    DVec3::new(
        libm::sin(phi) * libm::cos(theta),
        libm::sin(theta),
        -libm::cos(phi) * libm::cos(theta),
    )
    .as_vec3()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn orientation_is_as_documented() {
        let d = direction(512, 256, 1024, 512);
        assert!(
            (d - Vec3::NEG_Z).length() < 0.01,
            "centre looks along −Z: {d}"
        );
        assert!(direction(0, 0, 1024, 512).y > 0.99, "top row is the zenith");
        assert!(
            direction(768, 256, 1024, 512).x > 0.99,
            "+X a quarter right of centre"
        );
        assert!(direction(0, 256, 1024, 512).z > 0.99, "edges look along +Z");
    }
}
