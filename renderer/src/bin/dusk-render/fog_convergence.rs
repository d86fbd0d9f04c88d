//! `dusk-render fog-convergence`: error against run time of the fog
//! integral at each view-step count (see `dusk_renderer::sky::fog_study`),
//! the figures behind the default `sky.fogSamples` in ACCURACY.md.

use std::fmt::Write as _;

use dusk_renderer::sky::fog_study;
use dusk_renderer::sky::{Atmosphere, Method};

use crate::args::FogConvergenceArgs;
use crate::convergence::write_error;
use crate::render::{CliError, thread_pool};

const STEPS: [u32; 7] = [1, 2, 4, 8, 16, 32, 64];

pub fn run(args: &FogConvergenceArgs) -> Result<(), CliError> {
    let atm = Atmosphere::new(1.0, 0.76, 20.0);
    let pool = thread_pool(args.threads)?;
    let paths = fog_study::paths();
    eprintln!(
        "{} paths × 7 suns; computing the reference ({} steps)...",
        paths.len(),
        args.reference_steps
    );
    let truth = pool.install(|| fog_study::reference(&atm, args.reference_steps, &paths));
    let half = pool.install(|| fog_study::reference(&atm, args.reference_steps / 2, &paths));
    let check = fog_study::errors(&half, &truth);
    let mut csv = String::from(
        "method,view,ns_per_eval,max_rel_inscatter_day,p95_rel_inscatter_twilight,max_rel_inscatter_twilight,max_abs_transmittance\n",
    );
    out!(
        "| method | steps | ns/eval | max rel. in-scatter, day | p95 twilight | max twilight | max abs. transmittance |"
    );
    out!("|---|---|---|---|---|---|---|");
    let mut row = |name: &str, steps: u32, ns: f64, e: fog_study::FogErrors| {
        out!(
            "| {name} | {steps} | {ns:.0} | {:.2e} | {:.2e} | {:.2e} | {:.2e} |",
            e.max_inscatter_day,
            e.p95_inscatter_twilight,
            e.max_inscatter_twilight,
            e.max_transmittance
        );
        let _ = writeln!(
            csv,
            "{name},{steps},{ns:.1},{:e},{:e},{:e},{:e}",
            e.max_inscatter_day,
            e.p95_inscatter_twilight,
            e.max_inscatter_twilight,
            e.max_transmittance
        );
    };
    for steps in STEPS {
        let (fogs, ns) = fog_study::evaluate(&atm, Method::Table { view: steps }, &paths);
        row("table", steps, ns, fog_study::errors(&fogs, &truth));
    }
    let (fogs, ns, build) = pool.install(|| fog_study::evaluate_table(&atm, &paths));
    eprintln!(
        "aerial-perspective table: {:.1} ms to build per sun",
        build * 1e3
    );
    row("aerial table", 0, ns, fog_study::errors(&fogs, &truth));
    row("reference/2", args.reference_steps / 2, f64::NAN, check);
    if let Some(dir) = args.csv.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|source| write_error(&args.csv, source))?;
    }
    std::fs::write(&args.csv, csv).map_err(|source| write_error(&args.csv, source))?;
    eprintln!("wrote {}", args.csv.display());
    Ok(())
}
