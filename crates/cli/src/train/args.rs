//! The flags of `navmem train ...`.

use super::*;

/// Options shared by the policy trainers (baseline, explorer).
#[derive(Args, Debug, Clone)]
pub struct PolicyTrainArgs {
    /// A2C configuration (TOML; every field optional, defaults are SAVN's).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Frame budget (overrides the config's total_frames).
    #[arg(long)]
    pub frames: Option<u64>,
    /// Run folder: config.toml, metrics.jsonl, last/best.safetensors, learning_curve.png,
    /// train_scenes.json (the training rooms' names).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Continue the run in --out from its last checkpoint.
    #[arg(long)]
    pub resume: bool,
    /// Learning rate (overrides the config).
    #[arg(long)]
    pub lr: Option<f64>,
    /// Parallel episodes (overrides the config).
    #[arg(long)]
    pub num_envs: Option<usize>,
    #[arg(long)]
    pub seed: Option<u64>,
    /// Validate and checkpoint every this many frames (overrides the config).
    #[arg(long)]
    pub checkpoint_every: Option<u64>,
    /// Feature cache folder (default: $NAVMEM_CACHE or ~/.cache/navmem/features).
    #[arg(long)]
    pub cache: Option<PathBuf>,
    /// Print the summary as JSON.
    #[arg(long)]
    pub json: bool,
    /// Trainer: synchronous batched A2C (default, faster here), or SAVN's asynchronous A3C
    /// with --num-envs worker threads of one episode each (baseline only).
    #[arg(long, value_enum, default_value = "a2c")]
    pub mode: TrainerMode,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum TrainerMode {
    A2c,
    A3c,
}

#[derive(Subcommand)]
pub enum TrainWhat {
    /// Train the compact default image encoder on rendered images of the training rooms
    /// (visible-object categories + coarse depth), validate it on the val rooms, and write
    /// f16 safetensors weights plus a JSON report beside them.
    Encoder {
        /// Training images (random states spread evenly over the 80 training rooms).
        #[arg(long, default_value_t = navmem::train::TrainConfig::default().images)]
        images: usize,
        #[arg(long, default_value_t = navmem::train::TrainConfig::default().epochs)]
        epochs: usize,
        /// Weights file (default: the shipped weights/encoder_default.safetensors).
        #[arg(long)]
        out: Option<PathBuf>,
        #[arg(long, default_value_t = navmem::train::TrainConfig::default().seed)]
        seed: u64,
        /// Weight of the place term (InfoNCE between views one action apart, other views
        /// of the same rooms as negatives); 0 trains on objects and depth only.
        #[arg(long, default_value_t = navmem::train::TrainConfig::default().place_weight)]
        place_weight: f32,
        /// Channels of the output map (the last conv layer; default 32). More channels
        /// give objects and places room side by side at more bytes per cached state.
        #[arg(long)]
        channels: Option<usize>,
        /// Print the full report as JSON.
        #[arg(long)]
        json: bool,
    },
    /// Train the no-memory baseline (SAVN's A3C LSTM navigation policy, synchronous
    /// batched A2C) on the training rooms, validating on val episodes.
    Baseline {
        #[command(flatten)]
        args: PolicyTrainArgs,
        /// Validation episodes (an even sample of the shipped val episodes).
        #[arg(long, default_value_t = 200)]
        val_episodes: usize,
        /// Warm start from a baseline checkpoint: its weights, with the frames, Adam and
        /// the episodes afresh. The equal-budget no-memory control is the baseline
        /// fine-tuned so, as long as the memory policy (`--init-from
        /// weights/baseline.safetensors --frames 300000 --lr 5e-4`).
        #[arg(long)]
        init_from: Option<PathBuf>,
    },
    /// Train S_f, the place-similarity network (siamese; self-supervised from random walks
    /// in the training rooms: < 2 steps apart along the walk = same place), and report
    /// precision / recall / ROC-AUC and place retrieval on the val rooms.
    Similarity {
        #[command(flatten)]
        sim: SimilarityArgs,
        /// Label pairs by the simulator's true shortest-path distance instead of the walk.
        #[arg(long)]
        true_distance: bool,
    },
    /// Train the target detector (RGB + range image -> per target category and cell of
    /// an 8 x 8 grid: is that category there within 1.5 m?) on rendered views of the
    /// training rooms and generated rooms, labelled by the renderer's instance ids and
    /// depth; per-category AUC, precision / recall and the top-1 view per room on every
    /// state of the val rooms.
    Detector {
        /// Random views per training room.
        #[arg(long, default_value_t = 250)]
        views_per_room: usize,
        /// Generated training rooms added to the training rooms (0: none).
        #[arg(long, default_value_t = 80)]
        generated_rooms: usize,
        #[arg(long, default_value_t = navmem::train::DetectorTrainConfig::default().epochs)]
        epochs: usize,
        #[arg(long, default_value_t = navmem::train::DetectorTrainConfig::default().seed)]
        seed: u64,
        /// Weights file (default: the run's checkpoint folder's detector.safetensors).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Print the full report as JSON.
        #[arg(long)]
        json: bool,
    },
    /// Train S_o, the object-to-image network (is an object of the target word visible in
    /// this state?), on the visible-object maps of the training rooms; AUC on val.
    ObjectSimilarity {
        #[command(flatten)]
        sim: SimilarityArgs,
        /// Width of the per-position MLP (its second layer is half as wide).
        #[arg(long, default_value_t = navmem::train::similarity::OBJECT_HIDDEN)]
        width: usize,
    },
    /// Train the memory-guided navigation policy (paper Fig. 3b: the baseline network plus
    /// a branch for the features of the 3 next-step nodes of the map memory), with the
    /// baseline's trainer, budget and episodes; graphs come from a pool of explorations of
    /// each training room by the trained explorer. Validation runs the whole pipeline
    /// (explore 200 steps, build, navigate) on val episodes.
    Memory {
        #[command(flatten)]
        args: PolicyTrainArgs,
        /// Validation episodes (an even sample of the shipped val episodes).
        #[arg(long, default_value_t = 200)]
        val_episodes: usize,
        /// Explorations per training room in the graph pool.
        #[arg(long, default_value_t = 4)]
        pool: usize,
        /// Explorer checkpoint (default: the shipped weights/explorer.safetensors).
        #[arg(long)]
        explorer: Option<PathBuf>,
        /// Warm start from a baseline checkpoint: its weights plus a hint branch that starts
        /// silent (hint convs = the image conv, their fusion rows zero).
        #[arg(long)]
        init_from: Option<PathBuf>,
    },
    /// Train the exploration policy (the baseline network without the target branch,
    /// reward Eq. 1, 200-step runs) on the training rooms, validating on the val rooms.
    Explorer {
        #[command(flatten)]
        args: PolicyTrainArgs,
        /// Seeded validation runs per val room.
        #[arg(long, default_value_t = 2)]
        val_runs: usize,
        /// Add this much reward for entering every position of a room once, split evenly
        /// over its positions (overrides the config's exploration_position_bonus; default
        /// 0: the paper's Eq. 1, objects only).
        #[arg(long)]
        position_bonus: Option<f32>,
    },
}

/// Options of the S_f / S_o trainers.
#[derive(Args, Debug, Clone)]
pub struct SimilarityArgs {
    /// Training steps of 256 samples (default: S_f 3,000; S_o 12,000).
    #[arg(long)]
    pub steps: Option<usize>,
    #[arg(long, default_value_t = navmem::train::similarity::SimilarityConfig::default().lr)]
    pub lr: f64,
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Weights file (default: the shipped weights/sf.safetensors or weights/so.safetensors).
    #[arg(long)]
    pub out: Option<PathBuf>,
    #[arg(long)]
    pub cache: Option<PathBuf>,
    #[arg(long)]
    pub json: bool,
}

impl SimilarityArgs {
    /// The training settings; `default_steps` where `--steps` is not given.
    pub(super) fn config(
        &self,
        default_steps: usize,
    ) -> navmem::train::similarity::SimilarityConfig {
        navmem::train::similarity::SimilarityConfig {
            steps: self.steps.unwrap_or(default_steps),
            lr: self.lr,
            seed: self.seed,
            progress: !self.json,
            ..Default::default()
        }
    }
    pub(super) fn banks(&self, settings: &Settings) -> Result<(SceneBank, SceneBank)> {
        let load = |sp| -> Result<SceneBank> {
            Ok(SceneBank::new(Arc::new(navmem::features::env_scenes(
                settings,
                &navmem::world::split_scenes(settings, sp)?,
                self.cache.as_deref(),
                !self.json,
            )?)))
        };
        Ok((load(Split::Train)?, load(Split::Val)?))
    }
}
