//! Why a SAVN scene folder could not be read or written. Every message names the file
//! and, where there is one, the offending state key or objectId.

use std::path::PathBuf;

/// An error reading or writing SAVN's offline data.
#[derive(Debug, thiserror::Error)]
pub enum DataError {
    #[error("{}: file not found{}", path.display(), if hint.is_empty() { String::new() } else { format!(" ({hint})") })]
    Missing { path: PathBuf, hint: String },

    #[error("cannot read {}: {source}", path.display())]
    Read {
        path: PathBuf,
        source: std::io::Error,
    },

    #[error("cannot write {}: {source}", path.display())]
    Write {
        path: PathBuf,
        source: std::io::Error,
    },

    #[error("{}: malformed JSON: {source}", path.display())]
    Json {
        path: PathBuf,
        source: serde_json::Error,
    },

    /// Valid JSON that is not what SAVN writes (wrong top-level type, missing field, ...).
    #[error("{}: {what}", path.display())]
    Format { path: PathBuf, what: String },

    #[error("{}: bad state key {key:?}: {reason}", path.display())]
    BadKey {
        path: PathBuf,
        key: String,
        reason: String,
    },

    #[error("{}: state key {key:?} appears twice among the nodes", path.display())]
    DuplicateNode { path: PathBuf, key: String },

    #[error("{}: edge {from:?} -> {to:?}: {unknown:?} is not a node of the graph", path.display())]
    UnknownNode {
        path: PathBuf,
        from: String,
        to: String,
        unknown: String,
    },

    #[error("{}: edge {from:?} -> {to:?}: {reason}", path.display())]
    BadEdge {
        path: PathBuf,
        from: String,
        to: String,
        reason: String,
    },

    #[error("{}: bad objectId {object_id:?}: {reason}", path.display())]
    BadObjectId {
        path: PathBuf,
        object_id: String,
        reason: String,
    },

    #[error("{}: object {object_id:?} lists state {key:?}: {reason}", path.display())]
    BadVisibleState {
        path: PathBuf,
        object_id: String,
        key: String,
        reason: String,
    },

    #[error("{}: scene folder name {name:?} is not an AI2-THOR scene: {reason}", path.display())]
    BadSceneName {
        path: PathBuf,
        name: String,
        reason: String,
    },

    #[error("{}: state {key:?} has no dataset", path.display())]
    MissingState { path: PathBuf, key: String },

    #[error("{}: dataset {key:?} has shape {shape:?}, expected {expected}", path.display())]
    BadShape {
        path: PathBuf,
        key: String,
        shape: Vec<usize>,
        expected: String,
    },

    #[error("{}: dataset {key:?} has type {found}, expected {expected}", path.display())]
    BadType {
        path: PathBuf,
        key: String,
        found: String,
        expected: String,
    },

    #[error("{}: HDF5 error{}: {message}", path.display(), key.as_ref().map(|k| format!(" at dataset {k:?}")).unwrap_or_default())]
    Hdf5 {
        path: PathBuf,
        key: Option<String>,
        message: String,
    },

    /// A request the data cannot satisfy (e.g. images asked for without a layout).
    #[error("{what}")]
    Unsupported { what: String },
}

pub type Result<T> = std::result::Result<T, DataError>;
