//! `--set PATH=JSON`: change scene values from the command line.

use std::path::Path;

use dusk_renderer::scene::{self, Scene, SceneError};
use serde_json::Value;

use crate::render::CliError;

/// Loads a scene file with `sets` applied to its JSON before parsing and
/// validation, so an override is checked like the file itself.
pub fn load_with(file: &Path, sets: &[String]) -> Result<Scene, CliError> {
    let scene_error = |source: SceneError| CliError::Scene {
        file: file.to_path_buf(),
        source,
    };
    if sets.is_empty() {
        return scene::load(file).map_err(scene_error);
    }
    let text = std::fs::read_to_string(file).map_err(|source| {
        scene_error(SceneError::Read {
            file: file.to_path_buf(),
            source,
        })
    })?;
    let mut value: Value = serde_json::from_str(&text).map_err(|e| {
        scene_error(SceneError::Parse {
            path: "scene".into(),
            message: format!("invalid JSON: {e}"),
        })
    })?;
    for set in sets {
        apply(&mut value, set).map_err(|e| CliError::BadSet(set.clone(), e))?;
    }
    let mut scene = Scene::from_json(&value.to_string()).map_err(scene_error)?;
    scene.asset_dir = scene::load_dir(file);
    Ok(scene)
}

/// Sets the value at a dotted path (`sky.fog`), creating objects on the way.
fn apply(root: &mut Value, set: &str) -> Result<(), String> {
    let (path, json) = set
        .split_once('=')
        .ok_or("expected PATH=JSON, e.g. sky.fog=false")?;
    let new: Value = serde_json::from_str(json)
        .or_else(|_| serde_json::from_str(&format!("{json:?}")))
        .map_err(|e| format!("bad JSON value {json:?}: {e}"))?;
    let mut at = root;
    let keys: Vec<&str> = path.split('.').collect();
    for (i, key) in keys.iter().enumerate() {
        let Value::Object(map) = at else {
            return Err(format!("{} is not an object", keys[..i].join(".")));
        };
        if i + 1 == keys.len() {
            map.insert((*key).to_string(), new);
            return Ok(());
        }
        at = map
            .entry((*key).to_string())
            .or_insert_with(|| Value::Object(Default::default()));
    }
    Err("empty path".into())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sets_nested_values_and_creates_objects() {
        let mut v: Value = serde_json::from_str(r#"{"render": {"aa": 3}}"#).unwrap();
        apply(&mut v, "render.aa=1").unwrap();
        apply(&mut v, "sky.fog=false").unwrap();
        apply(&mut v, "sky.method=seed").unwrap();
        assert_eq!(v["render"]["aa"], 1);
        assert_eq!(v["sky"]["fog"], false);
        assert_eq!(v["sky"]["method"], "seed", "bare words are strings");
        assert!(apply(&mut v, "render.aa.x=1").is_err());
        assert!(apply(&mut v, "noequals").is_err());
    }
}
