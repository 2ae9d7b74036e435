//! Why a scene is refused ([`SceneError`]), and the one way a key out of its range is reported.

use std::fmt;
use thiserror::Error;

/// Why a scene was refused. Every variant names the key.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum SceneError {
    #[error("{key} = {value} is out of range: {allowed}")]
    OutOfRange {
        key: &'static str,
        value: String,
        allowed: String,
    },
    #[error("scene: {0}")]
    Parse(String),
    #[error("--set {0}: expected key=value")]
    BadSet(String),
}

/// The error of a key whose value is outside what it allows: the key, the value as written, and
/// the range in words.
pub(crate) fn range_error(
    key: &'static str,
    value: impl fmt::Display,
    allowed: impl Into<String>,
) -> SceneError {
    SceneError::OutOfRange {
        key,
        value: value.to_string(),
        allowed: allowed.into(),
    }
}
