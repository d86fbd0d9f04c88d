//! The render log a worker sends with each tile or failure, which the
//! coordinator keeps with the attempt (`dusk log`): the renderer's own
//! report of the tile (time, rays by kind, error estimate) and its
//! warnings, in a few lines a person reads. Nothing in it names a path on
//! this machine.

use std::fmt::Write;

use dusk_renderer::{Rect, Tile};

/// The longest log sent, bytes (the coordinator keeps up to 8 KiB).
pub const MAX_LOG: usize = 4000;

/// Who rendered: the first line of every log.
#[derive(Debug, Clone)]
pub struct Origin<'a> {
    pub worker: &'a str,
    pub build: &'a str,
    pub host: Option<&'a str>,
    pub threads: usize,
}

impl Origin<'_> {
    fn line(&self) -> String {
        let threads = match self.threads {
            1 => "1 thread".to_string(),
            n => format!("{n} threads"),
        };
        match self.host {
            Some(host) => format!("{} on {host} ({}, {threads})", self.worker, self.build),
            None => format!("{} ({}, {threads})", self.worker, self.build),
        }
    }
}

/// The log of a rendered tile of `frame`, whose time-dependent state was
/// prepared for an earlier tile if `reused`.
pub fn rendered(
    origin: &Origin<'_>,
    frame: u32,
    time: f64,
    tile: &Tile,
    reused: bool,
    warnings: &[String],
) -> String {
    let mut log = origin.line();
    let Rect {
        x,
        y,
        width,
        height,
    } = tile.rect;
    let preparing = if reused {
        "frame prepared for an earlier tile".to_string()
    } else {
        format!("{:.3} s preparing the frame", tile.prepare_seconds)
    };
    let _ = write!(
        log,
        "\nframe {frame} (time of day {time:.4}), tile {width}×{height} at ({x}, {y})\
         \nrendered in {:.3} s ({:.3} s of CPU, {preparing})\n{}",
        tile.wall_seconds,
        tile.cpu_seconds,
        tile.stats.summary()
    );
    match tile.error.rmse() {
        Some(rmse) => {
            let _ = write!(
                log,
                "\nerror estimate: RMSE {rmse:.3e} over {} pixels ({} passes)",
                tile.error.pixels, tile.error.passes
            );
        }
        None => log.push_str("\nerror estimate: none (one pass per pixel)"),
    }
    if tile.stats.non_finite > 0 {
        let _ = write!(
            log,
            "\nwarning: {} samples were NaN or infinite and were written as black (a renderer bug)",
            tile.stats.non_finite
        );
    }
    for warning in warnings {
        let _ = write!(log, "\nwarning: scene: {warning}");
    }
    capped(log)
}

/// The log of an attempt that failed with `message`.
pub fn failed(origin: &Origin<'_>, frame: u32, time: f64, message: &str) -> String {
    capped(format!(
        "{}\nframe {frame} (time of day {time:.4})\nfailed: {message}",
        origin.line()
    ))
}

fn capped(mut log: String) -> String {
    if log.len() > MAX_LOG {
        let mut end = MAX_LOG;
        while !log.is_char_boundary(end) {
            end -= 1;
        }
        log.truncate(end);
    }
    log
}

#[cfg(test)]
mod tests {
    use super::*;

    fn origin() -> Origin<'static> {
        Origin {
            worker: "w1",
            build: "dusk-renderer 0.1.0",
            host: Some("box"),
            threads: 1,
        }
    }

    #[test]
    fn a_failure_log_names_the_worker_and_the_frame() {
        let log = failed(&origin(), 7, 17.25, "scene: bad");
        assert_eq!(
            log,
            "w1 on box (dusk-renderer 0.1.0, 1 thread)\nframe 7 (time of day 17.2500)\nfailed: scene: bad"
        );
    }

    #[test]
    fn logs_are_capped_on_a_character_boundary() {
        let log = failed(&origin(), 0, 0.0, &"é".repeat(MAX_LOG));
        assert!(log.len() <= MAX_LOG && log.len() > MAX_LOG - 2);
    }
}
