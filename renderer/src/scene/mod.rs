//! The scene format: JSON in, a validated [`Scene`] out.
//!
//! Parsing and validation are one step: [`Scene::from_json`] and
//! [`load`] never hand out a scene that the renderer would refuse, and every
//! refusal names the JSON path of the value at fault. The reference for the
//! format is `scenes/README.md`.

mod error;
mod format;
mod validate;
mod values;

use std::path::{Path, PathBuf};

pub use error::SceneError;
pub use format::{
    Animation, Camera, Ease, FogMethod, Light, Material, Node, NodeKind, RenderSettings, Rgb,
    Scene, SkyMethod, SkySettings, SunLightModel, ToneMapSettings,
};
pub use validate::{MAX_AA, MAX_IMAGE_SIDE, MAX_NODE_DEPTH, MAX_PASSES, MAX_TRACE_DEPTH};
pub use values::{Albedo, AmbientLight, Background, Rotation, Rotations, Scale};

impl Scene {
    /// Parses and validates a scene from JSON text.
    pub fn from_json(text: &str) -> Result<Self, SceneError> {
        let mut de = serde_json::Deserializer::from_str(text);
        let scene: Scene = serde_path_to_error::deserialize(&mut de)?;
        de.end().map_err(|e| SceneError::Parse {
            path: "scene".into(),
            message: format!("trailing characters after the scene: {e}"),
        })?;
        scene.validate()?;
        Ok(scene)
    }

    /// Checks every value against its documented range. Call it again after
    /// changing a parsed scene (e.g. applying command-line overrides).
    pub fn validate(&self) -> Result<(), SceneError> {
        validate::validate(self)
    }

    /// The frame time when none is given: the sky's time of day, else noon.
    pub fn default_time(&self) -> f64 {
        self.sky.as_ref().map_or(12.0, |s| s.time_of_day)
    }

    /// The time of animation frame `frame`: startTimeOfDay + frame ·
    /// timeIncrement (the start defaulting to [`Scene::default_time`]).
    pub fn frame_time(&self, frame: u32) -> f64 {
        match &self.animation {
            Some(a) => {
                a.start_time_of_day.unwrap_or_else(|| self.default_time())
                    + f64::from(frame) * a.time_increment
            }
            None => self.default_time(),
        }
    }

    /// Whether any node is a keyframe (so geometry depends on time).
    pub fn is_animated(&self) -> bool {
        fn any(node: &Node) -> bool {
            node.kind == NodeKind::Keyframe || node.children.iter().any(any)
        }
        any(&self.root)
    }
}

/// Reads, parses and validates a scene file; mesh paths in it are relative
/// to its folder.
pub fn load(file: &Path) -> Result<Scene, SceneError> {
    let text = std::fs::read_to_string(file).map_err(|source| SceneError::Read {
        file: file.to_path_buf(),
        source,
    })?;
    let mut scene = Scene::from_json(&text)?;
    scene.asset_dir = load_dir(file);
    Ok(scene)
}

/// The folder a scene file's mesh paths are relative to.
pub fn load_dir(file: &Path) -> Option<PathBuf> {
    let dir = file.parent().filter(|d| !d.as_os_str().is_empty());
    Some(dir.map_or_else(|| PathBuf::from("."), Path::to_path_buf))
}
