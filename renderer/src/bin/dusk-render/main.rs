//! `dusk-render`: render dusk scenes on this machine.
//!
//! ```text
//! dusk-render [render] SCENE.json -o OUT.png [--format png|png16|exr] [--time T]
//!             [--size WxH] [--aa N] [--threads N] [--tile X,Y,W,H] [--hdr OUT.exr]
//!             [--set PATH=JSON] [--quiet]
//! dusk-render sky -o SKY.exr [--time T] [--size WxH] [--scene SCENE.json]
//! dusk-render sky-convergence [--csv OUT.csv] [--reference-steps N]
//! dusk-render fog-convergence [--csv OUT.csv] [--reference-steps N]
//! dusk-render animate SCENE.json -o/--out DIR/%04d.png [--format png|png16|exr]
//!             [--hdr DIR/%04d.exr] [--frames LIST] [--size WxH] [--aa N]
//! dusk-render explain SCENE.json
//! dusk-render convergence SCENE.json [--size WxH] [--csv OUT.csv]
//!     [--targets E,E,... --frame N --aa N,N --min-passes N --max-passes N]
//! ```
//!
//! `render` is the default subcommand, so `dusk-render scene.json -o a.png`
//! works as is.

/// `println!` for the command's output, which stops quietly when standard
/// output is closed (`dusk-render ... | head`) instead of panicking.
macro_rules! out {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stdout(), $($arg)*);
    }};
}

mod adaptive_convergence;
mod animate;
mod args;
mod convergence;
mod fog_convergence;
mod overrides;
mod render;
mod sample_convergence;
mod sky;

use std::process::ExitCode;

use clap::Parser;

use args::{Cli, Command};

/// `dusk-render explain`: the render plan of a scene.
fn explain(args: &args::ExplainArgs) -> Result<(), render::CliError> {
    let scene = render::load_scene(&args.scene, &args.sets, None, None)?;
    let prepared = render::prepare(&args.scene, &scene)?;
    out!("{}", dusk_renderer::RenderPlan::of(&prepared));
    Ok(())
}

fn main() -> ExitCode {
    let given: Vec<std::ffi::OsString> = std::env::args_os().collect();
    if let Some(meant) = args::mistyped_subcommand(&given) {
        let typed = given[1].to_string_lossy();
        eprintln!(
            "dusk-render: error: unknown command {typed:?}: did you mean {meant:?}? \
             (a scene is a file such as scene.json)"
        );
        return ExitCode::from(2);
    }
    let cli = Cli::parse_from(args::with_default_subcommand(given));
    let result = match cli.command {
        Command::Render(args) => render::run(&args),
        Command::Sky(args) => sky::run(&args),
        Command::SkyConvergence(args) => convergence::run(&args),
        Command::FogConvergence(args) => fog_convergence::run(&args),
        Command::Animate(args) => animate::run(&args),
        Command::Explain(args) => explain(&args),
        Command::Convergence(args) => sample_convergence::run(&args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(err) => {
            eprintln!("dusk-render: error: {}", one_line(&err));
            ExitCode::FAILURE
        }
    }
}

/// An error and its causes on one line: each cause whose text the message
/// so far already holds is left out (most messages quote their source), the
/// others are appended after a colon.
fn one_line(err: &dyn std::error::Error) -> String {
    let mut line = err.to_string();
    let mut source = err.source();
    while let Some(cause) = source {
        let text = cause.to_string();
        if !line.contains(&text) {
            line = format!("{line}: {text}");
        }
        source = cause.source();
    }
    line
}

#[cfg(test)]
mod tests {
    use super::one_line;

    #[derive(Debug, thiserror::Error)]
    #[error("cannot read scene x.json: {0}")]
    struct Read(#[source] std::io::Error);

    #[derive(Debug, thiserror::Error)]
    #[error("x.json: {0}")]
    struct Outer(#[source] Read);

    #[derive(Debug, thiserror::Error)]
    #[error("rendering failed")]
    struct Quiet(#[source] std::io::Error);

    #[test]
    fn causes_already_quoted_are_not_repeated() {
        let io = || std::io::Error::new(std::io::ErrorKind::NotFound, "no such file");
        assert_eq!(
            one_line(&Outer(Read(io()))),
            "x.json: cannot read scene x.json: no such file"
        );
        assert_eq!(one_line(&Quiet(io())), "rendering failed: no such file");
    }
}
