//! `Rooms`: the rooms of a split, built lazily and shared, with their shipped episodes.

use super::*;

/// The rooms of a split and how they are observed, shared by environments.
#[pyclass(module = "navmem._native", frozen)]
pub(crate) struct Rooms {
    pub(crate) inner: Arc<SplitRooms>,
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

pub(crate) fn episode_dict<'py>(
    py: Python<'py>,
    ep: &navmem::task::Episode,
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("id", ep.id)?;
    d.set_item("scene", &ep.scene)?;
    d.set_item("room_type", ep.room_type.name())?;
    d.set_item("target", &ep.target)?;
    d.set_item("optimal_length", ep.optimal_length)?;
    Ok(d)
}
