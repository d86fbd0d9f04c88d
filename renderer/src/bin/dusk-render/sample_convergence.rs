//! `dusk-render convergence`: a scene at increasing sample counts against
//! a high-sample reference, with the seconds each took, the true RMSE and
//! the renderer's own error estimate (does the estimate track the truth?).

use std::fmt::Write as _;

use dusk_renderer::scene::Scene;
use dusk_renderer::{PreparedScene, Tile};

use crate::args::SampleConvergenceArgs;
use crate::render::{CliError, load_scene, prepare, thread_pool};

/// (aa, glossySamples) settings, in increasing cost.
const SETTINGS: [(u32, u32); 6] = [(1, 1), (2, 2), (3, 4), (4, 8), (6, 16), (8, 32)];
/// The reference: 12×12 samples, 4 passes, 32 glossy rays.
const REFERENCE: (u32, u32, u32) = (12, 4, 32);

pub fn run(args: &SampleConvergenceArgs) -> Result<(), CliError> {
    if !args.targets.is_empty() {
        return crate::adaptive_convergence::run(args);
    }
    let base = load_scene(&args.scene, &[], Some(args.size), None)?;
    let pool = thread_pool(args.threads)?;
    let render = |aa: u32, passes: u32, glossy: u32| -> Result<Tile, CliError> {
        let mut s: Scene = base.clone();
        s.render.aa = aa;
        s.render.passes = passes;
        s.render.glossy_samples = glossy;
        s.validate().map_err(CliError::Override)?;
        let p: PreparedScene = prepare(&args.scene, &s)?;
        Ok(pool.install(|| p.render_tile(s.default_time(), p.frame_rect(), &|_| {}))?)
    };
    eprintln!(
        "rendering the reference ({}×{} samples, {} passes, {} glossy rays)...",
        REFERENCE.0, REFERENCE.0, REFERENCE.1, REFERENCE.2
    );
    let reference = render(REFERENCE.0, REFERENCE.1, REFERENCE.2)?;
    let mut csv = String::from(
        "aa,glossy_samples,passes,samples_per_pixel,seconds,true_rmse,estimated_rmse\n",
    );
    out!(
        "| aa | glossySamples | samples/pixel | seconds | true RMSE | estimated | estimated / true |"
    );
    out!("|---|---|---|---|---|---|---|");
    for (aa, glossy) in SETTINGS {
        let tile = render(aa, 2, glossy)?;
        let truth = dusk_renderer::estimate::rmse(&tile.pixels, &reference.pixels);
        let estimate = tile.error.rmse().unwrap_or(0.0);
        let spp = tile.stats.primary / tile.pixels.len() as u64;
        out!(
            "| {aa} | {glossy} | {spp} | {:.3} | {truth:.3e} | {estimate:.3e} | {:.2} |",
            tile.wall_seconds,
            estimate / truth
        );
        let _ = writeln!(
            csv,
            "{aa},{glossy},2,{spp},{:.4},{truth:.6e},{estimate:.6e}",
            tile.wall_seconds
        );
    }
    out!(
        "reference's own estimated error: {:.3e}",
        reference.error.rmse().unwrap_or(0.0)
    );
    if let Some(file) = &args.csv {
        std::fs::write(file, csv)
            .map_err(|source| crate::convergence::write_error(file, source))?;
        out!("wrote {}", file.display());
    }
    Ok(())
}
