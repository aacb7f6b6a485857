//! Why a SAVN scene folder could not be read or written. Every message names the file
//! and, where there is one, the offending state key or objectId.

use std::path::PathBuf;

/// An error reading or writing SAVN's offline data.
#[derive(Debug, thiserror::Error)]
pub enum DataError {
    /// A file the scene folder needs is not there.
    #[error("{}: file not found{}", path.display(), if hint.is_empty() { String::new() } else { format!(" ({hint})") })]
    Missing {
        /// The missing file.
        path: PathBuf,
        /// What to do about it, in words (empty: no hint).
        hint: String,
    },

    /// A file exists but could not be read.
    #[error("cannot read {}: {cause}", path.display())]
    Read {
        /// The file.
        path: PathBuf,
        /// The I/O error (in the message, so not also the error's source).
        cause: std::io::Error,
    },

    /// A file could not be written.
    #[error("cannot write {}: {cause}", path.display())]
    Write {
        /// The file.
        path: PathBuf,
        /// The I/O error (in the message, so not also the error's source).
        cause: std::io::Error,
    },

    /// A file is not valid JSON.
    #[error("{}: malformed JSON: {cause}", path.display())]
    Json {
        /// The file.
        path: PathBuf,
        /// The parser's error, with its line and column (in the message).
        cause: serde_json::Error,
    },

    /// Valid JSON that is not what SAVN writes (wrong top-level type, missing field, ...).
    #[error("{}: {what}", path.display())]
    Format {
        /// The file.
        path: PathBuf,
        /// What is wrong, in words.
        what: String,
    },

    /// A state key that does not parse or lies out of range.
    #[error("{}: bad state key {key:?}: {reason}", path.display())]
    BadKey {
        /// The file.
        path: PathBuf,
        /// The key as written.
        key: String,
        /// Why it does not parse.
        reason: String,
    },

    /// The graph lists the same state twice.
    #[error("{}: state key {key:?} appears twice among the nodes", path.display())]
    DuplicateNode {
        /// The graph file.
        path: PathBuf,
        /// The repeated key.
        key: String,
    },

    /// An edge names a state that is not a node.
    #[error("{}: edge {from:?} -> {to:?}: {unknown:?} is not a node of the graph", path.display())]
    UnknownNode {
        /// The graph file.
        path: PathBuf,
        /// The edge's source key.
        from: String,
        /// The edge's target key.
        to: String,
        /// Whichever of the two is not a node.
        unknown: String,
    },

    /// An edge that no single action makes, or whose named action does not lead from its
    /// source to its target.
    #[error("{}: edge {from:?} -> {to:?}: {reason}", path.display())]
    BadEdge {
        /// The graph file.
        path: PathBuf,
        /// The edge's source key.
        from: String,
        /// The edge's target key.
        to: String,
        /// Why the edge is not valid.
        reason: String,
    },

    /// An AI2-THOR objectId that does not parse (or appears twice).
    #[error("{}: bad objectId {object_id:?}: {reason}", path.display())]
    BadObjectId {
        /// The visibility file.
        path: PathBuf,
        /// The objectId as written.
        object_id: String,
        /// What is wrong with it.
        reason: String,
    },

    /// An object's list of states it is visible from holds a bad or unknown state.
    #[error("{}: object {object_id:?} lists state {key:?}: {reason}", path.display())]
    BadVisibleState {
        /// The visibility file.
        path: PathBuf,
        /// The object.
        object_id: String,
        /// The state key as written.
        key: String,
        /// What is wrong with it.
        reason: String,
    },

    /// The scene folder's name is not an AI2-THOR scene name (`FloorPlan<N>`).
    #[error("{}: scene folder name {name:?} is not an AI2-THOR scene: {reason}", path.display())]
    BadSceneName {
        /// The scene folder.
        path: PathBuf,
        /// The folder name.
        name: String,
        /// Why it is not a scene name.
        reason: String,
    },

    /// An HDF5 file has no dataset for a state of the graph.
    #[error("{}: state {key:?} has no dataset", path.display())]
    MissingState {
        /// The HDF5 file.
        path: PathBuf,
        /// The state's key.
        key: String,
    },

    /// An HDF5 dataset has the wrong shape.
    #[error("{}: dataset {key:?} has shape {shape:?}, expected {expected}", path.display())]
    BadShape {
        /// The HDF5 file.
        path: PathBuf,
        /// The dataset's name.
        key: String,
        /// Its shape.
        shape: Vec<usize>,
        /// The shape expected, in words.
        expected: String,
    },

    /// A feature dataset holds NaN or an infinite value.
    #[error("{}: dataset {key:?} holds {value} (features must be finite)", path.display())]
    NonFinite {
        /// The HDF5 file.
        path: PathBuf,
        /// The dataset's name (the state key).
        key: String,
        /// The first value that is not finite.
        value: f32,
    },

    /// An HDF5 dataset has the wrong element type.
    #[error("{}: dataset {key:?} has type {found}, expected {expected}", path.display())]
    BadType {
        /// The HDF5 file.
        path: PathBuf,
        /// The dataset's name.
        key: String,
        /// Its element type.
        found: String,
        /// The element type expected.
        expected: String,
    },

    /// The HDF5 library failed.
    #[error("{}: HDF5 error{}: {message}", path.display(), key.as_ref().map(|k| format!(" at dataset {k:?}")).unwrap_or_default())]
    Hdf5 {
        /// The HDF5 file.
        path: PathBuf,
        /// The dataset being read, if any.
        key: Option<String>,
        /// The library's message.
        message: String,
    },

    /// A request the data cannot satisfy (e.g. images asked for without a layout).
    #[error("{what}")]
    Unsupported {
        /// The request and why it cannot be met, in words.
        what: String,
    },
}

/// A result whose error is a [`DataError`].
pub type Result<T> = std::result::Result<T, DataError>;
