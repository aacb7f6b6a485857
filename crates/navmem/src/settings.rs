//! [`Settings`]: where the weights, the episode files and the feature cache are, and how
//! the map-memory pipeline runs. One value replaces process-wide state: every builder
//! and [`crate::evaluate()`] takes it.

use std::path::{Path, PathBuf};

use anyhow::{bail, Result};

pub use navmem_agent::ExplorationStart;
pub use navmem_mapnav::PoseRule;
pub use navmem_mapnav::{ExplorationPolicy, Relocalization, TargetChoice};

/// How the memory agents run: the paper's pipeline by default; the other values are
/// diagnostics and controls (those that read the simulator's truth make the agent
/// privileged).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MemoryOptions {
    /// How the view is matched to graph nodes (S_f, or a diagnostic).
    pub relocalize: Relocalization,
    /// How the target node is chosen (S_o, or the oracle diagnostic).
    pub target_node: TargetChoice,
    /// Where the exploration stage starts.
    pub explore_from: ExplorationStart,
    /// Who explores (the trained explorer, or the privileged frontier planner).
    pub exploration: ExplorationPolicy,
    /// When the pose-aware memory agent trusts its memory and where it goes.
    pub pose: PoseRule,
    /// What scores views for the target in the pose-aware memory agent (the paper's
    /// memory agent keeps S_o).
    pub pose_scorer: PoseScorer,
    /// Who explores for the pose-aware memory agent (the paper's memory agent keeps the
    /// trained explorer; [`MemoryOptions::exploration`]'s diagnostic overrides both).
    pub pose_explorer: PoseExplorer,
}

/// Who explores for the pose-aware memory agent.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
pub enum PoseExplorer {
    /// The occupancy-map explorer on the camera's depth images and odometry.
    #[default]
    Map,
    /// The trained exploration policy (weights/explorer.safetensors), the paper's.
    Learned,
}

impl PoseScorer {
    /// The pose-aware agent's rule for this scorer's scores (each was chosen on the val
    /// episodes for its scorer).
    pub fn default_rule(self) -> PoseRule {
        match self {
            PoseScorer::Detector => PoseRule::DETECTOR,
            PoseScorer::So => PoseRule::default(),
        }
    }
}

impl Default for MemoryOptions {
    fn default() -> Self {
        MemoryOptions {
            relocalize: Relocalization::default(),
            target_node: TargetChoice::default(),
            explore_from: ExplorationStart::default(),
            exploration: ExplorationPolicy::default(),
            pose: PoseScorer::default().default_rule(),
            pose_scorer: PoseScorer::default(),
            pose_explorer: PoseExplorer::default(),
        }
    }
}

/// What scores the pose-aware memory agent's views for the target.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
pub enum PoseScorer {
    /// The target detector on the camera's RGB and depth images
    /// ([`Settings::detector_weights`]).
    #[default]
    Detector,
    /// S_o on the view's features (the paper's target-node network).
    So,
}

/// Where the learned agents and the trainers read each state's features.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub enum FeatureOrigin {
    /// The built-in rooms rendered and encoded by the default encoder, in the feature
    /// cache ([`Settings::cache_dir`]).
    #[default]
    Cache,
    /// A SAVN-format dataset: each scene folder's feature file `file` (e.g.
    /// `resnet18_featuremap.hdf5`, one (1, C, H, W) or (C, H, W) float array per state
    /// key), read as stored; the scenes themselves come from the same folders.
    Dataset {
        /// The dataset folder (one folder per scene).
        root: PathBuf,
        /// The feature file's name in each scene folder.
        file: String,
    },
}

/// Everything the library reads from outside: found at run time, never compiled in.
#[derive(Debug, Clone)]
pub struct Settings {
    /// The default checkpoints (`explorer`, `sf`, `so`, `baseline`, `memory`,
    /// `memory_start`, `encoder_default` `.safetensors`).
    pub weights_dir: PathBuf,
    /// The default encoder's weights (the features every policy and S_o were trained
    /// on): `$NAVMEM_ENCODER_WEIGHTS`, else the shipped `encoder_default.safetensors`; a
    /// weights folder of retrained networks keeps it.
    pub encoder_weights: PathBuf,
    /// The shipped episode files (`val.json`, `test.json`).
    pub episodes_dir: PathBuf,
    /// The feature cache.
    pub cache_dir: PathBuf,
    /// Weights of a compact encoder whose features S_f and the memory graph see instead
    /// of the default encoder's (the policies and S_o keep the default's).
    pub place_encoder: Option<PathBuf>,
    /// How the memory agents run.
    pub memory: MemoryOptions,
    /// Where the states' features come from.
    pub features: FeatureOrigin,
    /// The navigation policies' target words: SAVN's `glove_map<D>d.hdf5` (one dataset
    /// per category name) instead of the built-in GloVe 6B 50-d table. S_o keeps the
    /// built-in words it was trained on.
    pub target_words: Option<PathBuf>,
    /// Episodes an evaluation plays in lock-step with one batched policy forward per
    /// step (the baseline); 1 plays every episode on its own, in parallel over the cores.
    pub eval_batch: usize,
    /// Train on this many generated rooms ([`navmem_task::generated_training_rooms`])
    /// instead of the 80 named training rooms; validation and test keep the named rooms.
    pub train_rooms: Option<usize>,
    /// The target detector's weights (RGB + range -> per-category scores; see
    /// [`crate::detector`]): the shipped `detector.safetensors`.
    pub detector_weights: PathBuf,
    /// Actuation noise of the evaluated episodes: the probability that a MoveAhead that
    /// would succeed leaves the agent where it was while reporting success (wheels that
    /// slip; [`navmem_agent::slips`]). 0: the discrete AI2-THOR set-up as it is.
    pub motion_noise: f32,
}

/// The default [`Settings::eval_batch`].
pub const EVAL_BATCH: usize = 128;

impl Settings {
    /// The shipped weights and episodes, found in this order: `$NAVMEM_HOME`, the folder
    /// of the running program and its `../share/navmem` (an installed binary with the
    /// data beside it), then the source checkout this library was built from; the cache
    /// in `$NAVMEM_CACHE`, else `$XDG_CACHE_HOME/navmem/features`, else
    /// `~/.cache/navmem/features`.
    pub fn new() -> Result<Self> {
        Self::from_home(home()?)
    }

    /// As [`Settings::new`], with the shipped weights and episodes of `home` (a folder
    /// holding `weights/` and `episodes/`, e.g. the repository's root).
    pub fn from_home(home: impl Into<PathBuf>) -> Result<Self> {
        let home = home.into();
        if !is_home(&home) {
            bail!("{} holds no weights/ and episodes/ folders", home.display());
        }
        let mut s = Settings::new_in(&home);
        if let Some(p) = std::env::var_os("NAVMEM_ENCODER_WEIGHTS") {
            s.encoder_weights = PathBuf::from(p);
        }
        Ok(s)
    }

    fn new_in(home: &Path) -> Self {
        Settings {
            weights_dir: home.join("weights"),
            encoder_weights: home.join("weights").join("encoder_default.safetensors"),
            episodes_dir: home.join("episodes"),
            cache_dir: default_cache_dir(),
            place_encoder: None,
            memory: MemoryOptions::default(),
            features: FeatureOrigin::Cache,
            target_words: None,
            eval_batch: EVAL_BATCH,
            train_rooms: None,
            detector_weights: home.join("weights").join("detector.safetensors"),
            motion_noise: 0.0,
        }
    }

    /// A weights file a user names (`--checkpoint`): the path as given where it exists;
    /// else a relative name of a shipped file (`weights/baseline_generated.safetensors` or
    /// `baseline_generated.safetensors`) found in the weights folder, so the commands of
    /// the docs run outside the checkout; else the path as given (its error names it).
    pub fn resolve_weights(&self, file: &Path) -> PathBuf {
        if file.exists() || file.is_absolute() {
            return file.to_path_buf();
        }
        let inner = file.strip_prefix("weights").unwrap_or(file);
        let shipped = self.weights_dir.join(inner);
        if shipped.exists() {
            shipped
        } else {
            file.to_path_buf()
        }
    }

    /// Use `dir` for the default checkpoints (it must be a folder).
    pub fn with_weights_dir(mut self, dir: impl Into<PathBuf>) -> Result<Self> {
        let dir = dir.into();
        if !dir.is_dir() {
            bail!("weights folder {}: not a folder", dir.display());
        }
        // A folder of retrained networks with its own detector uses it.
        let det = dir.join("detector.safetensors");
        if det.is_file() {
            self.detector_weights = det;
        }
        self.weights_dir = dir;
        Ok(self)
    }

    /// Read the features of the SAVN-format dataset `root` from each scene folder's
    /// `file` (see [`FeatureOrigin::Dataset`]).
    pub fn with_dataset_features(mut self, root: impl Into<PathBuf>, file: &str) -> Result<Self> {
        let root = root.into();
        if !root.is_dir() {
            bail!("dataset {}: not a folder", root.display());
        }
        if file.is_empty() || file.contains(['/', '\\']) {
            bail!("feature file {file:?}: a file name inside each scene folder");
        }
        self.features = FeatureOrigin::Dataset {
            root,
            file: file.to_string(),
        };
        // A dataset's rooms have images but no depth and no detector cache: the pose-aware
        // agent scores with S_o and explores with the trained explorer there.
        self.memory.pose_scorer = PoseScorer::So;
        self.memory.pose_explorer = PoseExplorer::Learned;
        self.memory.pose = PoseScorer::So.default_rule();
        Ok(self)
    }

    /// Train on `n` generated rooms instead of the 80 named ones (4 to
    /// [`navmem_task::MAX_TRAINING_ROOMS`]); see [`Settings::train_rooms`].
    pub fn with_train_rooms(mut self, n: usize) -> Result<Self> {
        navmem_task::generated_training_rooms(n).map_err(anyhow::Error::msg)?;
        self.train_rooms = Some(n);
        Ok(self)
    }

    /// The SAVN-format dataset the scenes and features come from (None: the built-in
    /// rooms and the feature cache).
    pub fn dataset(&self) -> Option<&Path> {
        match &self.features {
            FeatureOrigin::Dataset { root, .. } => Some(root),
            FeatureOrigin::Cache => None,
        }
    }

    /// The default checkpoint of network `name` (`<weights>/<name>.safetensors`).
    pub fn checkpoint(&self, name: &str) -> PathBuf {
        self.weights_dir.join(format!("{name}.safetensors"))
    }

    /// Whether the weights folder has the equal-budget no-memory control
    /// (`baseline_control.safetensors`; the shipped weights and `reproduce`'s do).
    pub fn has_control(&self) -> bool {
        self.checkpoint("baseline_control").exists()
    }

    /// The shipped episode file of `split`.
    pub fn episodes(&self, split: navmem_task::Split) -> PathBuf {
        self.episodes_dir.join(format!("{split}.json"))
    }

    /// The memory policy for the exploration protocol: `memory` or, exploring from the
    /// episode's start, `memory_start` (trained so) where the weights folder has it.
    pub fn memory_policy_name(&self) -> &'static str {
        if self.memory.explore_from == ExplorationStart::EpisodeStart
            && self.checkpoint("memory_start").exists()
        {
            "memory_start"
        } else {
            "memory"
        }
    }
}

/// Whether `dir` holds the shipped data (weights and episodes).
fn is_home(dir: &Path) -> bool {
    dir.join("weights").is_dir() && dir.join("episodes").is_dir()
}

/// The folder with `weights/` and `episodes/` (see [`Settings::new`]).
pub fn home() -> Result<PathBuf> {
    let mut tried = Vec::new();
    if let Some(h) = std::env::var_os("NAVMEM_HOME") {
        let h = PathBuf::from(h);
        if is_home(&h) {
            return Ok(h);
        }
        bail!(
            "NAVMEM_HOME={} holds no weights/ and episodes/ folders",
            h.display()
        );
    }
    if let Some(bin) = std::env::current_exe()
        .ok()
        .and_then(|e| e.parent().map(Path::to_path_buf))
    {
        for d in [bin.clone(), bin.join("../share/navmem")] {
            if is_home(&d) {
                return Ok(d.canonicalize().unwrap_or(d));
            }
            tried.push(d);
        }
    }
    let checkout = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    if is_home(&checkout) {
        return Ok(checkout.canonicalize().unwrap_or(checkout));
    }
    tried.push(checkout);
    bail!(
        "cannot find navmem's weights/ and episodes/ (looked in {}); set NAVMEM_HOME to the \
         folder that holds them (the repository's root)",
        tried
            .iter()
            .map(|p| p.display().to_string())
            .collect::<Vec<_>>()
            .join(", ")
    )
}

/// The feature cache folder: `$NAVMEM_CACHE`, else `$XDG_CACHE_HOME/navmem/features`,
/// else `~/.cache/navmem/features`.
pub fn default_cache_dir() -> PathBuf {
    if let Some(p) = std::env::var_os("NAVMEM_CACHE") {
        return PathBuf::from(p);
    }
    let base = std::env::var_os("XDG_CACHE_HOME")
        .map(PathBuf::from)
        .or_else(|| std::env::var_os("HOME").map(|h| PathBuf::from(h).join(".cache")))
        .unwrap_or_else(|| PathBuf::from(".cache"));
    base.join("navmem").join("features")
}
