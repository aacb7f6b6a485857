//! `MemoryGraph`: the map memory of an exploration, built and queried from Python.

use super::*;

/// The map memory of one exploration: the graph over its views (node i = the view
/// after i actions; temporal edges between consecutive nodes, shortcuts where S_f says
/// "same place"), S_o's target node for the target category and every node's route to
/// it. Built from an exploration's views, or taken from `navmem/ObjectNav-v0` with
/// `memory=True` (`env.unwrapped.memory`).
#[pyclass(module = "navmem._native")]
pub(crate) struct MemoryGraph {
    pub(crate) tools: Arc<navmem::memory::MemoryTools>,
    pub(crate) memory: Box<navmem::memory::EpisodeMemory>,
    pub(crate) shape: [usize; 3],
    pub(crate) target: String,
    pub(crate) view: View,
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
            let tools = Arc::new(navmem::agents::memory_tools(
                &s,
                &[],
                navmem::memory::TargetScorer::So,
            )?);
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
