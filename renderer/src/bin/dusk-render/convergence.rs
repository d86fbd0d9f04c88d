//! `dusk-render sky-convergence`: error against run time of the sky
//! integrators (see `dusk_renderer::sky::study`), printed as a table and
//! written as CSV; `renderer/benches/plot_convergence.py` plots the CSV.

use std::fmt::Write as _;

use dusk_renderer::sky::study::{self, SUN_ELEVATIONS};
use dusk_renderer::sky::{
    Atmosphere, Method, PLANET_RADIUS, SkyViewTable, optical_depth_to_top, sunlight,
};
use glam::DVec3;

use crate::args::ConvergenceArgs;
use crate::render::{CliError, thread_pool};

/// The settings measured: the seed's method at its sample pairs and the
/// table method at the same view counts.
const SETTINGS: [Method; 11] = [
    Method::Seed { view: 4, light: 8 },
    Method::Seed { view: 8, light: 16 },
    Method::Seed {
        view: 16,
        light: 32,
    },
    Method::Seed {
        view: 32,
        light: 64,
    },
    Method::Seed {
        view: 64,
        light: 128,
    },
    Method::Table { view: 4 },
    Method::Table { view: 8 },
    Method::Table { view: 16 },
    Method::Table { view: 32 },
    Method::Table { view: 64 },
    Method::Table { view: 128 },
];

fn describe(m: Method) -> (&'static str, u32, u32) {
    match m {
        Method::Seed { view, light } => ("seed", view, light),
        Method::Table { view } => ("table", view, 0),
        Method::Reference { view } => ("reference", view, 0),
    }
}

pub fn run(args: &ConvergenceArgs) -> Result<(), CliError> {
    let atm = Atmosphere::new(1.0, 0.76, 20.0);
    let pool = thread_pool(args.threads)?;
    eprintln!(
        "computing the reference ({} view steps)...",
        args.reference_steps
    );
    let truth = pool.install(|| study::reference(&atm, args.reference_steps));
    let half = pool.install(|| study::reference(&atm, args.reference_steps / 2));
    let self_check = study::errors(&half, &truth);

    let mut csv = String::from(
        "method,view,light,ns_per_eval,mean_rel_lum,max_rel_lum_day,p95_rel_lum_twilight,max_rel_lum_twilight,max_chroma\n",
    );
    out!(
        "| method | view × light | ns/eval | mean rel. lum. | max rel. lum. (sun ≥ 3°) | p95 twilight | max twilight | max chroma |"
    );
    out!("|---|---|---|---|---|---|---|---|");
    for m in SETTINGS {
        // Three timed passes on one thread; the median time, the errors of the last.
        let mut times = Vec::new();
        let mut got = Vec::new();
        for _ in 0..3 {
            let (r, ns) = study::evaluate(&atm, m);
            times.push(ns);
            got = r;
        }
        times.sort_by(f64::total_cmp);
        let ns = times[1];
        let e = study::errors(&got, &truth);
        let (name, view, light) = describe(m);
        let samples = if light > 0 {
            format!("{view} × {light}")
        } else {
            format!("{view}")
        };
        out!(
            "| {name} | {samples} | {ns:.0} | {:.2e} | {:.2e} | {:.2e} | {:.2e} | {:.2e} |",
            e.mean,
            e.max_day,
            e.p95_twilight,
            e.max_twilight,
            e.max_chroma
        );
        let _ = writeln!(
            csv,
            "{name},{view},{light},{ns:.1},{:.6e},{:.6e},{:.6e},{:.6e},{:.6e}",
            e.mean, e.max_day, e.p95_twilight, e.max_twilight, e.max_chroma
        );
    }
    let run = pool.install(|| study::evaluate_view_table(&atm, Method::Table { view: 32 }));
    let ns = run.ns_per_lookup;
    let e = study::errors(&run.radiances, &truth);
    out!(
        "| sky-view table of table 32 | 192 × 108 | {ns:.0} (+ {:.0} ms per frame to build) | {:.2e} | {:.2e} | {:.2e} | {:.2e} | {:.2e} |",
        run.build_seconds * 1e3,
        e.mean,
        e.max_day,
        e.p95_twilight,
        e.max_twilight,
        e.max_chroma
    );
    let _ = writeln!(
        csv,
        "table+view,32,0,{ns:.1},{:.6e},{:.6e},{:.6e},{:.6e},{:.6e}",
        e.mean, e.max_day, e.p95_twilight, e.max_twilight, e.max_chroma
    );
    let direct: Vec<String> = SUN_ELEVATIONS
        .iter()
        .zip(&run.direct_cells)
        .map(|(e, &n)| {
            let share = 100.0 * n as f64 / SkyViewTable::CELLS as f64;
            format!("{e}°: {n} ({share:.1}%)")
        })
        .collect();
    out!(
        "sky-view cells integrated directly, by sun elevation: {}",
        direct.join(", ")
    );
    out!(
        "reference self-check ({} vs {} steps): mean {:.1e}, max (sun ≥ 3°) {:.1e}, max twilight {:.1e}",
        args.reference_steps / 2,
        args.reference_steps,
        self_check.mean,
        self_check.max_day,
        self_check.max_twilight
    );
    print_sunlight(&atm);
    if let Some(dir) = args.csv.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|source| write_error(&args.csv, source))?;
    }
    std::fs::write(&args.csv, csv).map_err(|source| write_error(&args.csv, source))?;
    out!("wrote {}", args.csv.display());
    Ok(())
}

pub fn write_error(file: &std::path::Path, source: std::io::Error) -> CliError {
    CliError::Output(dusk_renderer::film::OutputError::Write {
        file: file.to_path_buf(),
        source,
    })
}

/// The sun light's colour (default model) against a 64× finer quadrature
/// of the same transmittance.
fn print_sunlight(atm: &Atmosphere) {
    let mut worst: f64 = 0.0;
    for e in SUN_ELEVATIONS.iter().copied().filter(|e| *e >= 0.0) {
        let sun = study::sun_at(e);
        let got = sunlight(atm, sun, 0.0);
        let fine = fine_sunlight(atm, sun);
        for c in 0..3 {
            if fine[c] > 1e-9 {
                worst = worst.max((got[c] / fine[c] - 1.0).abs());
            }
        }
    }
    out!("sun light colour, max relative error per channel (sun 0° to 90°): {worst:.1e}");
}

fn fine_sunlight(atm: &Atmosphere, sun: DVec3) -> DVec3 {
    // Same formula as `sunlight`, with the optical depth integrated on a
    // grid 32× finer.
    let coarse = sunlight(atm, sun, 0.0);
    let mu = sun.y.max(0.0);
    let t_coarse = atm.transmittance(optical_depth_to_top(PLANET_RADIUS, mu));
    let t_fine = atm.transmittance(dusk_renderer::sky::optical_depth_to_top_with(
        PLANET_RADIUS,
        mu,
        4096,
    ));
    DVec3::new(
        coarse.x / t_coarse.x * t_fine.x,
        coarse.y / t_coarse.y * t_fine.y,
        coarse.z / t_coarse.z * t_fine.z,
    )
}
