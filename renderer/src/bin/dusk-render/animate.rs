//! `dusk-render animate`: a frame sequence, one file per frame (file number =
//! frame number) in the `--format`, and with `--hdr` an OpenEXR beside
//! each, under one progress bar.

use std::path::{Path, PathBuf};
use std::time::Instant;

use dusk_renderer::anim::FrameList;
use dusk_renderer::film::{self, Format};

use crate::args::AnimateArgs;
use crate::render::{CliError, check_extension, load_scene, prepare, progress_bar, thread_pool};

pub fn run(args: &AnimateArgs) -> Result<(), CliError> {
    let scene = load_scene(&args.scene, &args.sets, args.size, args.aa)?;
    let Some(animation) = scene.animation else {
        return Err(CliError::Animation {
            file: args.scene.clone(),
            message:
                "the scene has no `animation` block (startTimeOfDay, timeIncrement, numFrames)"
                    .into(),
        });
    };
    let frames = match &args.frames {
        Some(list) => FrameList::parse(list, animation.num_frames)?,
        None => FrameList((0..animation.num_frames).collect()),
    };
    let patterns = std::iter::once((&args.out, args.format))
        .chain(args.hdr.iter().map(|hdr| (hdr, Format::Exr)));
    for (pattern, format) in patterns {
        if !pattern.contains('%') {
            return Err(CliError::Animation {
                file: PathBuf::from(pattern),
                message: "the output pattern needs the frame number as %d or %0Nd".into(),
            });
        }
        check_extension(Path::new(pattern), format)?;
    }
    let pool = thread_pool(args.threads)?;
    let started = Instant::now();
    let prepared = prepare(&args.scene, &scene)?;
    let rect = prepared.frame_rect();
    let bar = progress_bar(
        rect.pixel_count() as u64 * frames.0.len() as u64,
        args.quiet,
    );
    let mut rays = 0u64;
    let mut shares = Vec::new();
    let mut errors = Vec::new();
    for &frame in &frames.0 {
        let time = scene.frame_time(frame);
        bar.set_message(format!("frame {frame} ({time:.4} h)"));
        let tile = pool.install(|| prepared.render_tile(time, rect, &|n| bar.inc(n)))?;
        rays += tile.stats.total_rays();
        shares.push(tile.prepare_seconds / tile.wall_seconds.max(1e-9));
        if let Some(e) = tile.error.rmse() {
            errors.push(e);
        }
        if !args.quiet {
            let line = format!("frame {frame}: {}", crate::render::error_line(&tile));
            if bar.is_hidden() {
                out!("{line}");
            } else {
                bar.println(line);
            }
        }
        let outputs = std::iter::once((&args.out, args.format))
            .chain(args.hdr.iter().map(|hdr| (hdr, Format::Exr)));
        for (pattern, format) in outputs {
            let bytes = pool.install(|| tile.encode(format, &prepared))?;
            write_frame(&PathBuf::from(frame_file(pattern, frame)), &bytes)?;
        }
    }
    bar.finish_and_clear();
    if !args.quiet && !errors.is_empty() {
        errors.sort_by(f64::total_cmp);
        out!(
            "estimated error per frame (RMSE, linear): min {:.3e}, median {:.3e}, max {:.3e}",
            errors[0],
            errors[errors.len() / 2],
            errors[errors.len() - 1]
        );
    }
    if !args.quiet {
        let wall = started.elapsed().as_secs_f64();
        out!(
            "wrote {} frames ({}×{}) to {} in {wall:.2} s: {:.3} s per frame, {:.2} Mrays/s",
            frames.0.len(),
            rect.width,
            rect.height,
            args.out,
            wall / frames.0.len() as f64,
            rays as f64 / wall / 1e6
        );
        shares.sort_by(f64::total_cmp);
        out!(
            "per-frame preparation (placing animated instances, the sun): median {:.2}% of a frame's time{}",
            100.0 * shares[shares.len() / 2],
            if prepared.is_animated() {
                ""
            } else {
                " (static scene: one geometry for all frames)"
            }
        );
    }
    Ok(())
}

/// Writes a frame's file, creating its folder.
fn write_frame(file: &std::path::Path, bytes: &[u8]) -> Result<(), CliError> {
    if let Some(dir) = file.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|source| {
            CliError::Output(film::OutputError::Write {
                file: dir.to_path_buf(),
                source,
            })
        })?;
    }
    Ok(film::write_file(file, bytes)?)
}

/// The pattern with its first `%d` or `%0Nd` replaced by `frame`.
fn frame_file(pattern: &str, frame: u32) -> String {
    let Some(start) = pattern.find('%') else {
        return pattern.to_string();
    };
    let rest = &pattern[start + 1..];
    let digits: String = rest.chars().take_while(char::is_ascii_digit).collect();
    let after = &rest[digits.len()..];
    let Some(after) = after.strip_prefix('d') else {
        return pattern.to_string();
    };
    let width: usize = digits.trim_start_matches('0').parse().unwrap_or(0);
    format!("{}{frame:0width$}{after}", &pattern[..start])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frame_numbers_fill_the_pattern() {
        assert_eq!(frame_file("out/%04d.png", 7), "out/0007.png");
        assert_eq!(frame_file("final/%d.png", 123), "final/123.png");
        assert_eq!(frame_file("f%3d.png", 5), "f005.png");
        assert_eq!(frame_file("f%04d.png", 12345), "f12345.png");
    }
}
