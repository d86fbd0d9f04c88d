//! Command-line arguments.

use std::ffi::OsString;
use std::path::PathBuf;
use std::str::FromStr;

use clap::{Args, Parser, Subcommand};
use dusk_renderer::film::Format;

#[derive(Debug, Parser)]
#[command(
    name = "dusk-render",
    version,
    about = "Render dusk scenes on this machine"
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Render one frame of a scene to PNG or EXR (the default subcommand).
    Render(RenderArgs),
    /// Export the sky alone as an equirectangular linear HDR map (OpenEXR)
    /// and a tone-mapped PNG beside it.
    Sky(SkyArgs),
    /// Measure the sky integrators' error against their run time.
    SkyConvergence(ConvergenceArgs),
    /// Measure the fog integral's error against its run time by view steps.
    FogConvergence(FogConvergenceArgs),
    /// Render an animation's frames to numbered files.
    Animate(AnimateArgs),
    /// Print what rendering the scene will and will not do.
    Explain(ExplainArgs),
    /// Render at increasing sample counts against a high-sample reference:
    /// seconds, true error and estimated error.
    Convergence(SampleConvergenceArgs),
}

const SUBCOMMANDS: &[&str] = &[
    "render",
    "sky",
    "sky-convergence",
    "fog-convergence",
    "animate",
    "explain",
    "convergence",
    "help",
];

/// Inserts `render` when the first argument is not a subcommand or a
/// top-level flag, so that `dusk-render scene.json -o out.png` works.
pub fn with_default_subcommand(args: impl IntoIterator<Item = OsString>) -> Vec<OsString> {
    let mut args: Vec<OsString> = args.into_iter().collect();
    let first = args.get(1).and_then(|a| a.to_str()).unwrap_or("");
    let top_level_flag = matches!(first, "-h" | "--help" | "-V" | "--version");
    if args.len() > 1 && !SUBCOMMANDS.contains(&first) && !top_level_flag {
        args.insert(1, "render".into());
    }
    args
}

/// The subcommand the first argument was probably meant as, when it is
/// none, is no file, looks like no path and is within two edits of one
/// (`animat` → `animate`): without this, it would be taken as a scene.
pub fn mistyped_subcommand(args: &[OsString]) -> Option<&'static str> {
    let first = args.get(1)?.to_str()?;
    let looks_like_a_path = first.contains(['.', '/']) || first.starts_with('-');
    if SUBCOMMANDS.contains(&first) || looks_like_a_path || std::path::Path::new(first).exists() {
        return None;
    }
    SUBCOMMANDS
        .iter()
        .map(|&name| (edit_distance(first, name), name))
        .filter(|&(d, _)| d <= 2)
        .min()
        .map(|(_, name)| name)
}

/// Levenshtein distance, by characters.
fn edit_distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut row: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut diagonal = row[0];
        row[0] = i + 1;
        for (j, &cb) in b.iter().enumerate() {
            let above = row[j + 1];
            row[j + 1] = (above + 1)
                .min(row[j] + 1)
                .min(diagonal + usize::from(ca != cb));
            diagonal = above;
        }
    }
    row[b.len()]
}

#[derive(Debug, Args)]
pub struct RenderArgs {
    /// The scene file (JSON; see scenes/README.md).
    pub scene: PathBuf,
    /// Where to write the frame, in the --format.
    #[arg(short, long, visible_alias = "out")]
    pub output: PathBuf,
    /// The output's format: png (8-bit sRGB after the tone curve), png16
    /// (16-bit, the same curve) or exr (linear radiance, 32-bit float).
    #[arg(long, value_name = "FORMAT", default_value = "png")]
    pub format: Format,
    /// Frame time in hours of the day [default: the scene's, else 12].
    #[arg(long)]
    pub time: Option<f64>,
    /// Override the image size, as WIDTHxHEIGHT.
    #[arg(long, value_name = "WxH")]
    pub size: Option<Size>,
    /// Override the anti-aliasing grid size n (n×n samples; 1 is off).
    #[arg(long, value_name = "N")]
    pub aa: Option<u32>,
    /// Worker threads [default: all cores].
    #[arg(long, value_name = "N")]
    pub threads: Option<usize>,
    /// Render only this rectangle of the frame, written as a W×H PNG.
    #[arg(long, value_name = "X,Y,W,H")]
    pub tile: Option<TileArg>,
    /// Also write the linear (not tone-mapped) radiance as OpenEXR.
    #[arg(long, value_name = "OUT.exr")]
    pub hdr: Option<PathBuf>,
    /// Override any scene value, as PATH=JSON (e.g. `sky.fog=false`,
    /// `render.maxDepth=2`); may be repeated. Applied before validation.
    #[arg(long = "set", value_name = "PATH=JSON")]
    pub sets: Vec<String>,
    /// No progress bar and no summary.
    #[arg(short, long)]
    pub quiet: bool,
}

#[derive(Debug, Args)]
pub struct SkyArgs {
    /// Where to write the OpenEXR map; the PNG goes beside it.
    #[arg(short, long, visible_alias = "out")]
    pub output: PathBuf,
    /// Time of day in hours [default: the scene's sky.timeOfDay, else 12].
    #[arg(long)]
    pub time: Option<f64>,
    /// Map size, as WIDTHxHEIGHT (2:1 for a full sphere).
    #[arg(long, value_name = "WxH", default_value = "1024x512")]
    pub size: Size,
    /// Take the sky settings (and tone mapping) from this scene.
    #[arg(long)]
    pub scene: Option<PathBuf>,
    /// Worker threads [default: all cores].
    #[arg(long, value_name = "N")]
    pub threads: Option<usize>,
}

#[derive(Debug, Args)]
pub struct SampleConvergenceArgs {
    /// The scene file.
    pub scene: PathBuf,
    /// Image size for every render.
    #[arg(long, value_name = "WxH", default_value = "128x72")]
    pub size: Size,
    /// Where to write the table as CSV.
    #[arg(long)]
    pub csv: Option<PathBuf>,
    /// Worker threads [default: all cores].
    #[arg(long, value_name = "N")]
    pub threads: Option<usize>,
    /// Adaptive study: relative error targets (render.targetError) to run,
    /// e.g. 0.1,0.05,0.02, beside fixed pass counts, against a reference
    /// of another seed. Without it, the glossy/lens sample-count table.
    #[arg(long, value_name = "E,E,...", value_delimiter = ',')]
    pub targets: Vec<f64>,
    /// Adaptive study: the animation frame to render [default: the scene's time].
    #[arg(long, value_name = "N")]
    pub frame: Option<u32>,
    /// Adaptive study: anti-aliasing grid sizes of the fixed runs.
    #[arg(
        long,
        value_name = "N,N,...",
        value_delimiter = ',',
        default_value = "2,3"
    )]
    pub aa: Vec<u32>,
    /// Adaptive study: fixed runs take 1..=N passes.
    #[arg(long, value_name = "N", default_value_t = 6)]
    pub fixed_passes: u32,
    /// Adaptive study: the adaptive settings, each AAxMIN-MAX (grid size,
    /// render.minPasses, render.maxPasses), each run at every target.
    #[arg(
        long,
        value_name = "AAxMIN-MAX,...",
        value_delimiter = ',',
        default_value = "3x2-8"
    )]
    pub adaptive: Vec<String>,
    /// Adaptive study: the reference's grid size and passes.
    #[arg(long, value_name = "AAxPASSES", default_value = "6x8")]
    pub reference: String,
}

#[derive(Debug, Args)]
pub struct ExplainArgs {
    /// The scene file.
    pub scene: PathBuf,
    /// Override any scene value, as PATH=JSON; may be repeated.
    #[arg(long = "set", value_name = "PATH=JSON")]
    pub sets: Vec<String>,
}

#[derive(Debug, Args)]
pub struct AnimateArgs {
    /// The scene file; it must have an `animation` block.
    pub scene: PathBuf,
    /// Output file pattern with the frame number as %d or %0Nd, e.g.
    /// out/%04d.png.
    #[arg(short = 'o', long, visible_alias = "output", value_name = "PATTERN")]
    pub out: String,
    /// The frames' format: png, png16 or exr (as `render --format`).
    #[arg(long, value_name = "FORMAT", default_value = "png")]
    pub format: Format,
    /// Also write each frame's linear radiance as OpenEXR, to this
    /// pattern (e.g. out/%04d.exr).
    #[arg(long, value_name = "PATTERN")]
    pub hdr: Option<String>,
    /// Frames to render, e.g. 0-509, 0-509x10, 3,5-10 [default: all].
    #[arg(long, value_name = "LIST")]
    pub frames: Option<String>,
    /// Override the image size, as WIDTHxHEIGHT.
    #[arg(long, value_name = "WxH")]
    pub size: Option<Size>,
    /// Override the anti-aliasing grid size n.
    #[arg(long, value_name = "N")]
    pub aa: Option<u32>,
    /// Override any scene value, as PATH=JSON; may be repeated.
    #[arg(long = "set", value_name = "PATH=JSON")]
    pub sets: Vec<String>,
    /// Worker threads [default: all cores].
    #[arg(long, value_name = "N")]
    pub threads: Option<usize>,
    /// No progress bar and no summary.
    #[arg(short, long)]
    pub quiet: bool,
}

#[derive(Debug, Args)]
pub struct FogConvergenceArgs {
    /// Where to write the table as CSV.
    #[arg(long, default_value = "out/fog_convergence.csv")]
    pub csv: PathBuf,
    /// View steps of the converged reference.
    #[arg(long, default_value_t = 4096)]
    pub reference_steps: u32,
    /// Worker threads for the reference [default: all cores]; settings are
    /// always timed on one.
    #[arg(long, value_name = "N")]
    pub threads: Option<usize>,
}

#[derive(Debug, Args)]
pub struct ConvergenceArgs {
    /// Where to write the table as CSV.
    #[arg(long, default_value = "out/sky_convergence.csv")]
    pub csv: PathBuf,
    /// View steps of the converged reference.
    #[arg(long, default_value_t = 2048)]
    pub reference_steps: u32,
    /// Worker threads for the reference [default: all cores]; methods are
    /// always timed on one.
    #[arg(long, value_name = "N")]
    pub threads: Option<usize>,
}

/// An image size `WxH`.
#[derive(Debug, Clone, Copy)]
pub struct Size {
    pub width: u32,
    pub height: u32,
}

impl FromStr for Size {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let (w, h) = s
            .split_once(['x', 'X'])
            .ok_or_else(|| format!("expected WIDTHxHEIGHT, got {s:?}"))?;
        let parse = |v: &str| {
            v.trim()
                .parse::<u32>()
                .map_err(|e| format!("bad number {v:?} in size {s:?}: {e}"))
        };
        Ok(Self {
            width: parse(w)?,
            height: parse(h)?,
        })
    }
}

/// A tile `X,Y,W,H`.
#[derive(Debug, Clone, Copy)]
pub struct TileArg {
    pub x: u32,
    pub y: u32,
    pub width: u32,
    pub height: u32,
}

impl FromStr for TileArg {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let parts: Vec<&str> = s.split(',').collect();
        let [x, y, w, h] = parts[..] else {
            return Err(format!("expected X,Y,W,H, got {s:?}"));
        };
        let parse = |v: &str| {
            v.trim()
                .parse::<u32>()
                .map_err(|e| format!("bad number {v:?} in tile {s:?}: {e}"))
        };
        Ok(Self {
            x: parse(x)?,
            y: parse(y)?,
            width: parse(w)?,
            height: parse(h)?,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn os(args: &[&str]) -> Vec<OsString> {
        args.iter().map(OsString::from).collect()
    }

    #[test]
    fn render_is_the_default_subcommand() {
        let a = with_default_subcommand(os(&["dusk-render", "s.json", "-o", "a.png"]));
        assert_eq!(a[1], "render");
        let a = with_default_subcommand(os(&["dusk-render", "render", "s.json"]));
        assert_eq!(a[1], "render");
        assert_eq!(a.len(), 3);
        let a = with_default_subcommand(os(&["dusk-render", "--help"]));
        assert_eq!(a[1], "--help");
    }

    #[test]
    fn formats_parse() {
        let cli = Cli::parse_from(with_default_subcommand(os(&[
            "dusk-render",
            "s.json",
            "-o",
            "a.exr",
            "--format",
            "exr",
        ])));
        let Command::Render(args) = cli.command else {
            panic!("not render")
        };
        assert_eq!(args.format, Format::Exr);
        let cli = Cli::try_parse_from(os(&["dusk-render", "animate", "s.json", "--out", "%d.png"]));
        let Command::Animate(args) = cli.unwrap().command else {
            panic!("not animate")
        };
        assert_eq!(args.format, Format::Png);
        assert!(
            Cli::try_parse_from(os(&[
                "dusk-render",
                "render",
                "s.json",
                "-o",
                "a",
                "--format",
                "tif"
            ]))
            .is_err()
        );
    }

    #[test]
    fn sizes_and_tiles_parse() {
        let s: Size = "640x480".parse().unwrap();
        assert_eq!((s.width, s.height), (640, 480));
        assert!("640".parse::<Size>().is_err());
        assert!("axb".parse::<Size>().is_err());
        let t: TileArg = "1,2,3,4".parse().unwrap();
        assert_eq!((t.x, t.y, t.width, t.height), (1, 2, 3, 4));
        assert!("1,2,3".parse::<TileArg>().is_err());
    }
}
