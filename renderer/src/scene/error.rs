//! What can be wrong with a scene, each error naming where.

use std::path::PathBuf;

/// A scene that cannot be used, with the JSON path of the offending value
/// (e.g. `root.children[3].mat: unknown material "glas"`).
#[derive(Debug, thiserror::Error)]
pub enum SceneError {
    #[error("cannot read scene {}: {source}", file.display())]
    Read {
        file: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// Malformed JSON, or a value of the wrong type or shape.
    #[error("{path}: {message}")]
    Parse { path: String, message: String },
    /// Well-formed JSON whose values are out of range or inconsistent.
    #[error("{path}: {message}")]
    Invalid { path: String, message: String },
}

impl SceneError {
    pub(crate) fn invalid(path: impl Into<String>, message: impl Into<String>) -> Self {
        Self::Invalid {
            path: path.into(),
            message: message.into(),
        }
    }

    /// The JSON path the error is about (`scene` for the whole file).
    pub fn path(&self) -> &str {
        match self {
            Self::Read { .. } => "",
            Self::Parse { path, .. } | Self::Invalid { path, .. } => path,
        }
    }
}

impl From<serde_path_to_error::Error<serde_json::Error>> for SceneError {
    fn from(err: serde_path_to_error::Error<serde_json::Error>) -> Self {
        let path = match err.path().to_string() {
            p if p == "." || p.is_empty() => "scene".to_string(),
            p => p,
        };
        let inner = err.into_inner();
        let message = if inner.is_syntax() || inner.is_eof() {
            format!("invalid JSON: {inner}")
        } else {
            inner.to_string()
        };
        Self::Parse { path, message }
    }
}
