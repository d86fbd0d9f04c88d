//! Entry points for fuzzing what the coordinator reads from the network.
//!
//! Everything a client or worker sends is untrusted: a job's body, a
//! frame list, an uploaded tile, a request's path and query. Each function
//! here takes arbitrary bytes through the code the server runs on them and
//! checks what must hold for any input: it may refuse the input, but it
//! never panics, hangs or allocates without bound, and what it accepts is
//! sound (a frame list sorted and bounded, a tile of the task's size, a job
//! whose stored scene a worker will accept).
//!
//! They live in the crate, not in the fuzz crate (`fuzz/`, cargo-fuzz on a
//! nightly toolchain), so that the fuzz targets and the stable test that
//! replays their committed corpora (`tests/fuzz_corpora.rs`) call the very
//! same function: a regression input is caught by `cargo test`.

mod api;

use dusk_renderer::anim::FrameList;
use dusk_renderer::film::Format;
use dusk_renderer::scene::{MAX_IMAGE_SIDE, Scene};

use crate::assembly::Canvas;
use crate::formats;
use crate::objects::is_sha256;
use crate::pixels::{Pixels, decode};
use crate::routes::body;
use crate::state::Settings;
use crate::store::bad_tag;
use crate::submit::{JobRequest, parse_frame_list, prepare_job};

pub use api::query_and_path;

/// Animation lengths a frame list is parsed against as a submission's
/// `frames` (a still, the cityscape's 510, the longest a scene may have).
const FRAME_COUNTS: [u32; 3] = [1, 510, 1_000_000];

/// A frame list (UTF-8 text) as `POST /v1/jobs/{id}/requeue` reads it
/// ([`parse_frame_list`] under the default limits) and as a submission's
/// `frames` is read for animations of [`FRAME_COUNTS`] frames: what is
/// accepted is sorted, without repeats, inside the animation and no longer
/// than the limit.
pub fn frame_list(data: &[u8]) {
    let Ok(list) = std::str::from_utf8(data) else {
        return;
    };
    let max_frames = Settings::default().jobs.max_frames;
    if let Ok(frames) = parse_frame_list(list, max_frames) {
        assert!(!frames.is_empty(), "{list:?}: an accepted list is empty");
        assert!(frames.len() <= max_frames, "{list:?}: over the limit");
        let bound = u32::try_from(max_frames)
            .unwrap_or(u32::MAX)
            .saturating_mul(10);
        check_frames(list, &frames, bound);
    }
    for count in FRAME_COUNTS {
        if let Ok(FrameList(frames)) = FrameList::parse(list, count) {
            assert!(!frames.is_empty(), "{list:?}: an accepted list is empty");
            check_frames(list, &frames, count);
        }
    }
}

/// `frames` is strictly increasing and below `count`.
fn check_frames(list: &str, frames: &[u32], count: u32) {
    assert!(
        frames.windows(2).all(|w| w[0] < w[1]),
        "{list:?}: frames not sorted or repeated"
    );
    if let Some(&last) = frames.last() {
        assert!(last < count, "{list:?}: frame {last} of {count}");
    }
}

/// A tile upload as the coordinator accepts it: byte 0 picks the job's
/// format ([`Format::ALL`], modulo), bytes 1 and 2 the task's width and
/// height less one, and the rest is the uploaded file, which goes through
/// [`decode`] (the PNG chunk walk, the size check, the capped decoder).
/// A tile accepted has the task's size in the job's format, and placed on
/// a frame and encoded by the renderer's encoder it decodes again to the
/// same pixels.
pub fn tile(data: &[u8]) {
    let [selector, w, h, file @ ..] = data else {
        return;
    };
    let format = Format::ALL[usize::from(*selector) % Format::ALL.len()];
    let (width, height) = (u32::from(*w) + 1, u32::from(*h) + 1);
    let Ok(pixels) = decode(format, file, width, height) else {
        return;
    };
    assert_eq!(pixels.format(), format, "a tile of another format");
    assert_eq!(
        values(&pixels),
        width as usize * height as usize * 3,
        "a tile of another size"
    );
    let mut canvas = Canvas::blank(format, width, height);
    canvas.place((1, 1), [0, 0, width, height], &pixels);
    let frame = canvas
        .encode()
        .unwrap_or_else(|e| panic!("an accepted tile's frame does not encode: {e}"));
    let again = decode(format, &frame, width, height)
        .unwrap_or_else(|e| panic!("the coordinator refuses its own frame: {e}"));
    assert!(again == pixels, "the frame's pixels differ from the tile's");
}

/// How many channel values `pixels` holds.
fn values(pixels: &Pixels) -> usize {
    match pixels {
        Pixels::Rgb8(v) => v.len(),
        Pixels::Rgb16(v) => v.len(),
        Pixels::Rgb32F(v) => v.len(),
    }
}

/// A `POST /v1/jobs` body as the route reads it: [`body::parse`] into a
/// [`JobRequest`], then [`prepare_job`] under the default limits, the EXR
/// tile-size check and the notification allowlist. A job prepared has
/// frames sorted, unique and inside its animation, a size the renderer
/// takes, tags a worker can match, and a stored scene that a worker's
/// [`Scene::from_json`] accepts again.
pub fn submission(data: &[u8]) {
    let Ok(request) = body::parse::<JobRequest>(data) else {
        return;
    };
    let settings = Settings::default();
    let Ok(prepared) = prepare_job(request, &settings.jobs, 0.0) else {
        return;
    };
    let job = &prepared.job;
    let scene = Scene::from_json(&job.scene)
        .unwrap_or_else(|e| panic!("a worker would refuse the stored scene: {e}"));
    let count = scene.animation.as_ref().map_or(1, |a| a.num_frames);
    let frames: Vec<u32> = job.frames.iter().map(|&(f, _)| f).collect();
    assert!(!frames.is_empty(), "a job of no frames");
    assert!(
        frames.len() <= settings.jobs.max_frames,
        "over the frame limit"
    );
    check_frames("frames", &frames, count);
    for &(frame, time) in &job.frames {
        assert!(time.is_finite(), "frame {frame} at time {time}");
    }
    assert!(
        (1..=MAX_IMAGE_SIDE).contains(&job.width) && (1..=MAX_IMAGE_SIDE).contains(&job.height),
        "a job of {}×{}",
        job.width,
        job.height
    );
    assert_eq!(
        (scene.render.width, scene.render.height),
        (job.width, job.height)
    );
    assert!(
        job.requires.windows(2).all(|w| w[0] < w[1]),
        "requires {:?}: not sorted or repeated",
        job.requires
    );
    for tag in formats::user_tags(&job.requires) {
        assert_eq!(bad_tag(&tag), None, "a required tag no worker can have");
    }
    assert_eq!(formats::of_requires(&job.requires), prepared.format);
    for asset in &prepared.assets {
        assert!(is_sha256(&asset.sha256) && job.scene.contains(&asset.sha256));
    }
    let _ = prepared.check_tile_bytes(settings.bodies.tile);
    let _ = settings.notify.destination(job.notify.as_deref());
}
