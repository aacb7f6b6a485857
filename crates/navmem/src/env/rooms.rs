//! The rooms of a split as the step-by-step environments read them ([`SplitRooms`]):
//! built, rendered or encoded on first use, shared by the environments of a vector; and
//! which views an environment renders ([`Observe`]).

use super::*;

/// Which views an environment renders.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Observe {
    /// The default encoder's feature map (C x H x W, from the feature cache).
    pub features: bool,
    /// The RGB image (H x W x 3).
    pub rgb: bool,
    /// Planar depth in metres (H x W).
    pub depth: bool,
}

impl Observe {
    /// Features only.
    pub const FEATURES: Observe = Observe {
        features: true,
        rgb: false,
        depth: false,
    };
    /// RGB only.
    pub const RGB: Observe = Observe {
        features: false,
        rgb: true,
        depth: false,
    };
    /// RGB and depth.
    pub const RGBD: Observe = Observe {
        features: false,
        rgb: true,
        depth: true,
    };
}

impl FromStr for Observe {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "features" => Ok(Observe::FEATURES),
            "rgb" => Ok(Observe::RGB),
            "rgbd" => Ok(Observe::RGBD),
            "features+rgb" => Ok(Observe { features: true, ..Observe::RGB }),
            "features+rgbd" => Ok(Observe { features: true, ..Observe::RGBD }),
            _ => Err(format!(
                "observation {s:?}: expected \"features\", \"rgb\", \"rgbd\", \"features+rgb\" or \"features+rgbd\""
            )),
        }
    }
}

/// One room of a split, built on first use.
pub(super) struct Room {
    pub(super) id: SceneId,
    pub(super) nav: OnceLock<NavScene>,
    pub(super) draw: OnceLock<Option<EpisodeDraw>>,
    pub(super) features: OnceLock<Result<EnvScene, String>>,
    pub(super) render: OnceLock<RenderScene>,
}

/// The rooms of a split with what the environments read from them (shared between the
/// environments of a vector through an [`Arc`]).
pub struct SplitRooms {
    pub(super) settings: Settings,
    pub(super) split: Split,
    pub(super) observe: Observe,
    pub(super) image_size: (usize, usize),
    pub(super) rooms: Vec<Room>,
    pub(super) index: HashMap<String, usize>,
    /// Room indices per room type present in the split (RoomType::ALL order).
    pub(super) by_type: Vec<Vec<usize>>,
    pub(super) episodes: Vec<Episode>,
    pub(super) categories: Vec<&'static str>,
    pub(super) embeddings: TargetEmbeddings,
    pub(super) encoder: Mutex<Box<dyn ImageEncoder + Send>>,
    pub(super) feature_shape: [usize; 3],
}

impl SplitRooms {
    /// The built-in rooms of `split` (the paper's scheme; for training, the generated rooms
    /// of [`Settings::train_rooms`] when set), observed as `observe` with
    /// images of `image_size` (width, height); the split's shipped episodes where it has
    /// them (val, test).
    pub fn new(
        settings: Settings,
        split: Split,
        observe: Observe,
        image_size: (usize, usize),
    ) -> Result<Self> {
        let ids = crate::world::scheme_split_scenes(&settings, split, SplitScheme::default())?;
        Self::of_scenes(settings, split, ids, observe, image_size)
    }

    /// As [`Self::new`], on the split's rooms `ids` only (shipped episodes in other rooms
    /// are left out).
    pub fn of_scenes(
        settings: Settings,
        split: Split,
        ids: Vec<SceneId>,
        observe: Observe,
        image_size: (usize, usize),
    ) -> Result<Self> {
        if ids.is_empty() {
            bail!("no rooms to play in the {split} split");
        }
        let (w, h) = image_size;
        let side = 1..=2048;
        if (observe.rgb || observe.depth) && !(side.contains(&w) && side.contains(&h)) {
            bail!("image size {w} x {h}: each side must be 1 to 2048 pixels");
        }
        let scheme = SplitScheme::default();
        if let Some(id) = ids.iter().find(|id| scheme.split_of(**id) != split) {
            bail!("{} is not a room of the {split} split", id.name());
        }
        let index: HashMap<String, usize> = ids
            .iter()
            .enumerate()
            .map(|(i, id)| (id.name(), i))
            .collect();
        let episodes = match split {
            Split::Train => Vec::new(),
            _ => crate::evaluate::load_episodes(&settings, split, None)?
                .episodes
                .into_iter()
                .filter(|e| index.contains_key(&e.scene))
                .collect(),
        };
        let by_type: Vec<Vec<usize>> = RoomType::ALL
            .iter()
            .map(|&rt| {
                (0..ids.len())
                    .filter(|&i| ids[i].room_type() == rt)
                    .collect::<Vec<_>>()
            })
            .filter(|v| !v.is_empty())
            .collect();
        let mut categories: Vec<&'static str> = Vec::new();
        for rt in RoomType::ALL {
            if ids.iter().any(|id| id.room_type() == rt) {
                for t in navmem_task::targets(rt) {
                    if !categories.contains(t) {
                        categories.push(t);
                    }
                }
            }
        }
        let embeddings = crate::agents::builtin_embeddings();
        for c in &categories {
            embeddings.get(c).map_err(|e| anyhow!("{e}"))?;
        }
        let enc = load_encoder(&settings, EncoderKind::Default, None)?;
        let feature_shape = enc.output_shape();
        let rooms = ids
            .into_iter()
            .map(|id| Room {
                id,
                nav: OnceLock::new(),
                draw: OnceLock::new(),
                features: OnceLock::new(),
                render: OnceLock::new(),
            })
            .collect();
        Ok(SplitRooms {
            settings,
            split,
            observe,
            image_size,
            rooms,
            index,
            by_type,
            episodes,
            categories,
            embeddings,
            encoder: Mutex::new(enc),
            feature_shape,
        })
    }

    /// The split.
    pub fn split(&self) -> Split {
        self.split
    }
    /// Which views are rendered.
    pub fn observe(&self) -> Observe {
        self.observe
    }
    /// (width, height) of the images.
    pub fn image_size(&self) -> (usize, usize) {
        self.image_size
    }
    /// [C, H, W] of the feature observation.
    pub fn feature_shape(&self) -> [usize; 3] {
        self.feature_shape
    }
    /// The split's shipped episodes in its rooms (none for the training split).
    pub fn episodes(&self) -> &[Episode] {
        &self.episodes
    }
    /// The names of the split's rooms.
    pub fn scene_names(&self) -> Vec<String> {
        self.rooms.iter().map(|r| r.id.name()).collect()
    }
    /// The target categories of the split's room types (the target observation's index).
    pub fn categories(&self) -> &[&'static str] {
        &self.categories
    }
    /// The target word's embedding (GloVe 50-d).
    pub fn embedding(&self, category: &str) -> Result<&[f32]> {
        self.embeddings.get(category).map_err(|e| anyhow!("{e}"))
    }
    /// Length of a target embedding.
    pub fn embedding_dim(&self) -> usize {
        self.embeddings.dim()
    }

    pub(super) fn nav(&self, room: usize) -> &NavScene {
        let r = &self.rooms[room];
        r.nav.get_or_init(|| World::builtin().nav_scene(r.id))
    }

    pub(super) fn features(&self, room: usize) -> Result<&EnvScene> {
        let r = &self.rooms[room];
        r.features
            .get_or_init(|| {
                let enc = self
                    .encoder
                    .lock()
                    .map_err(|_| "the encoder's lock is poisoned")?;
                let (f, _) = scene_features(
                    &World::builtin(),
                    enc.as_ref(),
                    &self.settings.cache_dir,
                    r.id,
                )
                .map_err(|e| format!("{e:#}"))?;
                EnvScene::new(self.nav(room).clone(), f)
                    .map_err(|e| format!("{}: {e}", r.id.name()))
            })
            .as_ref()
            .map_err(|e| anyhow!("{e}"))
    }

    /// Build what observing `room` reads (its scene, features, geometry), so that the
    /// parallel steps of a vector only read: lazy builds run rayon work of their own and
    /// must not start inside another environment's step.
    pub(super) fn prepare(&self, room: usize) -> Result<()> {
        self.nav(room);
        if self.observe.features {
            self.features(room)?;
        }
        if self.observe.rgb || self.observe.depth {
            self.render_scene(room);
        }
        Ok(())
    }

    pub(super) fn render_scene(&self, room: usize) -> &RenderScene {
        let r = &self.rooms[room];
        r.render
            .get_or_init(|| RenderScene::new(&World::builtin().layout(r.id)))
    }

    /// A room index drawn as SAVN's training draws: a room type, then a room of it.
    pub(super) fn draw_room(&self, rng: &mut ChaCha8Rng) -> usize {
        let of_type = &self.by_type[rng.random_range(0..self.by_type.len())];
        of_type[rng.random_range(0..of_type.len())]
    }
}
