//! `dusk-render convergence SCENE --targets E,...`: adaptive sampling
//! against fixed pass counts on the same axes (true RMSE against seconds),
//! with the renderer's own estimate beside the truth, so that the bias of
//! adaptive stopping is measured, and the 8-bit difference from today's
//! fixed setting (aa 3, 2 passes), so that a default can be picked from it.
//!
//! The reference is rendered with another seed: with the same seed its
//! first passes would be the very samples of the runs it judges. Its own
//! (unbiased, fixed-pass) variance estimate is subtracted from the measured
//! mean squared error, so the "true" RMSE is against the converged image.
//! `renderer/benches/plot_adaptive.py` plots the CSV.

use std::fmt::Write as _;

use dusk_renderer::scene::Scene;
use dusk_renderer::{PreparedScene, Tile};

use crate::args::SampleConvergenceArgs;
use crate::render::{CliError, load_scene, prepare, thread_pool};

/// What one run used.
#[derive(Debug, Clone, Copy)]
struct Setting {
    aa: u32,
    /// Fixed passes, or None for adaptive.
    passes: Option<u32>,
    target: Option<f64>,
    /// Adaptive: minPasses and maxPasses.
    bounds: (u32, u32),
}

/// A finished run with its measures.
struct Row {
    setting: Setting,
    tile: Tile,
    true_rmse: f64,
    /// Mean and 99th percentile of |Δ| in 8-bit levels against aa 3 × 2 passes.
    mad8: f64,
    p99_8: u8,
}

pub fn run(args: &SampleConvergenceArgs) -> Result<(), CliError> {
    let base = load_scene(&args.scene, &[], Some(args.size), None)?;
    let time = args
        .frame
        .map_or_else(|| base.default_time(), |f| base.frame_time(f));
    let pool = thread_pool(args.threads)?;
    let (ref_aa, ref_passes) = parse_reference(&args.reference)?;
    let render = |s: Scene| -> Result<(Tile, PreparedScene), CliError> {
        s.validate().map_err(CliError::Override)?;
        let p: PreparedScene = prepare(&args.scene, &s)?;
        let tile = pool.install(|| p.render_tile(time, p.frame_rect(), &|_| {}))?;
        Ok((tile, p))
    };
    let with = |set: Setting| -> Scene {
        let mut s = base.clone();
        s.render.aa = set.aa;
        match set.target {
            Some(t) => {
                s.render.target_error = Some(t);
                s.render.min_passes = Some(set.bounds.0);
                s.render.max_passes = Some(set.bounds.1);
            }
            None => {
                // Fixed passes, whatever adaptive settings the scene has.
                s.render.passes = set.passes.unwrap_or(2);
                s.render.target_error = None;
                s.render.min_passes = None;
                s.render.max_passes = None;
            }
        }
        s
    };
    eprintln!(
        "rendering the reference ({ref_aa}×{ref_aa} samples, {ref_passes} passes, another seed) at time {time}..."
    );
    let mut r = with(Setting {
        aa: ref_aa,
        passes: Some(ref_passes),
        target: None,
        bounds: (0, 0),
    });
    r.render.seed = r.render.seed.wrapping_add(0x5eed);
    let (reference, _) = render(r)?;
    let ref_mse = reference.error.rmse().unwrap_or(0.0).powi(2);
    let today = Setting {
        aa: 3,
        passes: Some(2),
        target: None,
        bounds: (0, 0),
    };
    let (today_tile, prepared) = render(with(today))?;
    let today8 = today_tile.to_rgb8(&prepared);
    if let Some(a) = prepared_adaptive(&args.scene, &with, &args.targets)? {
        out!(
            "adaptive floor: {:.3e} (linear luminance standard error)",
            a.floor
        );
    }
    let mut settings = Vec::new();
    for &aa in &args.aa {
        settings.extend((1..=args.fixed_passes).map(|p| Setting {
            aa,
            passes: Some(p),
            target: None,
            bounds: (0, 0),
        }));
    }
    for spec in &args.adaptive {
        let (aa, bounds) = parse_adaptive(spec)?;
        settings.extend(args.targets.iter().map(|&t| Setting {
            aa,
            passes: None,
            target: Some(t),
            bounds,
        }));
    }
    let mut rows = Vec::new();
    for setting in settings {
        eprintln!("rendering {setting:?}...");
        let (tile, p) = render(with(setting))?;
        let raw = dusk_renderer::estimate::rmse(&tile.pixels, &reference.pixels);
        let (mad8, p99_8) = diff8(&tile.to_rgb8(&p), &today8);
        rows.push(Row {
            setting,
            true_rmse: (raw * raw - ref_mse).max(0.0).sqrt(),
            tile,
            mad8,
            p99_8,
        });
    }
    report(args, time, &reference, &rows)
}

/// The adaptive settings a target gives in this scene (for its floor).
fn prepared_adaptive(
    file: &std::path::Path,
    with: &dyn Fn(Setting) -> Scene,
    targets: &[f64],
) -> Result<Option<dusk_renderer::estimate::Adaptive>, CliError> {
    let s = with(Setting {
        aa: 3,
        passes: None,
        target: targets.first().copied(),
        bounds: (2, 2),
    });
    s.validate().map_err(CliError::Override)?;
    Ok(prepare(file, &s)?.adaptive)
}

/// `AAxMIN-MAX`, e.g. 2x3-12.
fn parse_adaptive(text: &str) -> Result<(u32, (u32, u32)), CliError> {
    text.split_once('x')
        .and_then(|(a, r)| {
            let (lo, hi) = r.split_once('-')?;
            Some((a.parse().ok()?, (lo.parse().ok()?, hi.parse().ok()?)))
        })
        .ok_or_else(|| CliError::BadSet(text.into(), "expected AAxMIN-MAX, e.g. 2x3-12".into()))
}

fn parse_reference(text: &str) -> Result<(u32, u32), CliError> {
    text.split_once('x')
        .and_then(|(a, p)| Some((a.parse().ok()?, p.parse().ok()?)))
        .ok_or_else(|| CliError::BadSet(text.into(), "expected AAxPASSES, e.g. 6x8".into()))
}

/// Mean and 99th percentile of the absolute difference of two 8-bit images.
fn diff8(a: &[u8], b: &[u8]) -> (f64, u8) {
    let mut d: Vec<u8> = a.iter().zip(b).map(|(x, y)| x.abs_diff(*y)).collect();
    let mean = d.iter().map(|v| f64::from(*v)).sum::<f64>() / d.len().max(1) as f64;
    d.sort_unstable();
    let p99 = d.get(d.len() * 99 / 100).copied().unwrap_or(0);
    (mean, p99)
}

fn report(
    args: &SampleConvergenceArgs,
    time: f64,
    reference: &Tile,
    rows: &[Row],
) -> Result<(), CliError> {
    let frame = args.frame.map_or(String::from("-"), |f| f.to_string());
    let mut csv = String::from(
        "frame,time,kind,aa,passes,target,min_passes,max_passes,mean_passes,samples_per_pixel,rays,seconds,true_rmse,estimated_rmse,mad8,p99_8\n",
    );
    out!(
        "frame {frame} (time {time:.4}); reference's own estimated error {:.3e} (subtracted)",
        reference.error.rmse().unwrap_or(0.0)
    );
    out!(
        "| aa | passes | target | mean passes | samples/pixel | seconds | true RMSE | estimated | est / true | 8-bit mean Δ | p99 Δ |"
    );
    out!("|---|---|---|---|---|---|---|---|---|---|---|");
    for r in rows {
        let s = r.setting;
        let pixels = r.tile.pixels.len().max(1) as f64;
        let spp = r.tile.stats.primary as f64 / pixels;
        let mean_passes = r.tile.stats.mean_passes();
        let estimate = r.tile.error.rmse().unwrap_or(f64::NAN);
        let (kind, passes, target) = match s.target {
            Some(t) => (
                "adaptive",
                format!("{}..{}", s.bounds.0, s.bounds.1),
                format!("{t}"),
            ),
            None => ("fixed", s.passes.unwrap_or(0).to_string(), "-".into()),
        };
        out!(
            "| {} | {passes} | {target} | {mean_passes:.2} | {spp:.1} | {:.3} | {:.3e} | {estimate:.3e} | {:.2} | {:.2} | {} |",
            s.aa,
            r.tile.wall_seconds,
            r.true_rmse,
            estimate / r.true_rmse,
            r.mad8,
            r.p99_8
        );
        let _ = writeln!(
            csv,
            "{frame},{time},{kind},{},{},{},{},{},{mean_passes:.4},{spp:.3},{},{:.4},{:.6e},{estimate:.6e},{:.4},{}",
            s.aa,
            s.passes.map_or(String::new(), |p| p.to_string()),
            s.target.map_or(String::new(), |t| t.to_string()),
            if s.target.is_some() {
                s.bounds.0.to_string()
            } else {
                String::new()
            },
            if s.target.is_some() {
                s.bounds.1.to_string()
            } else {
                String::new()
            },
            r.tile.stats.total_rays(),
            r.tile.wall_seconds,
            r.true_rmse,
            r.mad8,
            r.p99_8
        );
    }
    if let Some(file) = &args.csv {
        std::fs::write(file, csv)
            .map_err(|source| crate::convergence::write_error(file, source))?;
        out!("wrote {}", file.display());
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn differences_and_reference_settings() {
        assert_eq!(diff8(&[0, 10, 20], &[0, 12, 20]), (2.0 / 3.0, 2));
        assert_eq!(parse_reference("6x8").unwrap(), (6, 8));
        assert!(parse_reference("6").is_err());
        assert_eq!(parse_adaptive("2x3-12").unwrap(), (2, (3, 12)));
        assert!(parse_adaptive("2x3").is_err());
    }
}
