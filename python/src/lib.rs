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

/// The rooms of a split and how they are observed, shared by environments.
#[pyclass(module = "navmem._native", frozen)]
struct Rooms {
    inner: Arc<SplitRooms>,
}

#[pymethods]
impl Rooms {
    /// The built-in rooms of `split` ("train", "val" or "test"), observed as `observation`
    /// ("features", "rgb" or "rgbd") with images of `image_size` (height, width); `scenes`
    /// restricts them to some rooms of the split; `home` is the folder with `weights/`
    /// and `episodes/` (default: `$NAVMEM_HOME` or the source checkout), `cache_dir` the
    /// feature cache.
    #[new]
    #[pyo3(signature = (split="train", observation="features", image_size=(128, 128), scenes=None, home=None, cache_dir=None))]
    fn new(
        py: Python<'_>,
        split: &str,
        observation: &str,
        image_size: (usize, usize),
        scenes: Option<Vec<String>>,
        home: Option<PathBuf>,
        cache_dir: Option<PathBuf>,
    ) -> PyResult<Self> {
        let split = parse_split(split)?;
        let observe: Observe = observation.parse().map_err(PyValueError::new_err)?;
        let settings = settings(home, cache_dir)?;
        let (h, w) = image_size;
        let ids = match scenes {
            Some(names) => Some(
                names
                    .iter()
                    .map(|n| {
                        n.parse::<SceneId>()
                            .map_err(|e| PyValueError::new_err(format!("scene {n:?}: {e}")))
                    })
                    .collect::<PyResult<Vec<_>>>()?,
            ),
            None => None,
        };
        let inner = run(py, || match ids {
            Some(ids) => SplitRooms::of_scenes(settings, split, ids, observe, (w, h)),
            None => SplitRooms::new(settings, split, observe, (w, h)),
        })
        .map_err(err)?;
        Ok(Rooms {
            inner: Arc::new(inner),
        })
    }

    /// The split's name.
    #[getter]
    fn split(&self) -> &'static str {
        self.inner.split().name()
    }
    /// Whether the views include the feature map, RGB and depth.
    #[getter]
    fn observes(&self) -> (bool, bool, bool) {
        let o = self.inner.observe();
        (o.features, o.rgb, o.depth)
    }
    /// (height, width) of the images.
    #[getter]
    fn image_size(&self) -> (usize, usize) {
        let (w, h) = self.inner.image_size();
        (h, w)
    }
    /// (C, H, W) of the feature map.
    #[getter]
    fn feature_shape(&self) -> (usize, usize, usize) {
        let [c, h, w] = self.inner.feature_shape();
        (c, h, w)
    }
    /// The split's target categories (the index of the "target" observation).
    #[getter]
    fn categories(&self) -> Vec<&'static str> {
        self.inner.categories().to_vec()
    }
    /// The split's room names.
    #[getter]
    fn scenes(&self) -> Vec<String> {
        self.inner.scene_names()
    }
    /// Number of shipped episodes in these rooms (0 for the training split).
    #[getter]
    fn num_episodes(&self) -> usize {
        self.inner.episodes().len()
    }
    /// Length of a target embedding (GloVe 50-d).
    #[getter]
    fn embedding_dim(&self) -> usize {
        self.inner.embedding_dim()
    }
    /// The embedding of a target category (float32).
    fn embedding<'py>(&self, py: Python<'py>, category: &str) -> PyResult<Bound<'py, PyAny>> {
        let v = self.inner.embedding(category).map_err(err)?.to_vec();
        Ok(Array1::from(v).into_pyarray(py).into_any())
    }
    /// Shipped episode `i` as a dict (id, scene, room_type, target, optimal_length).
    fn episode<'py>(&self, py: Python<'py>, i: usize) -> PyResult<Bound<'py, PyDict>> {
        let ep = self.inner.episodes().get(i).ok_or_else(|| {
            PyIndexError::new_err(format!(
                "episode {i}: {} shipped episodes",
                self.inner.episodes().len()
            ))
        })?;
        episode_dict(py, ep)
    }
}

fn episode_dict<'py>(py: Python<'py>, ep: &navmem::task::Episode) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("id", ep.id)?;
    d.set_item("scene", &ep.scene)?;
    d.set_item("room_type", ep.room_type.name())?;
    d.set_item("target", &ep.target)?;
    d.set_item("optimal_length", ep.optimal_length)?;
    Ok(d)
}

/// The buffers of one view (or a batch of `n`), handed to NumPy without a copy.
struct ViewBuffers {
    features: Option<Vec<f32>>,
    rgb: Option<Vec<u8>>,
    depth: Option<Vec<f32>>,
}

impl ViewBuffers {
    fn new(rooms: &SplitRooms, n: usize) -> Self {
        let o = rooms.observe();
        let [c, fh, fw] = rooms.feature_shape();
        let (w, h) = rooms.image_size();
        ViewBuffers {
            features: o.features.then(|| vec![0.0; n * c * fh * fw]),
            rgb: o.rgb.then(|| vec![0; n * h * w * 3]),
            depth: o.depth.then(|| vec![0.0; n * h * w]),
        }
    }

    /// The arrays (shapes prefixed by `batch` where given) into `d`.
    fn into_dict(
        self,
        rooms: &SplitRooms,
        batch: Option<usize>,
        d: &Bound<'_, PyDict>,
    ) -> PyResult<()> {
        let py = d.py();
        let [c, fh, fw] = rooms.feature_shape();
        let (w, h) = rooms.image_size();
        let shape =
            |s: &[usize]| -> Vec<usize> { batch.into_iter().chain(s.iter().copied()).collect() };
        let bad = |e: numpy::ndarray::ShapeError| PyValueError::new_err(e.to_string());
        if let Some(v) = self.features {
            let a = ArrayD::from_shape_vec(IxDyn(&shape(&[c, fh, fw])), v).map_err(bad)?;
            d.set_item("features", a.into_pyarray(py))?;
        }
        if let Some(v) = self.rgb {
            let a = ArrayD::from_shape_vec(IxDyn(&shape(&[h, w, 3])), v).map_err(bad)?;
            d.set_item("rgb", a.into_pyarray(py))?;
        }
        if let Some(v) = self.depth {
            let a = ArrayD::from_shape_vec(IxDyn(&shape(&[h, w])), v).map_err(bad)?;
            d.set_item("depth", a.into_pyarray(py))?;
        }
        Ok(())
    }
}

/// The navigation task, with or without the map memory.
// NavCore holds it boxed, so the variants' sizes cost nothing.
#[allow(clippy::large_enum_variant)]
enum Task {
    Plain(NavEnv),
    Memory(MemoryNavEnv),
}

impl Task {
    fn nav(&self) -> &NavEnv {
        match self {
            Task::Plain(e) => e,
            Task::Memory(e) => e.nav(),
        }
    }
}

/// One navigation environment (the task of `navmem eval`), stepped from Python; with
/// `hints`, each episode starts with the exploration stage and the map memory.
#[pyclass(module = "navmem._native")]
struct NavCore {
    // Boxed, like every native object's state: Python's allocator aligns objects to 16
    // bytes only.
    env: Box<Task>,
}

#[pymethods]
impl NavCore {
    /// An environment on `rooms`; `max_steps` replaces the room type's step limit;
    /// `hints` (a count, e.g. 3) turns on the map memory of the shipped explorer, S_f and
    /// S_o.
    #[new]
    #[pyo3(signature = (rooms, max_steps=None, hints=None))]
    fn new(
        py: Python<'_>,
        rooms: &Rooms,
        max_steps: Option<usize>,
        hints: Option<usize>,
    ) -> PyResult<Self> {
        let task = match hints {
            None => Task::Plain(NavEnv::new(rooms.inner.clone())),
            Some(k) => Task::Memory(
                run(py, || MemoryNavEnv::shipped(rooms.inner.clone(), k)).map_err(err)?,
            ),
        };
        let mut env = Box::new(task);
        match env.as_mut() {
            Task::Plain(e) => e.max_steps = max_steps,
            Task::Memory(e) => e.nav_mut().max_steps = max_steps,
        }
        Ok(NavCore { env })
    }

    /// Start shipped episode `i` of the split (with the memory: its exploration seeded
    /// as `navmem eval --seed seed` seeds it).
    #[pyo3(signature = (i, seed=0))]
    fn reset_episode(&mut self, py: Python<'_>, i: usize, seed: u64) -> PyResult<()> {
        run(py, || match self.env.as_mut() {
            Task::Plain(e) => e.reset_episode(i),
            Task::Memory(e) => e.reset_episode(i, seed),
        })
        .map_err(err)
    }

    /// Start a drawn episode: a fresh stream seeded by `seed`, or the stream's next draw.
    #[pyo3(signature = (seed=None))]
    fn reset_seeded(&mut self, py: Python<'_>, seed: Option<u64>) -> PyResult<()> {
        run(py, || match self.env.as_mut() {
            Task::Plain(e) => e.reset_seeded(seed),
            Task::Memory(e) => e.reset_seeded(seed),
        })
        .map_err(err)
    }

    /// The current view: a dict of arrays ("features", "rgb", "depth" as observed; with
    /// the memory "hints", hints x C x H x W, and "hint_nodes").
    fn observe<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let rooms = self.env.nav().rooms().clone();
        let mut b = ViewBuffers::new(&rooms, 1);
        let [c, h, w] = rooms.feature_shape();
        let mut hints = match self.env.as_ref() {
            Task::Memory(e) => Some(vec![0.0f32; e.num_hints() * c * h * w]),
            Task::Plain(_) => None,
        };
        let nodes = run(py, || match self.env.as_mut() {
            Task::Plain(e) => e
                .observe(
                    b.features.as_deref_mut(),
                    b.rgb.as_deref_mut(),
                    b.depth.as_deref_mut(),
                )
                .map(|()| None),
            Task::Memory(e) => e
                .observe(
                    b.features.as_deref_mut(),
                    b.rgb.as_deref_mut(),
                    b.depth.as_deref_mut(),
                    hints.as_deref_mut(),
                )
                .map(Some),
        })
        .map_err(err)?;
        let d = PyDict::new(py);
        b.into_dict(&rooms, None, &d)?;
        if let (Some(v), Some(nodes)) = (hints, nodes) {
            let k = nodes.len();
            let a = ArrayD::from_shape_vec(IxDyn(&[k, c, h, w]), v)
                .map_err(|e| PyValueError::new_err(e.to_string()))?;
            d.set_item("hints", a.into_pyarray(py))?;
            let n: Vec<i64> = nodes.into_iter().map(|n| n as i64).collect();
            d.set_item("hint_nodes", Array1::from(n).into_pyarray(py))?;
        }
        Ok(d)
    }

    /// Take action `a` (0-5): (reward, terminated, truncated, last_action_success, success).
    fn step(&mut self, py: Python<'_>, a: i64) -> PyResult<(f32, bool, bool, bool, bool)> {
        let a = action(a)?;
        let s = run(py, || match self.env.as_mut() {
            Task::Plain(e) => e.step(a),
            Task::Memory(e) => e.step(a),
        })
        .map_err(err)?;
        Ok((
            s.reward,
            s.terminated,
            s.truncated,
            s.last_action_success,
            s.success,
        ))
    }

    /// The running episode: a dict (id, scene, room_type, target, optimal_length) with
    /// the target's index among the split's categories.
    fn episode<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let nav = self.env.nav();
        let d = episode_dict(py, nav.episode().map_err(err)?)?;
        d.set_item("target_index", nav.target_index().map_err(err)?)?;
        Ok(d)
    }

    /// This episode's map memory (with the memory, after a reset), as a MemoryGraph.
    fn memory(&self) -> PyResult<Option<MemoryGraph>> {
        let Task::Memory(e) = self.env.as_ref() else {
            return Ok(None);
        };
        let Some(m) = e.memory() else {
            return Ok(None);
        };
        let rooms = e.nav().rooms();
        Ok(Some(MemoryGraph {
            tools: e.stage().shared_tools(),
            memory: Box::new(m.clone()),
            shape: rooms.feature_shape(),
            target: e.nav().episode().map_err(err)?.target.clone(),
            view: View::default(),
        }))
    }

    /// Actions taken in the episode.
    #[getter]
    fn steps(&self) -> usize {
        self.env.nav().steps()
    }
    /// The episode's SPL term (0 unless it succeeded).
    #[getter]
    fn spl(&self) -> f64 {
        self.env.nav().spl()
    }
}

/// One exploration environment (the paper's Eq. 1 reward, 200 steps).
#[pyclass(module = "navmem._native")]
struct ExploreCore {
    env: Box<env::ExploreEnv>,
    rooms: Arc<SplitRooms>,
}

#[pymethods]
impl ExploreCore {
    /// An exploration environment on `rooms`.
    #[new]
    fn new(rooms: &Rooms) -> Self {
        ExploreCore {
            env: Box::new(env::ExploreEnv::new(rooms.inner.clone())),
            rooms: rooms.inner.clone(),
        }
    }
    /// A run from the start of shipped episode `i` (the protocol).
    fn reset_episode(&mut self, py: Python<'_>, i: usize) -> PyResult<()> {
        run(py, || self.env.reset_episode(i)).map_err(err)
    }
    /// A run from a drawn room and start.
    #[pyo3(signature = (seed=None))]
    fn reset_seeded(&mut self, py: Python<'_>, seed: Option<u64>) -> PyResult<()> {
        run(py, || self.env.reset_seeded(seed)).map_err(err)
    }
    /// The current view (see `NavCore.observe`).
    fn observe<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let mut b = ViewBuffers::new(&self.rooms, 1);
        run(py, || {
            self.env.observe(
                b.features.as_deref_mut(),
                b.rgb.as_deref_mut(),
                b.depth.as_deref_mut(),
            )
        })
        .map_err(err)?;
        let d = PyDict::new(py);
        b.into_dict(&self.rooms, None, &d)?;
        Ok(d)
    }
    /// Take action `a`: (reward, terminated, truncated, last_action_success).
    fn step(&mut self, py: Python<'_>, a: i64) -> PyResult<(f32, bool, bool, bool)> {
        let a = action(a)?;
        let s = run(py, || self.env.step(a)).map_err(err)?;
        Ok((s.reward, s.terminated, s.truncated, s.last_action_success))
    }
    /// The room explored.
    #[getter]
    fn scene(&self) -> Option<String> {
        self.env.scene()
    }
    /// Fraction of the room's objects seen in this run.
    #[getter]
    fn objects_found(&self) -> f32 {
        self.env.objects_found()
    }
}

/// N navigation environments stepped together in Rust threads (one call per step).
#[pyclass(module = "navmem._native")]
struct VecNavCore {
    envs: Vec<NavEnv>,
    rooms: Arc<SplitRooms>,
    ended: Vec<bool>,
}

#[pymethods]
impl VecNavCore {
    /// `num_envs` environments on `rooms`.
    #[new]
    #[pyo3(signature = (rooms, num_envs, max_steps=None))]
    fn new(rooms: &Rooms, num_envs: usize, max_steps: Option<usize>) -> PyResult<Self> {
        if num_envs == 0 || num_envs > 65_536 {
            return Err(PyValueError::new_err(format!(
                "num_envs {num_envs}: must be 1 to 65536"
            )));
        }
        let envs = (0..num_envs)
            .map(|_| {
                let mut e = NavEnv::new(rooms.inner.clone());
                e.max_steps = max_steps;
                e
            })
            .collect();
        Ok(VecNavCore {
            envs,
            rooms: rooms.inner.clone(),
            ended: vec![false; num_envs],
        })
    }

    /// Reset every environment, environment i with the stream seeded by `seed + i` (or
    /// each stream's next draw): the batched views, a dict of arrays.
    #[pyo3(signature = (seed=None))]
    fn reset<'py>(&mut self, py: Python<'py>, seed: Option<u64>) -> PyResult<Bound<'py, PyDict>> {
        let n = self.envs.len();
        let mut b = ViewBuffers::new(&self.rooms, n);
        run(py, || {
            env::reset_batch(
                &mut self.envs,
                seed,
                b.features.as_deref_mut(),
                b.rgb.as_deref_mut(),
                b.depth.as_deref_mut(),
            )
        })
        .map_err(err)?;
        self.ended.fill(false);
        let d = PyDict::new(py);
        b.into_dict(&self.rooms, Some(n), &d)?;
        d.set_item("target", self.targets(py))?;
        Ok(d)
    }

    /// Step every environment with its action (an int array of N); an environment whose
    /// episode ended at the previous step is reset instead (next-step autoreset). Returns
    /// (views, rewards, terminated, truncated, info): info holds per-environment arrays
    /// "target_index", "last_action_success", "success", "spl", "optimal_length",
    /// "steps", and "reset" (which environments were reset at this step).
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        actions: PyReadonlyArray1<'py, i64>,
    ) -> PyResult<Bound<'py, pyo3::types::PyTuple>> {
        let n = self.envs.len();
        let acts = actions.as_array();
        if acts.len() != n {
            return Err(PyValueError::new_err(format!(
                "{} actions for {n} environments",
                acts.len()
            )));
        }
        let acts: Vec<Action> = acts.iter().map(|&a| action(a)).collect::<PyResult<_>>()?;
        let mut b = ViewBuffers::new(&self.rooms, n);
        let mut out = vec![None; n];
        let ended = self.ended.clone();
        run(py, || {
            env::step_batch(
                &mut self.envs,
                &acts,
                &ended,
                &mut out,
                b.features.as_deref_mut(),
                b.rgb.as_deref_mut(),
                b.depth.as_deref_mut(),
            )
        })
        .map_err(err)?;
        let mut reward = vec![0f32; n];
        let mut term = vec![false; n];
        let mut trunc = vec![false; n];
        let mut ok = vec![true; n];
        let mut success = vec![false; n];
        let mut spl = vec![0f64; n];
        let mut optimal = vec![0u32; n];
        let mut steps = vec![0u32; n];
        let mut target = vec![0i64; n];
        for i in 0..n {
            if let Some(s) = out[i] {
                reward[i] = s.reward;
                term[i] = s.terminated;
                trunc[i] = s.truncated;
                ok[i] = s.last_action_success;
                success[i] = s.success;
                self.ended[i] = s.terminated || s.truncated;
            } else {
                self.ended[i] = false;
            }
            let e = &self.envs[i];
            spl[i] = e.spl();
            steps[i] = e.steps() as u32;
            optimal[i] = e.episode().map_or(0, |ep| ep.optimal_length);
            target[i] = e.target_index().map_or(-1, |t| t as i64);
        }
        let obs = PyDict::new(py);
        b.into_dict(&self.rooms, Some(n), &obs)?;
        obs.set_item("target", Array1::from(target.clone()).into_pyarray(py))?;
        let info = PyDict::new(py);
        info.set_item("target_index", Array1::from(target).into_pyarray(py))?;
        info.set_item("last_action_success", Array1::from(ok).into_pyarray(py))?;
        info.set_item("success", Array1::from(success).into_pyarray(py))?;
        info.set_item("spl", Array1::from(spl).into_pyarray(py))?;
        info.set_item("optimal_length", Array1::from(optimal).into_pyarray(py))?;
        info.set_item("steps", Array1::from(steps).into_pyarray(py))?;
        info.set_item(
            "reset",
            Array1::from(out.iter().map(Option::is_none).collect::<Vec<_>>()).into_pyarray(py),
        )?;
        pyo3::types::PyTuple::new(
            py,
            [
                obs.into_any(),
                Array1::from(reward).into_pyarray(py).into_any(),
                Array1::from(term).into_pyarray(py).into_any(),
                Array1::from(trunc).into_pyarray(py).into_any(),
                info.into_any(),
            ],
        )
    }

    /// The target index of each environment's episode.
    fn targets<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        let t: Vec<i64> = self
            .envs
            .iter()
            .map(|e| e.target_index().map_or(-1, |t| t as i64))
            .collect();
        Array1::from(t).into_pyarray(py).into_any()
    }

    /// Number of environments.
    #[getter]
    fn num_envs(&self) -> usize {
        self.envs.len()
    }
}

/// How an [`AgentCore`] acts: on the view alone, or on the view and the memory's hints.
enum Acting {
    Observer(AnyAgent),
    Memory(Box<navmem::train::PolicyAgent>),
}

/// A trained (or random) agent acting on observations from Python: "random",
/// "baseline" or "memory" (the memory policy, acting on the view and the hints of
/// `navmem/ObjectNav-v0` with `memory=True`); the shipped checkpoint, or `checkpoint`.
#[pyclass(module = "navmem._native")]
struct AgentCore {
    agent: Acting,
    view: View,
    hints: Vec<Vec<f32>>,
    shape: [usize; 3],
}

/// An array's shape as Python writes it: "(3, 7, 7)", "(5,)".
fn py_shape(shape: &[usize]) -> String {
    match shape {
        [n] => format!("({n},)"),
        _ => format!(
            "({})",
            shape
                .iter()
                .map(usize::to_string)
                .collect::<Vec<_>>()
                .join(", ")
        ),
    }
}

/// A (C, H, W) float32 array as channels-last values, checked against `shape`.
fn hwc_view(
    a: numpy::ndarray::ArrayViewD<'_, f32>,
    shape: [usize; 3],
    what: &str,
    out: &mut Vec<f32>,
) -> PyResult<()> {
    let [c, h, w] = shape;
    if a.shape() != [c, h, w] {
        return Err(PyValueError::new_err(format!(
            "{what} of shape {}, the policy wants ({c}, {h}, {w})",
            py_shape(a.shape())
        )));
    }
    let src: Vec<f32> = a.iter().copied().collect();
    out.clear();
    navmem::train::policy::chw_to_hwc_f32(&src, c, h * w, out);
    Ok(())
}

#[pymethods]
impl AgentCore {
    #[new]
    #[pyo3(signature = (kind, checkpoint=None, greedy=false, home=None))]
    fn new(
        py: Python<'_>,
        kind: &str,
        checkpoint: Option<PathBuf>,
        greedy: bool,
        home: Option<PathBuf>,
    ) -> PyResult<Self> {
        let kind = parse_agent(kind)?;
        let s = settings(home, None)?;
        let agent = run(py, || -> anyhow::Result<Acting> {
            Ok(if kind == AgentKind::Memory {
                Acting::Memory(Box::new(navmem::agents::memory_policy_agent(
                    &s,
                    checkpoint.as_deref(),
                    greedy,
                )?))
            } else {
                Acting::Observer(make_observation_agent(
                    &s,
                    kind,
                    checkpoint.as_deref(),
                    greedy,
                )?)
            })
        })
        .map_err(err)?;
        let shape = match &agent {
            Acting::Observer(AnyAgent::Policy(p)) => p.feature_shape(),
            Acting::Memory(p) => p.feature_shape(),
            Acting::Observer(_) => [0, 0, 0],
        };
        Ok(AgentCore {
            agent,
            view: View::default(),
            hints: Vec::new(),
            shape,
        })
    }

    /// Hints the agent reads per view (0 but for the memory agent).
    #[getter]
    fn num_hints(&self) -> usize {
        match &self.agent {
            Acting::Memory(p) => p.num_hints(),
            Acting::Observer(_) => 0,
        }
    }

    /// Start an episode towards `target` with the agent's randomness seeded by `seed`
    /// (`navmem.episode_seed(seed, episode_id)` reproduces `navmem eval`).
    fn reset(&mut self, target: &str, seed: u64) -> PyResult<()> {
        match &mut self.agent {
            Acting::Observer(a) => a
                .observation_agent()
                .expect("built as an observation agent")
                .begin(&EpisodeContext {
                    target,
                    seed,
                    experience: None,
                }),
            Acting::Memory(p) => p.begin_navigation(target, seed),
        }
        .map_err(|e| PyValueError::new_err(e.to_string()))
    }

    /// The next action (0-5) from the view's feature map (C x H x W float32; ignored by
    /// the random agent), the step count, whether the last action succeeded and, for the
    /// memory agent, the hints (k x C x H x W).
    #[pyo3(signature = (features, step, last_action_success=true, hints=None))]
    fn act(
        &mut self,
        py: Python<'_>,
        features: Option<PyReadonlyArrayDyn<'_, f32>>,
        step: usize,
        last_action_success: bool,
        hints: Option<PyReadonlyArrayDyn<'_, f32>>,
    ) -> PyResult<usize> {
        self.view.features.clear();
        let needs_view = self.shape[0] > 0;
        match features {
            Some(f) if needs_view => hwc_view(
                f.as_array(),
                self.shape,
                "features",
                &mut self.view.features,
            )?,
            None if needs_view => {
                return Err(PyValueError::new_err(
                    "this agent needs the view's features",
                ))
            }
            _ => {}
        }
        if let Acting::Memory(p) = &self.agent {
            let k = p.num_hints();
            let h = hints.ok_or_else(|| {
                PyValueError::new_err(
                    "the memory agent needs the hints (navmem/ObjectNav-v0 with memory=True)",
                )
            })?;
            let h = h.as_array();
            if h.ndim() != 4 || h.shape()[0] != k {
                return Err(PyValueError::new_err(format!(
                    "hints of shape {}, the policy wants ({k}, C, H, W)",
                    py_shape(h.shape())
                )));
            }
            self.hints.resize(k, Vec::new());
            for (i, out) in self.hints.iter_mut().enumerate() {
                hwc_view(
                    h.index_axis(numpy::ndarray::Axis(0), i),
                    self.shape,
                    "a hint",
                    out,
                )?;
            }
        }
        let view = &self.view;
        let maps: Vec<&[f32]> = self.hints.iter().map(Vec::as_slice).collect();
        let agent = &mut self.agent;
        let a = run(py, || match agent {
            Acting::Observer(a) => a
                .observation_agent()
                .expect("built as an observation agent")
                .act(&Observation {
                    view,
                    step,
                    last_action_success,
                }),
            Acting::Memory(p) => {
                let probs = p.probabilities_with_hints(&view.features, &maps);
                p.choose(&probs)
            }
        });
        Ok(a.index())
    }
}

/// The map memory of one exploration: the graph over its views (node i = the view
/// after i actions; temporal edges between consecutive nodes, shortcuts where S_f says
/// "same place"), S_o's target node for the target category and every node's route to
/// it. Built from an exploration's views, or taken from `navmem/ObjectNav-v0` with
/// `memory=True` (`env.unwrapped.memory`).
#[pyclass(module = "navmem._native")]
struct MemoryGraph {
    tools: Arc<navmem::memory::MemoryTools>,
    memory: Box<navmem::memory::EpisodeMemory>,
    shape: [usize; 3],
    target: String,
    view: View,
}

#[pymethods]
impl MemoryGraph {
    /// The memory of an exploration: `features` (N x C x H x W float32, the view at each
    /// step, the start first), `actions` (N - 1, `actions[i]` taken after view i),
    /// `success` (N - 1, whether each action moved or turned the agent), for the target
    /// category `target`; S_f and S_o are the shipped ones (under `home`).
    #[new]
    #[pyo3(signature = (features, actions, success, target, home=None))]
    fn new(
        py: Python<'_>,
        features: PyReadonlyArrayDyn<'_, f32>,
        actions: Vec<i64>,
        success: Vec<bool>,
        target: String,
        home: Option<PathBuf>,
    ) -> PyResult<Self> {
        let f = features.as_array();
        if f.ndim() != 4 || f.shape()[0] == 0 {
            return Err(PyValueError::new_err(format!(
                "features of shape {}: expected (N, C, H, W) with N >= 1",
                py_shape(f.shape())
            )));
        }
        let shape = [f.shape()[1], f.shape()[2], f.shape()[3]];
        let mut views = Vec::with_capacity(f.shape()[0]);
        for i in 0..f.shape()[0] {
            let mut v = View::default();
            hwc_view(
                f.index_axis(numpy::ndarray::Axis(0), i),
                shape,
                "a view",
                &mut v.features,
            )?;
            views.push(v);
        }
        let actions = actions
            .into_iter()
            .map(action)
            .collect::<PyResult<Vec<_>>>()?;
        let exp = navmem::agents::Experience {
            views,
            actions,
            success,
        };
        let s = settings(home, None)?;
        let (tools, memory) = run(py, || -> anyhow::Result<_> {
            let tools = Arc::new(navmem::agents::memory_tools(&s, &[])?);
            let words = navmem::agents::builtin_embeddings();
            let m = navmem::memory::EpisodeMemory::build(&tools, &words, &target, &exp, None)
                .map_err(|e| anyhow::anyhow!("{e}"))?;
            Ok((tools, m))
        })
        .map_err(err)?;
        Ok(MemoryGraph {
            tools,
            memory: Box::new(memory),
            shape,
            target,
            view: View::default(),
        })
    }

    /// Number of nodes (one per view of the exploration).
    #[getter]
    fn num_nodes(&self) -> usize {
        self.memory.len()
    }
    /// The target category.
    #[getter]
    fn target(&self) -> &str {
        &self.target
    }
    /// The target node: the node whose view S_o scores highest for the target.
    #[getter]
    fn target_node(&self) -> usize {
        self.memory.target
    }
    /// S_o's probability that each node's view sees the target (float32, one per node).
    #[getter]
    fn target_scores<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        Array1::from(self.memory.target_scores.clone())
            .into_pyarray(py)
            .into_any()
    }
    /// The exploration's actions (`actions[i]` led from node i to node i + 1).
    #[getter]
    fn actions(&self) -> Vec<usize> {
        self.memory.actions.iter().map(|a| a.index()).collect()
    }
    /// The edges: (a, b, "temporal" | "shortcut") with a < b.
    fn edges(&self) -> Vec<(usize, usize, &'static str)> {
        self.memory
            .graph
            .edges()
            .into_iter()
            .map(|(a, b, k)| {
                let kind = match k {
                    navmem::memory::EdgeKind::Temporal => "temporal",
                    navmem::memory::EdgeKind::Shortcut => "shortcut",
                };
                (a.min(b), a.max(b), kind)
            })
            .collect()
    }
    /// Number of shortcut edges.
    #[getter]
    fn shortcut_count(&self) -> usize {
        self.memory.graph.shortcut_count()
    }
    /// The view of node `i` (C x H x W float32).
    fn node_features<'py>(&self, py: Python<'py>, i: usize) -> PyResult<Bound<'py, PyAny>> {
        if i >= self.memory.len() {
            return Err(PyIndexError::new_err(format!(
                "node {i}: the memory has {} nodes",
                self.memory.len()
            )));
        }
        let [c, h, w] = self.shape;
        let mut chw = Vec::with_capacity(c * h * w);
        navmem::train::policy::hwc_to_chw(self.memory.node_features(i), c, h * w, &mut chw);
        let a = ArrayD::from_shape_vec(IxDyn(&[c, h, w]), chw)
            .map_err(|e| PyValueError::new_err(e.to_string()))?;
        Ok(a.into_pyarray(py).into_any())
    }
    /// The shortest route from node `i` to the target node (the nodes, `i` first, the
    /// target last; `[i]` when no route joins them).
    fn route(&self, i: usize) -> PyResult<Vec<usize>> {
        if i >= self.memory.len() {
            return Err(PyIndexError::new_err(format!(
                "node {i}: the memory has {} nodes",
                self.memory.len()
            )));
        }
        let mut out = vec![i];
        let mut n = i;
        while n != self.memory.target && out.len() <= self.memory.len() {
            let next = self.memory.routes.next_hop(n);
            if next == n {
                break;
            }
            out.push(next);
            n = next;
        }
        Ok(out)
    }
    /// The top-k nodes S_f matches to the view `features` (C x H x W), best first:
    /// [(node, score)].
    #[pyo3(signature = (features, k=3))]
    fn relocalize(
        &mut self,
        py: Python<'_>,
        features: PyReadonlyArrayDyn<'_, f32>,
        k: usize,
    ) -> PyResult<Vec<(usize, f32)>> {
        self.set_view(&features)?;
        let (m, t, v) = (&self.memory, &self.tools, &self.view);
        run(py, || m.relocalize(t, v, k)).map_err(|e| PyValueError::new_err(e.to_string()))
    }
    /// The memory policy's hints for the view `features`: for each of the top-k
    /// relocalisation candidates, (candidate, score, next node on its route to the
    /// target, route length).
    #[pyo3(signature = (features, k=3))]
    fn hints(
        &mut self,
        py: Python<'_>,
        features: PyReadonlyArrayDyn<'_, f32>,
        k: usize,
    ) -> PyResult<Vec<(usize, f32, usize, f32)>> {
        self.set_view(&features)?;
        let (m, t, v) = (&self.memory, &self.tools, &self.view);
        let hs = run(py, || m.hints(t, v, k)).map_err(|e| PyValueError::new_err(e.to_string()))?;
        Ok(hs
            .into_iter()
            .map(|h| (h.candidate, h.score, h.next, h.route_length))
            .collect())
    }
    fn __repr__(&self) -> String {
        format!(
            "MemoryGraph({} nodes, {} shortcuts, target {} at node {})",
            self.memory.len(),
            self.memory.graph.shortcut_count(),
            self.target,
            self.memory.target
        )
    }
}

impl MemoryGraph {
    /// The query view of `relocalize` and `hints`, checked against the memory's views.
    fn set_view(&mut self, features: &PyReadonlyArrayDyn<'_, f32>) -> PyResult<()> {
        hwc_view(
            features.as_array(),
            self.shape,
            "features",
            &mut self.view.features,
        )
    }
}

/// The shipped (or a given) exploration policy acting on observations from Python.
#[pyclass(module = "navmem._native")]
struct ExplorerCore {
    // Boxed: the policy's buffers are 64-byte aligned, more than Python's allocator gives
    // a pyclass, so it must not live inline in the Python object.
    policy: Box<navmem::train::PolicyAgent>,
    view: View,
}

#[pymethods]
impl ExplorerCore {
    #[new]
    #[pyo3(signature = (checkpoint=None, greedy=false, home=None))]
    fn new(
        py: Python<'_>,
        checkpoint: Option<PathBuf>,
        greedy: bool,
        home: Option<PathBuf>,
    ) -> PyResult<Self> {
        let s = settings(home, None)?;
        let choice = navmem::agents::action_choice(greedy);
        let policy = run(py, || {
            navmem::agents::load_policy(&s, "explorer", checkpoint.as_deref())
        })
        .map_err(err)?;
        Ok(ExplorerCore {
            policy: Box::new(navmem::train::PolicyAgent::new(
                "explorer", policy, None, choice,
            )),
            view: View::default(),
        })
    }

    /// Start exploring a new room, the randomness seeded by `seed`.
    fn reset(&mut self, seed: u64) -> PyResult<()> {
        navmem::agents::Explorer::begin(self.policy.as_mut(), seed)
            .map_err(|e| PyValueError::new_err(e.to_string()))
    }

    /// The next action (0-5) from the view's feature map (C x H x W float32).
    #[pyo3(signature = (features, step, last_action_success=true))]
    fn act(
        &mut self,
        py: Python<'_>,
        features: PyReadonlyArrayDyn<'_, f32>,
        step: usize,
        last_action_success: bool,
    ) -> PyResult<usize> {
        let shape = self.policy.feature_shape();
        hwc_view(
            features.as_array(),
            shape,
            "features",
            &mut self.view.features,
        )?;
        let view = &self.view;
        let policy = &mut self.policy;
        let a = run(py, || {
            navmem::agents::Explorer::act(
                policy.as_mut(),
                &Observation {
                    view,
                    step,
                    last_action_success,
                },
            )
        });
        Ok(a.index())
    }
}

fn parse_agent(kind: &str) -> PyResult<AgentKind> {
    Ok(match kind {
        "random" => AgentKind::Random,
        "oracle" => AgentKind::Oracle,
        "baseline" => AgentKind::Baseline,
        "control" => AgentKind::Control,
        "memory" => AgentKind::Memory,
        "planner" => AgentKind::Planner,
        "pose-memory" => AgentKind::PoseMemory,
        _ => {
            return Err(PyValueError::new_err(format!(
                "agent {kind:?}: expected random, oracle, baseline, control, memory, planner or pose-memory"
            )))
        }
    })
}

#[allow(clippy::too_many_arguments)]
fn evaluation(
    split: &str,
    seed: u64,
    seeds: u64,
    sample: Option<usize>,
    episodes: Option<PathBuf>,
    checkpoint: Option<PathBuf>,
    greedy: bool,
) -> PyResult<Evaluation> {
    if seeds == 0 || seeds > 1000 {
        return Err(PyValueError::new_err(format!(
            "seeds {seeds}: must be 1 to 1000"
        )));
    }
    let mut e = Evaluation::new(parse_split(split)?, seeds);
    e.seeds = seed..seed + seeds;
    e.sample = sample;
    e.episodes = episodes;
    e.learned.checkpoint = checkpoint;
    e.learned.greedy = greedy;
    Ok(e)
}

fn explore_from(settings: &mut Settings, from: &str) -> PyResult<()> {
    settings.memory.explore_from = match from {
        "start" => navmem::agents::ExplorationStart::EpisodeStart,
        "random" => navmem::agents::ExplorationStart::Random,
        _ => {
            return Err(PyValueError::new_err(format!(
                "explore_from {from:?}: expected \"start\" or \"random\""
            )))
        }
    };
    Ok(())
}

/// Table 1's figures of `agent` on the split's shipped episodes, as the JSON of `navmem
/// eval --json` (a string; `navmem.evaluate` parses it).
#[pyfunction]
#[pyo3(signature = (agent, split="test", seeds=1, seed=0, sample=None, episodes=None, checkpoint=None, greedy=false, alone=false, explore_from="start", home=None, cache_dir=None, dataset=None, features=navmem::data::RESNET18_FEATURES_FILE))]
#[allow(clippy::too_many_arguments)]
fn evaluate_json(
    py: Python<'_>,
    agent: &str,
    split: &str,
    seeds: u64,
    seed: u64,
    sample: Option<usize>,
    episodes: Option<PathBuf>,
    checkpoint: Option<PathBuf>,
    greedy: bool,
    alone: bool,
    explore_from: &str,
    home: Option<PathBuf>,
    cache_dir: Option<PathBuf>,
    dataset: Option<PathBuf>,
    features: &str,
) -> PyResult<String> {
    let kind = parse_agent(agent)?;
    let mut s = dataset_settings(settings(home, cache_dir)?, dataset, features)?;
    self::explore_from(&mut s, explore_from)?;
    let e = evaluation(split, seed, seeds, sample, episodes, checkpoint, greedy)?;
    let kinds = kind.with_companions(alone);
    run(py, || -> anyhow::Result<String> {
        let rows = navmem::evaluate(&s, &kinds, &e)?;
        Ok(navmem::evaluate::summary_json(&rows, e.split, e.seeds.start)?.to_string())
    })
    .map_err(err)
}

/// The outcomes of `agent` on the shipped episodes `ids` with evaluation seed `seed`:
/// a list of (room_type, success, optimal_length, path_length), in the order of `ids`
/// (one piece of an evaluation spread over workers; `summary_json` joins them).
#[pyfunction]
#[pyo3(signature = (agent, ids, seed, split="test", episodes=None, checkpoint=None, greedy=false, explore_from="start", home=None, cache_dir=None, dataset=None, features="resnet18_featuremap.hdf5"))]
#[allow(clippy::too_many_arguments)]
fn evaluate_piece(
    py: Python<'_>,
    agent: &str,
    ids: Vec<usize>,
    seed: u64,
    split: &str,
    episodes: Option<PathBuf>,
    checkpoint: Option<PathBuf>,
    greedy: bool,
    explore_from: &str,
    home: Option<PathBuf>,
    cache_dir: Option<PathBuf>,
    dataset: Option<PathBuf>,
    features: &str,
) -> PyResult<Vec<(String, bool, u32, u32)>> {
    let kind = parse_agent(agent)?;
    let mut s = dataset_settings(settings(home, cache_dir)?, dataset, features)?;
    self::explore_from(&mut s, explore_from)?;
    let e = evaluation(split, seed, 1, None, episodes, checkpoint, greedy)?;
    let out = run(py, || {
        navmem::evaluate::evaluate_piece(&s, kind, &e, &ids, seed)
    })
    .map_err(err)?;
    Ok(out
        .into_iter()
        .map(|o| {
            (
                o.room_type.name().to_string(),
                o.success,
                o.optimal_length,
                o.path_length,
            )
        })
        .collect())
}

/// The JSON of `navmem eval --json` for one agent from its outcomes per seed (each a
/// list of (room_type, success, optimal_length, path_length) in episode order).
#[pyfunction]
fn summary_json(
    agent: &str,
    split: &str,
    seeds: Vec<u64>,
    outcomes: Vec<Vec<(String, bool, u32, u32)>>,
) -> PyResult<String> {
    let split = parse_split(split)?;
    // The pieces were played with the default memory options (evaluate_piece's settings).
    let options = navmem::MemoryOptions::default();
    let kind = parse_agent(agent)?;
    let (name, labels) = (
        navmem::agents::played_name_of(&options, kind),
        navmem::agents::privileged_labels_of(&options, kind),
    );
    if seeds.is_empty() || seeds.len() != outcomes.len() {
        return Err(PyValueError::new_err(format!(
            "{} seeds, {} outcome lists",
            seeds.len(),
            outcomes.len()
        )));
    }
    let mut reports = Vec::new();
    for per_seed in &outcomes {
        let os = per_seed
            .iter()
            .map(|(rt, success, l, p)| {
                let room_type = navmem::world::RoomType::ALL
                    .into_iter()
                    .find(|r| r.name() == rt)
                    .ok_or_else(|| PyValueError::new_err(format!("room type {rt:?}")))?;
                Ok(navmem::evaluate::EpisodeOutcome {
                    room_type,
                    success: *success,
                    optimal_length: *l,
                    path_length: *p,
                })
            })
            .collect::<PyResult<Vec<_>>>()?;
        reports.push(navmem::evaluate::Report::new(&name, &os));
    }
    let first = seeds[0];
    let summary = navmem::evaluate::SeedSummary::new(seeds, reports).with_privileged(&labels);
    navmem::evaluate::summary_json(&[summary], split, first)
        .map(|v| v.to_string())
        .map_err(err)
}

/// The agent's seed in episode `id` of an evaluation with seed `seed` (as `navmem eval`).
#[pyfunction]
fn episode_seed(seed: u64, id: usize) -> u64 {
    navmem::evaluate::episode_seed(seed, id)
}

/// The ids of the split's episodes (an even `sample` of them where given): the shipped
/// set, read without loading rooms, or with `dataset` the episodes drawn from its scenes
/// (as `navmem eval --dataset`).
#[pyfunction]
#[pyo3(signature = (split="test", sample=None, home=None, dataset=None))]
fn episode_ids(
    split: &str,
    sample: Option<usize>,
    home: Option<PathBuf>,
    dataset: Option<PathBuf>,
) -> PyResult<Vec<usize>> {
    let s = dataset_settings(
        settings(home, None)?,
        dataset,
        navmem::data::RESNET18_FEATURES_FILE,
    )?;
    let split = parse_split(split)?;
    let all = match s.dataset() {
        None => {
            navmem::load_episodes(&s, split, None)
                .map_err(err)?
                .episodes
        }
        Some(root) => {
            navmem::evaluate::episodes_and_scenes(&s, split, None, None, Some(root), false)
                .map_err(err)?
                .0
        }
    };
    let eps = match sample {
        Some(0) => return Err(PyValueError::new_err("a sample of 0 episodes")),
        Some(n) => navmem::evaluate::sample_episodes(&all, n),
        None => all,
    };
    Ok(eps.iter().map(|e| e.id).collect())
}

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
