//! A job submission: the request body, the job's overrides applied to its
//! scene, mesh paths rewritten to asset hashes, and the result validated by
//! the renderer itself, so a bad scene is refused with its named-path error
//! before anything is queued.

use std::collections::BTreeMap;

use dusk_renderer::anim::FrameList;
use dusk_renderer::film::Format;
use dusk_renderer::scene::Scene;
use serde::{Deserialize, Serialize};
use serde_json::{Map, Value};

use crate::error::ApiError;
use crate::formats;
use crate::objects::{Objects, is_sha256, keys};
use crate::store::{MAX_TAGS, NewJob, TileSplit, bad_tag};

/// Limits on what one job may ask for.
#[derive(Debug, Clone, Copy)]
pub struct JobLimits {
    pub max_frames: usize,
    pub max_tasks: usize,
    pub min_tile: u32,
    pub max_attempts: i64,
}

impl Default for JobLimits {
    fn default() -> Self {
        Self {
            max_frames: 100_000,
            max_tasks: 1_000_000,
            min_tile: 16,
            max_attempts: 3,
        }
    }
}

/// The body of `POST /v1/jobs` (coordinator/API.md).
#[derive(Debug, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
#[schema(example = json!({
    "scene": {
        "materials": {"red": {"kd": [0.8, 0.1, 0.1], "ks": [0.5, 0.5, 0.5], "shininess": 40}},
        "root": {"children": [{"type": "sphere", "mat": "red"}]},
        "lights": [{"pos": [5, 5, 5]}],
        "camera": {"pos": [0, 0, 5]},
    },
    "overrides": {"width": 32, "height": 32},
    "split": {"tile": 16},
    "name": "example",
}))]
pub struct JobRequest {
    /// The renderer's scene JSON (scenes/README.md).
    #[schema(value_type = Object)]
    pub scene: Value,
    #[serde(default)]
    pub assets: BTreeMap<String, String>,
    pub frames: Option<String>,
    #[serde(default)]
    pub overrides: Overrides,
    #[serde(default)]
    pub split: Split,
    pub name: Option<String>,
    #[serde(default)]
    pub priority: i64,
    pub client_token: Option<String>,
    /// Tags a worker must all have to take the job's tasks.
    #[serde(default)]
    pub requires: Vec<String>,
    /// The output format: `png` (the default), `png16` or `exr`.
    pub format: Option<String>,
    /// Where the job's end is POSTed (`""`: nowhere, even with a farm
    /// default); checked by the route against the allowlist.
    pub notify: Option<String>,
    /// Who submits it (`user@host` from the client), shown to people.
    pub submitted_by: Option<String>,
}

/// The scene values a job may override (job over scene over defaults);
/// the ones given are kept with the job, as they were given.
#[derive(Debug, Default, Deserialize, Serialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields, rename_all = "camelCase")]
pub struct Overrides {
    #[serde(skip_serializing_if = "Option::is_none")]
    pub width: Option<u32>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub height: Option<u32>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub aa: Option<u32>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub glossy_samples: Option<u32>,
    /// Adaptive sampling's relative error target (`render.targetError`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub target_error: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub start_time_of_day: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub time_increment: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub num_frames: Option<u32>,
}

/// `"frame"` or `{"tile": N}` (and no other field).
#[derive(Debug, Clone, Copy, Deserialize, utoipa::ToSchema)]
#[serde(untagged)]
pub enum Split {
    Tile(TileSize),
    Named(SplitName),
}

/// `{"tile": N}`.
#[derive(Debug, Clone, Copy, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct TileSize {
    pub tile: u32,
}

impl Default for Split {
    fn default() -> Self {
        Self::Named(SplitName::Frame)
    }
}

#[derive(Debug, Clone, Copy, Deserialize, utoipa::ToSchema)]
#[serde(rename_all = "lowercase")]
pub enum SplitName {
    Frame,
}

impl Split {
    fn to_tile_split(self) -> TileSplit {
        match self {
            Self::Named(SplitName::Frame) => TileSplit::Frame,
            Self::Tile(TileSize { tile }) => TileSplit::Tiles(tile),
        }
    }
}

/// A mesh a job's scene uses: where in the scene, the submitted path, and
/// the asset it maps to.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct AssetUse {
    pub at: String,
    pub file: String,
    pub sha256: String,
}

/// A job ready to queue once its assets are known to be stored.
#[derive(Debug)]
pub struct PreparedJob {
    pub job: NewJob,
    pub assets: Vec<AssetUse>,
    pub format: Format,
}

impl PreparedJob {
    /// Refuses an EXR job whose largest task could not be uploaded under
    /// the coordinator's tile limit: float radiance hardly compresses, so
    /// an EXR tile is about its raw size (12 bytes a pixel), and a job
    /// that would fail at its first upload is refused now, saying why.
    pub fn check_tile_bytes(&self, max_tile_bytes: usize) -> Result<(), ApiError> {
        if self.format != Format::Exr {
            return Ok(());
        }
        let Some([_, _, w, h]) = self
            .job
            .split
            .tiles(self.job.width, self.job.height)
            .first()
            .copied()
        else {
            return Ok(());
        };
        let raw = u64::from(w) * u64::from(h) * Format::Exr.bytes_per_pixel() as u64;
        // RLE may grow incompressible data slightly; plus headers and offsets.
        let worst = raw + raw / 64 + (64 << 10);
        if worst > max_tile_bytes as u64 {
            return Err(ApiError::TooLarge(format!(
                "format: an exr task of {w}×{h} pixels is about {} MiB, over the coordinator's \
                 tile limit of {} MiB; split the frames into smaller tiles (split.tile)",
                worst >> 20,
                max_tile_bytes >> 20
            )));
        }
        Ok(())
    }

    /// Checks that every asset the scene uses has been uploaded.
    pub async fn check_assets(&self, objects: &Objects) -> Result<(), ApiError> {
        for a in &self.assets {
            if !objects.exists(&keys::asset(&a.sha256)).await? {
                return Err(ApiError::BadAsset(format!(
                    "scene: {}.mesh: asset {} for {:?} has not been uploaded",
                    a.at, a.sha256, a.file
                )));
            }
        }
        Ok(())
    }
}

/// A frame list given after submission (`dusk requeue --frames`): its
/// frames in order. The job decides which exist; numbers are bounded so
/// that a list cannot expand past ten times `max_frames`.
pub fn parse_frame_list(list: &str, max_frames: usize) -> Result<Vec<u32>, String> {
    let bound = u32::try_from(max_frames)
        .unwrap_or(u32::MAX)
        .saturating_mul(10);
    let frames = FrameList::parse(list, bound).map_err(|e| e.to_string())?.0;
    if frames.is_empty() {
        return Err("the list is empty".into());
    }
    if frames.len() > max_frames {
        return Err(format!(
            "{} frames, the limit is {max_frames}",
            frames.len()
        ));
    }
    Ok(frames)
}

/// Turns a request into the job to queue.
pub fn prepare_job(
    request: JobRequest,
    limits: &JobLimits,
    now: f64,
) -> Result<PreparedJob, ApiError> {
    let name = request.name.unwrap_or_else(|| "job".into());
    if name.chars().count() > 200 {
        return Err(ApiError::BadRequest(
            "name: longer than 200 characters".into(),
        ));
    }
    if let Some(by) = &request.submitted_by
        && (by.chars().count() > 200 || by.chars().any(char::is_control))
    {
        return Err(ApiError::BadRequest(
            "submitted_by: at most 200 characters, none of them control characters".into(),
        ));
    }
    if let Some(token) = &request.client_token
        && (token.is_empty() || token.len() > 128)
    {
        return Err(ApiError::BadRequest(
            "client_token: must be 1 to 128 characters".into(),
        ));
    }
    let mut value = request.scene;
    let Value::Object(scene) = &mut value else {
        return Err(ApiError::BadScene("scene: must be a JSON object".into()));
    };
    apply_overrides(scene, &request.overrides)?;
    let mut assets = Vec::new();
    if let Some(root) = scene.get_mut("root") {
        rewrite_meshes(root, "root", &request.assets, &mut assets)?;
    }
    let text = value.to_string();
    let parsed = Scene::from_json(&text)
        .map_err(|e| ApiError::BadScene(without_position(&e.to_string())))?;

    let count = parsed.animation.as_ref().map_or(1, |a| a.num_frames);
    let frames = match &request.frames {
        Some(list) => FrameList::parse(list, count),
        None => FrameList::parse(&format!("0-{}", count.saturating_sub(1)), count),
    }
    .map_err(|e| ApiError::BadFrames(e.to_string()))?
    .0;
    if frames.len() > limits.max_frames {
        return Err(ApiError::TooLarge(format!(
            "frames: {} frames, the limit is {}",
            frames.len(),
            limits.max_frames
        )));
    }
    let (width, height) = (parsed.render.width, parsed.render.height);
    let split = request.split.to_tile_split();
    if let TileSplit::Tiles(side) = split
        && side < limits.min_tile
    {
        return Err(ApiError::BadRequest(format!(
            "split.tile: {side} pixels; tiles are at least {} pixels a side",
            limits.min_tile
        )));
    }
    let tasks = frames.len() * split.tiles(width, height).len();
    if tasks > limits.max_tasks {
        return Err(ApiError::TooLarge(format!(
            "the job would have {tasks} tasks ({} frames × tiles of {width}×{height}), the limit is {}",
            frames.len(),
            limits.max_tasks
        )));
    }
    let format: Format = match &request.format {
        Some(name) => name
            .parse()
            .map_err(|e| ApiError::BadRequest(format!("format: {e}")))?,
        None => Format::Png,
    };
    let mut requires = required_tags(&request.requires)?;
    requires.extend(formats::requirement(format));
    requires.sort();
    let job = NewJob {
        requires,
        name,
        priority: request.priority,
        frames: frames.iter().map(|&f| (f, parsed.frame_time(f))).collect(),
        width,
        height,
        split,
        max_attempts: limits.max_attempts,
        scene: text,
        client_token: request.client_token,
        created: now,
        notify: request.notify,
        submitted_by: request.submitted_by.filter(|by| !by.is_empty()),
        overrides: serde_json::to_string(&request.overrides).ok(),
    };
    Ok(PreparedJob {
        job,
        assets,
        format,
    })
}

/// The tags a job requires, checked, sorted, without repeats.
fn required_tags(tags: &[String]) -> Result<Vec<String>, ApiError> {
    if tags.len() > MAX_TAGS {
        return Err(ApiError::BadRequest(format!(
            "requires: {} tags, the limit is {MAX_TAGS}",
            tags.len()
        )));
    }
    if let Some(why) = tags.iter().find_map(|t| bad_tag(t)) {
        return Err(ApiError::BadRequest(format!("requires: {why}")));
    }
    let mut sorted = tags.to_vec();
    sorted.sort();
    sorted.dedup();
    Ok(sorted)
}

/// Writes the job's overrides into the scene's `render` and `animation`
/// blocks; validation then checks them like the scene's own values.
/// `message` without serde_json's ` at line L column C`: positions in the
/// text the coordinator re-serialised mean nothing in the user's file, and
/// the message already names the JSON path.
fn without_position(message: &str) -> String {
    let mut out = String::with_capacity(message.len());
    let mut rest = message;
    while let Some(at) = rest.find(" at line ") {
        out.push_str(&rest[..at]);
        let tail = &rest[at + " at line ".len()..];
        let digits = |t: &str| t.len() - t.trim_start_matches(|c: char| c.is_ascii_digit()).len();
        let line = digits(tail);
        let after_line = &tail[line..];
        match after_line.strip_prefix(" column ") {
            Some(col) if line > 0 && digits(col) > 0 => rest = &col[digits(col)..],
            _ => {
                out.push_str(" at line ");
                rest = tail;
            }
        }
    }
    out.push_str(rest);
    out
}

/// Applies a submission's overrides to the scene. An animation override on
/// a scene without an animation must give the whole block: there is no
/// value of the scene's to fill the rest from.
fn apply_overrides(scene: &mut Map<String, Value>, o: &Overrides) -> Result<(), ApiError> {
    if !scene.contains_key("animation") {
        let missing: Vec<&str> = [
            ("numFrames", o.num_frames.is_some()),
            ("timeIncrement", o.time_increment.is_some()),
        ]
        .iter()
        .filter(|(_, given)| !given)
        .map(|(name, _)| *name)
        .collect();
        let any =
            o.num_frames.is_some() || o.time_increment.is_some() || o.start_time_of_day.is_some();
        if any && !missing.is_empty() {
            return Err(ApiError::BadRequest(format!(
                "overrides: the scene has no animation block to take {} from, so give {} \
                 too (for a time range: dusk submit --times START-END --step HOURS)",
                missing.join(" and "),
                missing
                    .iter()
                    .map(|m| format!("overrides.{m}"))
                    .collect::<Vec<_>>()
                    .join(" and ")
            )));
        }
    }
    let render = [
        ("width", o.width.map(Value::from)),
        ("height", o.height.map(Value::from)),
        ("aa", o.aa.map(Value::from)),
        ("glossySamples", o.glossy_samples.map(Value::from)),
        ("targetError", o.target_error.map(Value::from)),
    ];
    let animation = [
        ("startTimeOfDay", o.start_time_of_day.map(Value::from)),
        ("timeIncrement", o.time_increment.map(Value::from)),
        ("numFrames", o.num_frames.map(Value::from)),
    ];
    for (block, values) in [("render", &render[..]), ("animation", &animation[..])] {
        if values.iter().all(|(_, v)| v.is_none()) {
            continue;
        }
        let entry = scene
            .entry(block)
            .or_insert_with(|| Value::Object(Map::new()));
        if let Value::Object(map) = entry {
            for (key, value) in values.iter() {
                if let Some(v) = value {
                    map.insert((*key).into(), v.clone());
                }
            }
        }
    }
    Ok(())
}

/// Replaces every node's `mesh` path with the hash the submission maps it
/// to, listing each use (the caller checks that the assets were uploaded).
fn rewrite_meshes(
    node: &mut Value,
    path: &str,
    assets: &BTreeMap<String, String>,
    uses: &mut Vec<AssetUse>,
) -> Result<(), ApiError> {
    let Value::Object(map) = node else {
        return Ok(());
    };
    if let Some(Value::String(file)) = map.get_mut("mesh") {
        let hash = assets.get(file.as_str()).ok_or_else(|| {
            ApiError::BadAsset(format!(
                "scene: {path}.mesh: {file:?} is not in the submission's `assets` (upload it and map its path to its SHA-256)"
            ))
        })?;
        if !is_sha256(hash) {
            return Err(ApiError::BadAsset(format!(
                "scene: {path}.mesh: asset {hash:?} for {file:?} is not a SHA-256 (64 lowercase hex digits)"
            )));
        }
        uses.push(AssetUse {
            at: path.to_string(),
            file: file.clone(),
            sha256: hash.clone(),
        });
        *file = hash.clone();
    }
    if let Some(Value::Array(children)) = map.get_mut("children") {
        for (i, child) in children.iter_mut().enumerate() {
            rewrite_meshes(child, &format!("{path}.children[{i}]"), assets, uses)?;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    fn request(body: Value) -> JobRequest {
        serde_json::from_value(body).unwrap()
    }

    fn scene() -> Value {
        json!({
            "materials": {"m": {"kd": [0.5, 0.5, 0.5]}},
            "lights": [{"pos": [0, 10, 0], "color": [1, 1, 1]}],
            "camera": {"pos": [0, 0, 5], "dir": [0, 0, -1]},
            "root": {"type": "group", "children": [
                {"type": "sphere", "mat": "m"}
            ]},
            "render": {"width": 64, "height": 48},
            "animation": {"startTimeOfDay": 16.0, "timeIncrement": 0.5, "numFrames": 10}
        })
    }

    #[test]
    fn overrides_win_over_the_scene() {
        let job = prepare_job(
            request(json!({
                "scene": scene(),
                "frames": "0-9x3",
                "overrides": {"width": 32, "height": 16, "aa": 1, "startTimeOfDay": 17.0},
                "split": {"tile": 16}
            })),
            &JobLimits::default(),
            0.0,
        )
        .unwrap()
        .job;
        assert_eq!((job.width, job.height), (32, 16));
        assert_eq!(job.frames, vec![(0, 17.0), (3, 18.5), (6, 20.0), (9, 21.5)]);
        assert_eq!(job.split, TileSplit::Tiles(16));
        let stored: Value = serde_json::from_str(&job.scene).unwrap();
        assert_eq!(stored["render"]["aa"], 1);
    }

    #[test]
    fn a_target_error_override_is_validated_by_the_renderer() {
        let job = prepare_job(
            request(json!({"scene": scene(), "overrides": {"targetError": 0.05}})),
            &JobLimits::default(),
            0.0,
        )
        .unwrap()
        .job;
        let stored: Value = serde_json::from_str(&job.scene).unwrap();
        assert_eq!(stored["render"]["targetError"], 0.05);
        let e = prepare_job(
            request(json!({"scene": scene(), "overrides": {"targetError": 0.0}})),
            &JobLimits::default(),
            0.0,
        )
        .unwrap_err();
        assert!(e.to_string().contains("render.targetError"), "{e}");
    }

    #[test]
    fn bad_scenes_are_refused_with_their_path() {
        let mut bad = scene();
        bad["root"]["children"][0]["mat"] = json!("glas");
        let e =
            prepare_job(request(json!({"scene": bad})), &JobLimits::default(), 0.0).unwrap_err();
        assert_eq!(e.code(), "bad_scene");
        assert!(e.to_string().contains("root.children[0].mat"), "{e}");
    }

    #[test]
    fn positions_in_the_reserialised_scene_are_left_out() {
        assert_eq!(
            without_position(
                "render.aa: invalid type: string \"x\", expected u32 at line 1 column 28"
            ),
            "render.aa: invalid type: string \"x\", expected u32"
        );
        assert_eq!(
            without_position("no position at line x"),
            "no position at line x"
        );
        let mut bad = scene();
        bad["render"]["aa"] = json!("x");
        let e =
            prepare_job(request(json!({ "scene": bad })), &JobLimits::default(), 0.0).unwrap_err();
        let message = e.to_string();
        assert!(
            message.contains("render.aa") && !message.contains(" line "),
            "{message}"
        );
    }

    #[test]
    fn an_animation_override_on_a_still_names_what_is_missing() {
        let mut still = scene();
        still.as_object_mut().unwrap().remove("animation");
        let e = prepare_job(
            request(json!({ "scene": still, "overrides": {"numFrames": 4} })),
            &JobLimits::default(),
            0.0,
        )
        .unwrap_err();
        let message = e.to_string();
        assert!(
            message.contains("no animation block to take timeIncrement from")
                && message.contains("overrides.timeIncrement"),
            "{message}"
        );
        let job = prepare_job(
            request(json!({ "scene": still,
                "overrides": {"numFrames": 4, "timeIncrement": 0.5, "startTimeOfDay": 17.0} })),
            &JobLimits::default(),
            0.0,
        )
        .unwrap();
        assert_eq!(
            job.job.frames,
            vec![(0, 17.0), (1, 17.5), (2, 18.0), (3, 18.5)]
        );
    }

    #[test]
    fn frames_past_the_animation_are_refused() {
        let e = prepare_job(
            request(json!({"scene": scene(), "frames": "0-10"})),
            &JobLimits::default(),
            0.0,
        )
        .unwrap_err();
        assert_eq!(e.code(), "bad_frames");
    }

    #[test]
    fn meshes_need_uploaded_assets() {
        let mut s = scene();
        s["root"]["children"][0] = json!({"type": "mesh", "mesh": "a.obj", "mat": "m"});
        let e = prepare_job(
            request(json!({"scene": s.clone()})),
            &JobLimits::default(),
            0.0,
        )
        .unwrap_err();
        assert_eq!(e.code(), "bad_asset");
        assert!(e.to_string().contains("root.children[0].mesh"), "{e}");
        let hash = crate::objects::sha256_hex(b"v 0 0 0\n");
        let prepared = prepare_job(
            request(json!({"scene": s, "assets": {"a.obj": hash}})),
            &JobLimits::default(),
            0.0,
        )
        .unwrap();
        let job = &prepared.job;
        assert!(job.scene.contains(&hash) && !job.scene.contains("a.obj"));
        assert_eq!(prepared.assets[0].at, "root.children[0]");
    }

    #[test]
    fn limits_are_enforced() {
        let limits = JobLimits {
            max_tasks: 10,
            ..JobLimits::default()
        };
        let e = prepare_job(
            request(json!({"scene": scene(), "split": {"tile": 16}})),
            &limits,
            0.0,
        )
        .unwrap_err();
        assert_eq!(e.code(), "too_large");
        let e = prepare_job(
            request(json!({"scene": scene(), "split": {"tile": 4}})),
            &JobLimits::default(),
            0.0,
        )
        .unwrap_err();
        assert_eq!(e.code(), "bad_request");
    }

    #[test]
    fn a_split_with_a_field_it_does_not_know_is_refused() {
        let body = json!({"scene": scene(), "split": {"tile": 16, "x": 1}});
        assert!(serde_json::from_value::<JobRequest>(body).is_err());
        let ok = json!({"scene": scene(), "split": {"tile": 16}});
        assert!(serde_json::from_value::<JobRequest>(ok).is_ok());
    }

    #[test]
    fn a_still_scene_is_one_frame_at_its_time() {
        let mut s = scene();
        s.as_object_mut().unwrap().remove("animation");
        let job = prepare_job(
            request(json!({"scene": s, "split": "frame"})),
            &JobLimits::default(),
            0.0,
        )
        .unwrap()
        .job;
        assert_eq!(job.frames, vec![(0, 12.0)]);
        assert_eq!(job.split, TileSplit::Frame);
    }

    #[test]
    fn the_format_is_kept_as_a_reserved_requirement() {
        let prepare = |format: Value| {
            prepare_job(
                request(json!({"scene": scene(), "requires": ["zz", "a"], "format": format})),
                &JobLimits::default(),
                0.0,
            )
        };
        let job = prepare(json!("exr")).unwrap().job;
        assert_eq!(job.requires, ["a", "format:exr", "zz"]);
        assert_eq!(formats::of_requires(&job.requires), Format::Exr);
        assert_eq!(prepare(Value::Null).unwrap().job.requires, ["a", "zz"]);
        assert_eq!(prepare(json!("png")).unwrap().job.requires, ["a", "zz"]);
        let e = prepare(json!("tiff")).unwrap_err();
        assert_eq!(e.code(), "bad_request");
        assert_eq!(
            e.to_string(),
            "format: unknown format \"tiff\": expected png, png16 or exr"
        );
    }

    #[test]
    fn an_exr_job_too_big_to_upload_is_refused() {
        let job = |split: Value| {
            prepare_job(
                request(json!({"scene": scene(), "format": "exr", "split": split,
                               "overrides": {"width": 2048, "height": 2048}})),
                &JobLimits::default(),
                0.0,
            )
            .unwrap()
        };
        let limit = 32 << 20;
        let e = job(json!("frame")).check_tile_bytes(limit).unwrap_err();
        assert_eq!(e.code(), "too_large");
        assert!(e.to_string().contains("2048×2048"), "{e}");
        job(json!({"tile": 512})).check_tile_bytes(limit).unwrap();
    }
}
