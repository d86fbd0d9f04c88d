//! Rendering one task: a job's scene made ready once and kept for the
//! job's next tasks, and one tile of it encoded in the job's format (PNG,
//! 16-bit PNG or OpenEXR) to upload.
//!
//! A job is usually split into many tiles and frames that arrive one after
//! another, and [`PreparedScene::new`] (meshes parsed, BVHs built) can take
//! longer than a tile, so the last few jobs' prepared scenes are kept in a
//! [`SceneCache`] (and their frames' time-dependent state in a
//! [`crate::frames::FrameCache`]). Rendering goes through the same library
//! calls as `dusk-render`: the scene's own `frame_time`, a prepared frame's
//! `render_tile` on this worker's thread pool, and the one fixed encoder of
//! each format ([`Format::encode`]), so the farm's frames are
//! byte-identical to local renders.

use std::collections::{HashSet, VecDeque};
use std::path::Path;
use std::sync::Arc;

use dusk_renderer::film::{Format, OutputError};
use dusk_renderer::scene::{Node, Scene, SceneError};
use dusk_renderer::{PrepareError, PreparedScene, Rect, RenderError};

use crate::assets::AssetError;
use crate::client::TileReport;
use crate::frames::Held;
use crate::log;

/// How many jobs' prepared scenes to keep: the one being rendered and the
/// one before it (a farm interleaves jobs of equal priority).
pub const CACHED_JOBS: usize = 2;

/// Why a task cannot be rendered: the job's fault, reported to the
/// coordinator with `fail` (each message names where, as the renderer's
/// messages do).
#[derive(Debug, thiserror::Error)]
pub enum TaskError {
    #[error(transparent)]
    Scene(#[from] SceneError),
    #[error("{path}: {source}")]
    Asset {
        path: String,
        #[source]
        source: AssetError,
    },
    #[error("{path}: mesh asset {sha256} is not on the coordinator")]
    MissingAsset { path: String, sha256: String },
    #[error(transparent)]
    Prepare(#[from] PrepareError),
    #[error(transparent)]
    Render(#[from] RenderError),
    #[error(transparent)]
    Encode(#[from] OutputError),
}

/// A job's scene, parsed and prepared.
#[derive(Debug)]
pub struct Job {
    pub scene: Scene,
    pub prepared: PreparedScene,
    /// The SHA-256 names of its mesh assets.
    pub assets: Vec<String>,
}

/// One rendered tile, ready to upload.
#[derive(Debug)]
pub struct Rendered {
    /// The tile encoded in its job's format.
    pub bytes: Vec<u8>,
    pub format: Format,
    pub report: TileReport,
    /// The frame time it was rendered at.
    pub time: f64,
    /// Seconds this tile spent preparing its frame (0 if reused).
    pub prepare_seconds: f64,
    /// Seconds spent encoding the tile (tone mapping included).
    pub encode_seconds: f64,
    /// Whether its frame was prepared for an earlier tile.
    pub frame_reused: bool,
}

/// Parses and validates a job's scene as the coordinator sent it.
pub fn parse(text: &str) -> Result<Scene, TaskError> {
    Ok(Scene::from_json(text)?)
}

/// The distinct mesh names in a scene, in order of first use, each with
/// the JSON path of a node that uses it (for messages).
pub fn meshes(scene: &Scene) -> Vec<(String, String)> {
    fn walk(node: &Node, path: &str, seen: &mut HashSet<String>, out: &mut Vec<(String, String)>) {
        if let Some(mesh) = &node.mesh
            && seen.insert(mesh.clone())
        {
            out.push((mesh.clone(), format!("{path}.mesh")));
        }
        for (i, child) in node.children.iter().enumerate() {
            walk(child, &format!("{path}.children[{i}]"), seen, out);
        }
    }
    let mut out = Vec::new();
    walk(&scene.root, "root", &mut HashSet::new(), &mut out);
    out
}

/// Prepares a scene whose meshes are all in `asset_dir`.
pub fn prepare(mut scene: Scene, asset_dir: &Path) -> Result<Job, TaskError> {
    scene.asset_dir = Some(asset_dir.to_path_buf());
    let prepared = PreparedScene::new(&scene)?;
    let assets = meshes(&scene)
        .into_iter()
        .map(|(sha256, _)| sha256)
        .collect();
    Ok(Job {
        scene,
        prepared,
        assets,
    })
}

/// Renders `rect` of frame `frame` of `job` on `pool` from its prepared
/// frame `held` (see [`crate::frames`]) and encodes it in `format`, with
/// the render log `origin` signs. The tile's wall and preparation seconds
/// include the frame's preparation only if it was prepared for this tile.
pub fn render(
    job: &Job,
    held: &Held,
    frame: u32,
    rect: Rect,
    format: Format,
    pool: &rayon::ThreadPool,
    origin: &log::Origin<'_>,
) -> Result<Rendered, TaskError> {
    let time = held.frame.time();
    #[allow(unused_mut)] // spoilt only by the tests' fault injection
    let mut tile = pool.install(|| held.frame.render_tile(&job.prepared, rect, &|_| {}))?;
    #[cfg(debug_assertions)]
    crate::faults::corrupt(&mut tile);
    let tile = tile.with_preparation(held.built_seconds.unwrap_or(0.0));
    let encoding = std::time::Instant::now();
    let bytes = pool.install(|| tile.encode(format, &job.prepared))?;
    let encode_seconds = encoding.elapsed().as_secs_f64();
    if tile.stats.non_finite > 0 {
        tracing::warn!(
            samples = tile.stats.non_finite,
            "samples were NaN or infinite and were written as black (a renderer bug)"
        );
    }
    let reused = held.built_seconds.is_none();
    let log = log::rendered(origin, frame, time, &tile, reused, &job.prepared.warnings);
    Ok(Rendered {
        bytes,
        format,
        report: TileReport {
            wall_seconds: tile.wall_seconds,
            cpu_seconds: tile.cpu_seconds,
            error: tile.error,
            log: Some(log),
        },
        time,
        prepare_seconds: tile.prepare_seconds,
        encode_seconds,
        frame_reused: reused,
    })
}

/// The last few jobs' prepared scenes, most recently used first.
#[derive(Debug)]
pub struct SceneCache {
    capacity: usize,
    entries: VecDeque<(u64, Arc<Job>)>,
}

impl SceneCache {
    pub fn new(capacity: usize) -> Self {
        Self {
            capacity: capacity.max(1),
            entries: VecDeque::new(),
        }
    }

    /// The job's prepared scene, if kept.
    pub fn get(&mut self, job: u64) -> Option<Arc<Job>> {
        let i = self.entries.iter().position(|(id, _)| *id == job)?;
        let entry = self.entries.remove(i)?;
        let found = Arc::clone(&entry.1);
        self.entries.push_front(entry);
        Some(found)
    }

    /// Keeps a job's prepared scene, dropping the least recently used one
    /// beyond the capacity; returns the ids of the jobs dropped.
    pub fn insert(&mut self, job: u64, prepared: Arc<Job>) -> Vec<u64> {
        self.entries.retain(|(id, _)| *id != job);
        self.entries.push_front((job, prepared));
        let dropped = self
            .entries
            .split_off(self.capacity.min(self.entries.len()));
        dropped.into_iter().map(|(id, _)| id).collect()
    }
}

#[cfg(test)]
mod tests {
    use std::path::PathBuf;

    use super::*;
    use crate::assets::{AssetCache, sha256_hex};
    use crate::chain::full_message;
    use crate::frames::FrameCache;

    fn minimal(size: u32) -> Scene {
        let text = std::fs::read_to_string(
            Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenes/minimal.json"),
        )
        .unwrap();
        let mut scene = parse(&text).unwrap();
        scene.render.width = size;
        scene.render.height = size;
        scene.validate().unwrap();
        scene
    }

    fn pool() -> rayon::ThreadPool {
        rayon::ThreadPoolBuilder::new()
            .num_threads(2)
            .build()
            .unwrap()
    }

    fn origin() -> log::Origin<'static> {
        log::Origin {
            worker: "w",
            build: "b",
            host: None,
            threads: 2,
        }
    }

    /// Frame `frame` of `job`, prepared for one tile.
    fn held(job: &Job, frame: u32) -> Held {
        let time = job.scene.frame_time(frame);
        FrameCache::new(1).get(0, job, time, &pool()).unwrap()
    }

    fn temp_dir(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("dusk-worker-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        dir
    }

    #[test]
    fn a_tile_renders_to_a_png_of_its_size() {
        let dir = temp_dir("render");
        let job = prepare(minimal(16), &dir).unwrap();
        let whole = render(
            &job,
            &held(&job, 0),
            0,
            Rect::new(0, 0, 16, 16),
            Format::Png,
            &pool(),
            &origin(),
        )
        .unwrap();
        let image = image::load_from_memory(&whole.bytes).unwrap().to_rgb8();
        assert_eq!(image.dimensions(), (16, 16));
        assert_eq!(whole.report.error.pixels, 256);
        assert_eq!(whole.time, job.scene.frame_time(0));
        assert!(whole.report.wall_seconds > 0.0);
        let log = whole.report.log.as_deref().unwrap();
        assert!(log.starts_with("w (b, 2 threads)\nframe 0 "), "{log}");
        assert!(
            log.contains("tile 16×16 at (0, 0)") && log.contains("rays: 4608 primary"),
            "{log}"
        );

        // A tile is the same pixels as that part of the whole frame.
        let part = render(
            &job,
            &held(&job, 0),
            0,
            Rect::new(8, 12, 8, 4),
            Format::Png,
            &pool(),
            &origin(),
        )
        .unwrap();
        let part = image::load_from_memory(&part.bytes).unwrap().to_rgb8();
        assert_eq!(part.dimensions(), (8, 4));
        let crop = image::imageops::crop_imm(&image, 8, 12, 8, 4).to_image();
        assert_eq!(part, crop);
    }

    #[test]
    fn a_tile_of_a_kept_frame_is_the_tile_of_a_fresh_one() {
        let file = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenes/gallery_keyframes.json");
        let mut scene = parse(&std::fs::read_to_string(file).unwrap()).unwrap();
        scene.render.width = 24;
        scene.render.height = 16;
        scene.validate().unwrap();
        let job = prepare(scene, &temp_dir("kept")).unwrap();
        let time = job.scene.frame_time(5);
        let (rect, pool) = (Rect::new(3, 2, 13, 11), pool());
        let mut cache = FrameCache::new(2);
        let tile = |cache: &mut FrameCache| {
            let held = cache.get(7, &job, time, &pool).unwrap();
            render(&job, &held, 5, rect, Format::Exr, &pool, &origin()).unwrap()
        };
        let built = tile(&mut cache);
        let kept = tile(&mut cache);
        assert_eq!(cache.builds(), 1);
        assert!(!built.frame_reused && kept.frame_reused);
        assert_eq!(kept.prepare_seconds, 0.0);
        assert_eq!(built.bytes, kept.bytes);
        let fresh = render(&job, &held(&job, 5), 5, rect, Format::Exr, &pool, &origin()).unwrap();
        assert_eq!(fresh.bytes, kept.bytes);
        let log = kept.report.log.unwrap();
        assert!(log.contains("frame prepared for an earlier tile"), "{log}");
        let log = built.report.log.unwrap();
        assert!(log.contains("s preparing the frame"), "{log}");
    }

    #[test]
    fn a_tile_renders_in_its_jobs_format() {
        let job = prepare(minimal(16), &temp_dir("formats")).unwrap();
        let rect = Rect::new(0, 0, 16, 8);
        let exr = render(
            &job,
            &held(&job, 0),
            0,
            rect,
            Format::Exr,
            &pool(),
            &origin(),
        )
        .unwrap();
        let hdr =
            image::load_from_memory_with_format(&exr.bytes, image::ImageFormat::OpenExr).unwrap();
        assert_eq!(hdr.color(), image::ColorType::Rgb32F);
        assert_eq!((hdr.width(), hdr.height()), (16, 8));
        let deep = render(
            &job,
            &held(&job, 0),
            0,
            rect,
            Format::Png16,
            &pool(),
            &origin(),
        )
        .unwrap();
        let deep = image::load_from_memory(&deep.bytes).unwrap();
        assert_eq!(deep.color(), image::ColorType::Rgb16);
    }

    #[test]
    fn a_tile_outside_the_frame_is_the_jobs_fault() {
        let job = prepare(minimal(16), &temp_dir("outside")).unwrap();
        let err = render(
            &job,
            &held(&job, 0),
            0,
            Rect::new(8, 8, 16, 16),
            Format::Png,
            &pool(),
            &origin(),
        )
        .unwrap_err();
        assert!(matches!(err, TaskError::Render(_)), "{err}");
        assert!(err.to_string().contains("16×16 frame"), "{err}");
    }

    #[test]
    fn meshes_are_listed_once_with_a_path() {
        let a = sha256_hex(b"a");
        let b = sha256_hex(b"b");
        let scene = parse(&format!(
            r#"{{"root": {{"children": [
                {{"type": "mesh", "mesh": "{a}"}},
                {{"children": [{{"type": "mesh", "mesh": "{b}"}}, {{"type": "mesh", "mesh": "{a}"}}]}}]}}}}"#
        ))
        .unwrap();
        assert_eq!(
            meshes(&scene),
            [
                (a, "root.children[0].mesh".to_string()),
                (b, "root.children[1].children[0].mesh".to_string())
            ]
        );
    }

    #[test]
    fn a_malformed_mesh_fails_with_the_renderers_message() {
        let dir = temp_dir("badmesh");
        let mut cache = AssetCache::open(&dir, u64::MAX).unwrap();
        let obj = b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n";
        let name = sha256_hex(obj);
        cache.store(&name, obj).unwrap();
        let scene = parse(&format!(
            r#"{{"root": {{"children": [{{"type": "mesh", "mesh": "{name}"}}]}}}}"#
        ))
        .unwrap();
        let err = prepare(scene, cache.dir()).unwrap_err();
        let message = full_message(&err);
        assert!(
            message.starts_with("root.children[0].mesh: mesh ") && message.contains(&name),
            "{message}"
        );
        std::fs::remove_dir_all(dir).unwrap();
    }

    #[test]
    fn the_cache_keeps_the_most_recent_jobs() {
        let job = || Arc::new(prepare(minimal(16), Path::new(".")).unwrap());
        let mut cache = SceneCache::new(2);
        assert!(cache.insert(1, job()).is_empty());
        assert!(cache.insert(2, job()).is_empty());
        assert!(cache.get(1).is_some()); // 1 is now the most recent
        assert_eq!(cache.insert(3, job()), [2]);
        assert!(cache.get(2).is_none(), "least recently used is dropped");
        assert!(cache.get(1).is_some() && cache.get(3).is_some());
    }
}
