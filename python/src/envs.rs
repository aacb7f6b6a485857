//! The environments as Python sees them: one navigation or exploration episode at a time
//! (`NavCore`, `ExploreCore`) and N of them stepped at once (`VecNavCore`), with the
//! buffers their observations are written into.

use super::*;

/// The buffers of one view (or a batch of `n`), handed to NumPy without a copy.
pub(crate) struct ViewBuffers {
    pub(crate) features: Option<Vec<f32>>,
    pub(crate) rgb: Option<Vec<u8>>,
    pub(crate) depth: Option<Vec<f32>>,
}

/// An RGB image of `rooms`' size (height x width x 3) as a NumPy array.
fn rgb_array<'py>(py: Python<'py>, rooms: &SplitRooms, v: Vec<u8>) -> PyResult<Bound<'py, PyAny>> {
    let (w, h) = rooms.image_size();
    let a = ArrayD::from_shape_vec(IxDyn(&[h, w, 3]), v)
        .map_err(|e| PyValueError::new_err(e.to_string()))?;
    Ok(a.into_pyarray(py).into_any())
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
pub(crate) enum Task {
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
pub(crate) struct NavCore {
    // Boxed, like every native object's state: Python's allocator aligns objects to 16
    // bytes only.
    pub(crate) env: Box<Task>,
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

    /// The RGB image of the current view, whatever the observation (Gymnasium's
    /// `render()`: the render mode does not depend on the observation).
    fn render_rgb<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let rooms = self.env.nav().rooms().clone();
        let (w, h) = rooms.image_size();
        let mut rgb = vec![0u8; h * w * 3];
        run(py, || match self.env.as_mut() {
            Task::Plain(e) => e.observe(None, Some(&mut rgb), None),
            Task::Memory(e) => e.nav_mut().observe(None, Some(&mut rgb), None),
        })
        .map_err(err)?;
        rgb_array(py, &rooms, rgb)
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
pub(crate) struct ExploreCore {
    pub(crate) env: Box<env::ExploreEnv>,
    pub(crate) rooms: Arc<SplitRooms>,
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
    /// The RGB image of the current view, whatever the observation (see
    /// `NavCore.render_rgb`).
    fn render_rgb<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let (w, h) = self.rooms.image_size();
        let mut rgb = vec![0u8; h * w * 3];
        run(py, || self.env.observe(None, Some(&mut rgb), None)).map_err(err)?;
        rgb_array(py, &self.rooms, rgb)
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
pub(crate) struct VecNavCore {
    pub(crate) envs: Vec<NavEnv>,
    pub(crate) rooms: Arc<SplitRooms>,
    pub(crate) ended: Vec<bool>,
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
