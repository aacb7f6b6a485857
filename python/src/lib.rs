//! `navmem._native`: the Python bindings of the navmem library. The Gymnasium classes
//! in `python/navmem/` are thin Python over these: every step, render, batch and
//! evaluation runs here, with the GIL released, and observations reach NumPy without a
//! copy (each array owns the buffer Rust wrote it into).

use std::path::PathBuf;
use std::sync::{Arc, Mutex};

use numpy::ndarray::{Array1, ArrayD, IxDyn};
use numpy::{IntoPyArray, PyReadonlyArray1, PyReadonlyArrayDyn};
use pyo3::exceptions::{PyIndexError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use navmem::agents::{make_observation_agent, AnyAgent};
use navmem::agents::{Action, EpisodeContext, Observation, View};
use navmem::env::{self, MemoryNavEnv, NavEnv, Observe, SplitRooms};
use navmem::world::SceneId;
use navmem::{AgentKind, Evaluation, Settings, Split};

/// The thread pool of this process. Rayon's global pool does not survive a fork (its
/// threads stay in the parent, and a forked child that uses it waits forever), and
/// Gymnasium's `AsyncVectorEnv` and Ray fork workers: so every call runs in a pool made
/// by the process that uses it, built again when the process id changes.
fn pool() -> Arc<rayon::ThreadPool> {
    static POOL: Mutex<Option<(u32, Arc<rayon::ThreadPool>)>> = Mutex::new(None);
    let pid = std::process::id();
    let mut slot = POOL.lock().unwrap_or_else(|p| p.into_inner());
    match slot.as_ref() {
        Some((p, pool)) if *p == pid => pool.clone(),
        _ => {
            let pool = Arc::new(
                rayon::ThreadPoolBuilder::new()
                    .thread_name(|i| format!("navmem-{i}"))
                    .build()
                    .expect("a thread pool"),
            );
            *slot = Some((pid, pool.clone()));
            pool
        }
    }
}

/// `f` in this process's pool with the GIL released.
fn run<T: Send>(py: Python<'_>, f: impl FnOnce() -> T + Send) -> T {
    let pool = pool();
    py.detach(|| pool.install(f))
}

/// A library error as a Python `ValueError` with the whole one-line chain.
fn err(e: anyhow::Error) -> PyErr {
    PyValueError::new_err(format!("{e:#}"))
}

fn settings(home: Option<PathBuf>, cache_dir: Option<PathBuf>) -> PyResult<Settings> {
    let mut s = match home {
        Some(h) => Settings::from_home(h),
        None => Settings::new(),
    }
    .map_err(err)?;
    if let Some(c) = cache_dir {
        s.cache_dir = c;
    }
    Ok(s)
}

/// `s` reading the scenes and the `features` file of the SAVN-format `dataset` where
/// one is given.
fn dataset_settings(s: Settings, dataset: Option<PathBuf>, features: &str) -> PyResult<Settings> {
    match dataset {
        Some(d) => s.with_dataset_features(d, features).map_err(err),
        None => Ok(s),
    }
}

fn parse_split(split: &str) -> PyResult<Split> {
    split
        .parse::<Split>()
        .map_err(|e| PyValueError::new_err(format!("split {split:?}: {e}")))
}

fn action(a: i64) -> PyResult<Action> {
    usize::try_from(a)
        .ok()
        .and_then(Action::from_index)
        .ok_or_else(|| PyValueError::new_err(format!("action {a}: expected 0 to 5 (MoveAhead, RotateLeft, RotateRight, LookUp, LookDown, Done)")))
}

mod agents;
mod envs;
mod evaluation;
mod memory_graph;
mod rooms;

use agents::*;
use envs::*;
use evaluation::*;
use memory_graph::*;
use rooms::*;

#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Rooms>()?;
    m.add_class::<NavCore>()?;
    m.add_class::<ExploreCore>()?;
    m.add_class::<VecNavCore>()?;
    m.add_class::<AgentCore>()?;
    m.add_class::<ExplorerCore>()?;
    m.add_class::<MemoryGraph>()?;
    m.add_function(wrap_pyfunction!(evaluate_json, m)?)?;
    m.add_function(wrap_pyfunction!(evaluate_piece, m)?)?;
    m.add_function(wrap_pyfunction!(summary_json, m)?)?;
    m.add_function(wrap_pyfunction!(episode_seed, m)?)?;
    m.add_function(wrap_pyfunction!(episode_ids, m)?)?;
    m.add(
        "ACTIONS",
        [
            "MoveAhead",
            "RotateLeft",
            "RotateRight",
            "LookUp",
            "LookDown",
            "Done",
        ],
    )?;
    Ok(())
}
