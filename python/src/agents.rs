//! `AgentCore`: the shipped policies acting on the environments' observations.
//!
//! `ExplorerCore`: the shipped explorer acting on exploration observations.

use super::*;

/// How an [`AgentCore`] acts: on the view alone, or on the view and the memory's hints.
pub(crate) enum Acting {
    Observer(AnyAgent),
    Memory(Box<navmem::train::PolicyAgent>),
}

/// A trained (or random) agent acting on observations from Python: "random",
/// "baseline" or "memory" (the memory policy, acting on the view and the hints of
/// `navmem/ObjectNav-v0` with `memory=True`); the shipped checkpoint, or `checkpoint`.
#[pyclass(module = "navmem._native")]
pub(crate) struct AgentCore {
    pub(crate) agent: Acting,
    pub(crate) view: View,
    pub(crate) hints: Vec<Vec<f32>>,
    pub(crate) shape: [usize; 3],
}

/// An array's shape as Python writes it: "(3, 7, 7)", "(5,)".
pub(crate) fn py_shape(shape: &[usize]) -> String {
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
pub(crate) fn hwc_view(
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

/// The shipped (or a given) exploration policy acting on observations from Python.
#[pyclass(module = "navmem._native")]
pub(crate) struct ExplorerCore {
    // Boxed: the policy's buffers are 64-byte aligned, more than Python's allocator gives
    // a pyclass, so it must not live inline in the Python object.
    pub(crate) policy: Box<navmem::train::PolicyAgent>,
    pub(crate) view: View,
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
