//! `dusk-render render`: one frame (or one tile of it) to PNG or EXR.

use std::path::{Path, PathBuf};
use std::time::Instant;

use dusk_renderer::film::{self, Format, OutputError};
use dusk_renderer::scene::{Scene, SceneError};
use dusk_renderer::{PrepareError, PreparedScene, RayStats, Rect, RenderError};
use indicatif::{ProgressBar, ProgressStyle};

use crate::args::{RenderArgs, Size};

#[derive(Debug, thiserror::Error)]
pub enum CliError {
    #[error("{}", scene_message(file, source))]
    Scene {
        file: PathBuf,
        #[source]
        source: SceneError,
    },
    #[error("command line: {0}")]
    Override(#[source] SceneError),
    #[error("{}: {source}", file.display())]
    Prepare {
        file: PathBuf,
        #[source]
        source: PrepareError,
    },
    #[error(transparent)]
    Render(#[from] RenderError),
    #[error(transparent)]
    Output(#[from] OutputError),
    #[error("cannot start {0} worker threads: {1}")]
    Threads(usize, String),
    #[error("--set {0}: {1}")]
    BadSet(String, String),
    #[error("--size {0}x{1}: each side must be in 1..=16384")]
    BadSize(u32, u32),
    #[error("{0}")]
    Frames(#[from] dusk_renderer::anim::FrameListError),
    #[error("{}: {message}", file.display())]
    Animation { file: PathBuf, message: String },
    #[error(
        "{}: --format {format} writes .{extension} files; name it .{extension} \
         (dusk-render writes PNG, 16-bit PNG with --format png16, or OpenEXR with --format exr)",
        file.display()
    )]
    Extension {
        file: PathBuf,
        format: &'static str,
        extension: &'static str,
    },
}

/// A scene error prefixed with its file, unless it already names it (a
/// file that cannot be read).
fn scene_message(file: &Path, source: &SceneError) -> String {
    match source {
        SceneError::Read { .. } => source.to_string(),
        _ => format!("{}: {source}", file.display()),
    }
}

/// Checks that `file` is named for the `format` it will hold: `-o x.jpg`
/// must not quietly write PNG bytes.
pub fn check_extension(file: &Path, format: Format) -> Result<(), CliError> {
    let extension = file.extension().and_then(|e| e.to_str()).unwrap_or("");
    if extension.eq_ignore_ascii_case(format.extension()) {
        return Ok(());
    }
    Err(CliError::Extension {
        file: file.to_path_buf(),
        format: format.name(),
        extension: format.extension(),
    })
}

/// What a `--size` of another aspect ratio than the scene's does to the
/// view, if it differs by more than 1%: the camera keeps its vertical field
/// of view, so a wider frame shows more at the sides and a narrower one
/// crops them.
pub fn aspect_note(scene: (u32, u32), size: (u32, u32)) -> Option<String> {
    let ratio = |(w, h): (u32, u32)| f64::from(w) / f64::from(h.max(1));
    let (from, to) = (ratio(scene), ratio(size));
    if (to / from - 1.0).abs() <= 0.01 {
        return None;
    }
    let (shape, effect) = if to > from {
        ("wider", "the view widens at the sides")
    } else {
        ("narrower", "the sides are cropped")
    };
    Some(format!(
        "--size {}x{} ({to:.2}:1) is {shape} than the scene's {}x{} ({from:.2}:1): \
         the vertical field of view is kept, so {effect}",
        size.0, size.1, scene.0, scene.1
    ))
}

/// Loads a scene with the command line's overrides applied and checked.
pub fn load_scene(
    file: &Path,
    sets: &[String],
    size: Option<Size>,
    aa: Option<u32>,
) -> Result<Scene, CliError> {
    let mut scene = crate::overrides::load_with(file, sets)?;
    if let Some(size) = size {
        if let Some(note) = aspect_note(
            (scene.render.width, scene.render.height),
            (size.width, size.height),
        ) {
            eprintln!("dusk-render: note: {note}");
        }
        scene.render.width = size.width;
        scene.render.height = size.height;
    }
    if let Some(aa) = aa {
        scene.render.aa = aa;
    }
    scene.validate().map_err(CliError::Override)?;
    Ok(scene)
}

/// Prepares a scene for rendering, printing its warnings.
pub fn prepare(file: &Path, scene: &Scene) -> Result<PreparedScene, CliError> {
    let prepared = PreparedScene::new(scene).map_err(|source| CliError::Prepare {
        file: file.to_path_buf(),
        source,
    })?;
    for warning in &prepared.warnings {
        eprintln!("dusk-render: warning: {warning}");
    }
    Ok(prepared)
}

/// A progress bar on a terminal (hidden when quiet or not a terminal).
pub fn progress_bar(total: u64, quiet: bool) -> ProgressBar {
    let bar = if quiet {
        ProgressBar::hidden()
    } else {
        ProgressBar::new(total)
    };
    bar.set_style(
        ProgressStyle::with_template("{bar:40} {percent:>3}% {elapsed_precise} eta {eta} {msg}")
            .expect("static template"),
    );
    bar
}

pub fn run(args: &RenderArgs) -> Result<(), CliError> {
    check_extension(&args.output, args.format)?;
    if let Some(hdr) = &args.hdr {
        check_extension(hdr, Format::Exr)?;
    }
    let scene = load_scene(&args.scene, &args.sets, args.size, args.aa)?;
    let time = args.time.unwrap_or_else(|| scene.default_time());

    let pool = thread_pool(args.threads)?;

    let started = Instant::now();
    let prepared = prepare(&args.scene, &scene)?;
    let rect = args.tile.map_or(prepared.frame_rect(), |t| {
        Rect::new(t.x, t.y, t.width, t.height)
    });

    let bar = progress_bar(rect.pixel_count() as u64, args.quiet);
    let tile = pool.install(|| prepared.render_tile(time, rect, &|n| bar.inc(n)))?;
    bar.finish_and_clear();
    let bytes = pool.install(|| tile.encode(args.format, &prepared))?;
    let wall = started.elapsed().as_secs_f64();

    film::write_file(&args.output, &bytes)?;
    if let Some(hdr) = &args.hdr {
        film::write_file(hdr, &pool.install(|| tile.encode(Format::Exr, &prepared))?)?;
    }
    if tile.stats.non_finite > 0 {
        eprintln!(
            "dusk-render: warning: {} samples were NaN or infinite and were written as black (a renderer bug; please report the scene)",
            tile.stats.non_finite
        );
    }
    if !args.quiet {
        print_summary(args, rect, pool.current_num_threads(), wall, &tile.stats);
        out!("{}", error_line(&tile));
    }
    Ok(())
}

/// The Monte Carlo error estimate and the time it took, as one line.
pub fn error_line(tile: &dusk_renderer::Tile) -> String {
    let estimate = match tile.error.rmse() {
        Some(e) => format!(
            "estimated error {e:.3e} RMSE (linear radiance, {:.2} passes a pixel)",
            tile.stats.mean_passes()
        ),
        None => "no error estimate (render.passes is 1)".to_string(),
    };
    format!(
        "{estimate}; render {:.3} s wall, {:.3} s CPU",
        tile.wall_seconds, tile.cpu_seconds
    )
}

/// A rayon pool of `threads` workers (all cores when `None`).
pub fn thread_pool(threads: Option<usize>) -> Result<rayon::ThreadPool, CliError> {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads.unwrap_or(0))
        .build()
        .map_err(|e| CliError::Threads(threads.unwrap_or(0), e.to_string()))
}

fn print_summary(args: &RenderArgs, rect: Rect, threads: usize, wall: f64, s: &RayStats) {
    out!(
        "wrote {} ({}×{}) in {:.3} s on {} threads: {:.2} Mrays/s",
        args.output.display(),
        rect.width,
        rect.height,
        wall,
        threads,
        s.total_rays() as f64 / wall / 1e6
    );
    out!("{}", s.summary());
}

#[cfg(test)]
mod tests {
    use super::aspect_note;

    #[test]
    fn a_size_of_another_shape_says_what_it_does_to_the_view() {
        assert_eq!(aspect_note((256, 256), (512, 512)), None);
        assert_eq!(aspect_note((1024, 1024), (1023, 1024)), None, "within 1%");
        let wide = aspect_note((256, 256), (64, 16)).unwrap();
        assert!(
            wide.contains("wider than the scene's 256x256") && wide.contains("widens"),
            "{wide}"
        );
        let narrow = aspect_note((320, 240), (100, 100)).unwrap();
        assert!(
            narrow.contains("narrower") && narrow.contains("cropped"),
            "{narrow}"
        );
    }
}
