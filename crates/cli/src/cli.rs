//! The `navmem` command's flags: `Cli` (the global flags), `Command` (one variant per
//! subcommand) and their value enums.

use std::path::PathBuf;

use clap::{Parser, Subcommand, ValueEnum};

use navmem::task::{Split, SplitScheme};
use navmem::world::{RoomType, SceneId, StateKey};

use navmem::AgentKind;

use crate::{explore_cmd, report_cmd, train};

/// The help heading of the flags that only the map-memory pipeline reads.
const MEMORY_FLAGS: &str =
    "Map-memory pipeline (eval/demo/report of the memory agents, eval-memory, train memory)";

#[derive(Parser)]
#[command(
    name = "navmem",
    version,
    about = "Target-driven visual navigation with an environment map memory"
)]
pub(crate) struct Cli {
    /// Folder of the default checkpoints (explorer, sf, so, baseline, memory, memory_start .safetensors) instead of the shipped weights/.
    #[arg(long, global = true)]
    pub(crate) weights_dir: Option<PathBuf>,
    /// Target words of the navigation policies (training and evaluation): SAVN's
    /// glove_map<D>d.hdf5 (one dataset per category name) instead of the built-in GloVe
    /// 6B 50-d table; the policy's target branch takes their size.
    #[arg(long, global = true)]
    pub(crate) glove: Option<PathBuf>,
    /// A SAVN-format dataset folder (one folder per scene: SAVN's thor_offline_data, or what
    /// `navmem export` writes): every command reads its scenes instead of the built-in
    /// rooms, and the learned agents and every trainer read each state's features from its
    /// feature files (--features); the networks take their shape from the data.
    #[arg(long, global = true)]
    pub(crate) dataset: Option<PathBuf>,
    /// The feature file in each scene folder: read with --dataset (one C x H x W map per
    /// state key, any shape; default resnet18_featuremap.hdf5), written by `export` and by
    /// `features --encode-images`.
    #[arg(long, global = true)]
    pub(crate) features: Option<String>,
    /// Train on N generated rooms (`Gen-Kitchen-00001` ...; a quarter of each room type)
    /// instead of the 80 named training rooms: every trainer, and `scenes`, `features`
    /// and `export` with `--split train`. Validation and test keep the named rooms.
    #[arg(long, global = true, value_name = "N")]
    pub(crate) train_rooms: Option<usize>,
    /// Episodes an evaluation plays in lock-step, one batched policy forward per step for
    /// all of them (the baseline and control; the memory and pose-memory agents for their
    /// exploration and navigation; the planner for its exploration; eval, report); 1 plays
    /// each episode on its own.
    #[arg(long, global = true, default_value_t = navmem::settings::EVAL_BATCH, value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(1..=4096))]
    pub(crate) batch: usize,
    /// How the memory agents match the view to graph nodes: `sf` (the paper's S_f),
    /// `oracle` (the truly nearest explored states: a diagnostic upper bound, privileged)
    /// or `random` (k random nodes, seeded per state: a control for what the hints give
    /// without relocalisation).
    #[arg(long, global = true, help_heading = MEMORY_FLAGS, value_enum, default_value_t = Relocalize::Sf)]
    pub(crate) relocalize: Relocalize,
    /// How the memory agents choose the target node: `so` (the paper's S_o) or `oracle`
    /// (the explored node truly nearest to a view of the target: a diagnostic, privileged).
    #[arg(long, global = true, help_heading = MEMORY_FLAGS, value_enum, default_value_t = TargetNode::So)]
    pub(crate) target_node: TargetNode,
    /// Where the memory agents' exploration starts (eval, demo, report, eval-memory, `train
    /// memory`): `start` (the episode's start, the protocol: the agent explores from where it
    /// was placed, then navigates from there; `train memory` starts each training episode
    /// where its pooled graph's exploration began, and the memory agents use
    /// weights/memory_start.safetensors, the policy trained so) or `random` (a seeded random
    /// state, an ablation; the memory agents use weights/memory.safetensors).
    #[arg(long, global = true, help_heading = MEMORY_FLAGS, value_enum, default_value_t = ExploreFrom::Start)]
    pub(crate) explore_from: ExploreFrom,
    /// Who explores for the memory agents (eval, demo, eval-memory, `train memory`'s graph
    /// pool): `learned` (the trained explorer, the paper's) or `frontier` (a planner with the
    /// true map that covers ~3x more positions: a diagnostic upper bound, privileged).
    #[arg(long, global = true, help_heading = MEMORY_FLAGS, value_enum, default_value_t = Exploration::Learned)]
    pub(crate) exploration: Exploration,
    /// Actuation noise of the evaluated episodes (eval, demo, report): the probability P
    /// that a MoveAhead that would succeed leaves the agent where it was while reporting
    /// success, as wheels slip (0: none, the discrete AI2-THOR set-up).
    #[arg(long, global = true, help_heading = MEMORY_FLAGS, default_value_t = 0.0)]
    pub(crate) motion_noise: f32,
    /// What scores the pose-aware memory agent's views for the target: `detector` (the
    /// target detector on the camera's RGB and depth images, weights/detector.safetensors)
    /// or `so` (S_o on the view's features). Each has its own default --pose-* rule.
    /// Default: detector (so with --dataset, whose rooms have no depth).
    #[arg(long, global = true, help_heading = MEMORY_FLAGS, value_enum)]
    pub(crate) pose_scorer: Option<navmem::PoseScorer>,
    /// Who explores for the pose-aware memory agent: `map` (an occupancy map from the
    /// camera's depth images and odometry, walking to the views that show the most unseen
    /// surfaces) or `learned` (the trained explorer, the paper's). --exploration frontier
    /// overrides it. Default: map (learned with --dataset, whose rooms have no depth).
    #[arg(long, global = true, help_heading = MEMORY_FLAGS, value_enum)]
    pub(crate) pose_explorer: Option<navmem::PoseExplorer>,
    /// The pose-aware memory agent follows its memory when the best node's target
    /// evidence (its score plus the mean of its neighbouring poses', 0 to 2) is at
    /// least this (below it the search policy plays the episode; default: the
    /// --pose-scorer's rule).
    #[arg(long, global = true, help_heading = MEMORY_FLAGS, )]
    pub(crate) pose_trust: Option<f32>,
    /// The pose-aware memory agent goes to the nearest node whose evidence is at least
    /// this fraction of the best (1: the best node).
    #[arg(long, global = true, help_heading = MEMORY_FLAGS, )]
    pub(crate) pose_near: Option<f32>,
    /// The pose-aware memory agent says Done on its way as soon as its view's score
    /// reaches this (above 1: never).
    #[arg(long, global = true, help_heading = MEMORY_FLAGS, )]
    pub(crate) pose_see: Option<f32>,
    /// At its goal the pose-aware memory agent says Done only when the search policy's
    /// probability of Done on the view is at least this, else the policy searches from
    /// there (0: always Done).
    #[arg(long, global = true, help_heading = MEMORY_FLAGS, )]
    pub(crate) pose_confirm: Option<f32>,
    /// Where the best evidence is at least this but below --pose-trust, the pose-aware
    /// memory agent walks to its goal all the same and the search policy searches from
    /// there instead of from the start (--pose-trust or more: never).
    #[arg(long, global = true, help_heading = MEMORY_FLAGS, )]
    pub(crate) pose_scout: Option<f32>,
    /// Weights of a compact encoder (`navmem train encoder --out F`, e.g. one trained with
    /// --place-weight) whose features S_f and the map memory graph see, while the policies
    /// and S_o keep the default encoder's. S_f (--weights-dir's sf.safetensors) must have
    /// been trained on them: `navmem --place-encoder F train similarity`.
    #[arg(long, global = true, help_heading = MEMORY_FLAGS)]
    pub(crate) place_encoder: Option<PathBuf>,
    #[command(subcommand)]
    pub(crate) command: Command,
}

#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
pub(crate) enum Relocalize {
    Sf,
    Oracle,
    Random,
}

#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
pub(crate) enum ExploreFrom {
    Random,
    Start,
}

#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
pub(crate) enum Exploration {
    Learned,
    Frontier,
}

#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
pub(crate) enum TargetNode {
    So,
    Oracle,
}

#[derive(Clone, Copy, ValueEnum, PartialEq)]
pub(crate) enum View {
    Rgb,
    Depth,
    Instance,
    /// RGB, depth and instance side by side.
    All,
}

#[derive(Subcommand)]
pub(crate) enum Command {
    /// List scenes: type, split, reachable positions, states, objects, targets present.
    Scenes {
        #[arg(long)]
        split: Option<Split>,
        #[arg(long = "type")]
        room_type: Option<RoomType>,
        #[arg(long, default_value = "paper")]
        scheme: SplitScheme,
        #[arg(long)]
        json: bool,
    },
    /// Render a first-person view of a state.
    Render {
        scene: SceneId,
        /// State key `x|z|rotation|horizon`; default: the reachable position nearest the room centre, heading 0.
        #[arg(long, allow_hyphen_values = true)]
        state: Option<StateKey>,
        /// Image size WxH.
        #[arg(long, default_value = "300x300")]
        size: String,
        #[arg(long, default_value_t = navmem::world::DEFAULT_FOV)]
        fov: f32,
        #[arg(long, value_enum, default_value = "rgb")]
        view: View,
        #[arg(short, long)]
        out: PathBuf,
        #[arg(long)]
        json: bool,
    },
    /// Top-down map of a scene with reachable positions and labelled objects.
    Birdview {
        scene: SceneId,
        #[arg(short, long)]
        out: PathBuf,
        /// Overlay a path: a JSON list of state keys (as written by `navmem demo`).
        #[arg(long)]
        path: Option<PathBuf>,
        /// Overlay the path of this shipped episode, played by --agent.
        #[arg(long)]
        episode: Option<usize>,
        #[arg(long, value_enum, default_value = "oracle")]
        agent: AgentKind,
        #[arg(long, default_value = "test")]
        split: Split,
        #[arg(long)]
        json: bool,
    },
    /// Success and SPL of an agent on the shipped episodes of a split.
    Eval {
        #[arg(long, value_enum)]
        agent: AgentKind,
        #[arg(long, default_value = "test")]
        split: Split,
        /// Episode file (default: the shipped episodes/<split>.json).
        #[arg(long)]
        episodes: Option<PathBuf>,
        /// Only an even sample of this many of the episodes (every len/N-th).
        #[arg(long)]
        sample: Option<usize>,
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Evaluate with this many seeds (seed, seed+1, ...) and report mean and std.
        #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u64).range(1..=1000))]
        seeds: u64,
        /// Learned agents: policy checkpoint (default: the shipped one under weights/).
        #[arg(long)]
        checkpoint: Option<PathBuf>,
        /// Learned agents: take the most probable action instead of sampling (SAVN samples).
        #[arg(long)]
        greedy: bool,
        /// --agent memory / planner / pose-memory: skip the baseline and random rows of Table 1.
        #[arg(long)]
        alone: bool,
        #[arg(long)]
        json: bool,
    },
    /// Evaluate pose-memory, memory, baseline, the control (where the weights have one), random and the planner on the test episodes and write OUT/report.md (Table 1, privileged rows apart, per room type, memory diagnostics, learning curves, the demo's pictures) and report.json.
    Report {
        #[arg(long, default_value = "report")]
        out: PathBuf,
        #[arg(long, default_value_t = 3, value_parser = clap::value_parser!(u64).range(1..=1000))]
        seeds: u64,
        /// An even sample of this many test episodes (default: all 1000).
        #[arg(long)]
        episodes: Option<usize>,
        /// Training runs folder with explorer/, baseline/, memory/, baseline_control/ (default: the shipped learning curves).
        #[arg(long)]
        runs: Option<PathBuf>,
        /// The demo's test episode (default: 753 of the shipped set; the first with --dataset).
        #[arg(long)]
        demo_episode: Option<usize>,
        #[arg(long)]
        json: bool,
    },
    /// Retrain explorer, S_f, S_o and the baseline from scratch into OUT/weights, fine-tune the baseline twice with one budget (the memory policy, and the no-hint control beside it), runs in OUT/runs (resumable), then write OUT/report.md.
    Reproduce {
        #[arg(long, value_enum, default_value = "quick")]
        preset: report_cmd::Preset,
        #[arg(long, default_value = "reproduce")]
        out: PathBuf,
        #[arg(long)]
        json: bool,
    },
    /// Write built-in scenes in SAVN's offline format: <out>/FloorPlanN_physics/{graph,grid,visible_object_map}.json [+ images.hdf5] [+ the default encoder's features of every state into --features FILE, float32 (1, C, H, W) per state key, from the feature cache].
    Export {
        #[arg(short, long)]
        out: PathBuf,
        /// Comma-separated scenes, e.g. FloorPlan26,FloorPlan27.
        #[arg(
            long,
            value_delimiter = ',',
            conflicts_with = "split",
            required_unless_present = "split"
        )]
        scenes: Vec<SceneId>,
        /// All scenes of a split.
        #[arg(long)]
        split: Option<Split>,
        #[arg(long, default_value = "paper")]
        scheme: SplitScheme,
        /// Also render images.hdf5 (one uint8 HxWx3 RGB image per state).
        #[arg(long)]
        images: bool,
        /// Image size WxH for --images.
        #[arg(long, default_value = "300x300")]
        size: String,
        #[arg(long)]
        json: bool,
    },
    /// One episode in a test room: the explorer explores, the map memory is built and the pose-aware memory agent (default) walks to the target; prints the result and writes pictures (map with the path, first-person views; `--agent memory`: the paper's agent, with the memory graph and the episode GIF).
    Demo {
        #[arg(long, value_enum, default_value = "pose-memory")]
        agent: AgentKind,
        /// Test episode to play (default: shipped episode 753, bathroom FloorPlan426, SoapBottle, optimal length 6; with --dataset the first episode drawn from its test scenes).
        #[arg(long)]
        episode: Option<usize>,
        #[arg(long, default_value = "demo")]
        out: PathBuf,
        #[arg(long)]
        json: bool,
    },
    /// Render and encode every state of the chosen scenes once into the feature cache (reused when current); with --dataset check its feature files, or write new ones from its images (--encode-images).
    Features {
        #[arg(long, value_enum, default_value = "default")]
        encoder: navmem::features::EncoderKind,
        /// Weights file (default encoder: the shipped weights; resnet18: required).
        #[arg(long)]
        weights: Option<PathBuf>,
        /// Only the scenes of this split (default: all 120).
        #[arg(long, conflicts_with = "scenes")]
        split: Option<Split>,
        /// Only these scenes (comma-separated).
        #[arg(long, value_delimiter = ',')]
        scenes: Vec<SceneId>,
        /// Cache folder (default: $NAVMEM_CACHE or ~/.cache/navmem/features).
        #[arg(long)]
        cache: Option<PathBuf>,
        /// With --dataset: encode each scene's images.hdf5 with --encoder (resized to its
        /// input) and write the features into --features of each scene folder, in SAVN's
        /// layout. Without it, --dataset checks the feature files as stored.
        #[arg(long)]
        encode_images: bool,
        #[arg(long)]
        json: bool,
    },
    /// Explore a room for a fixed budget; writes the visited states (JSON) and a bird's-eye map with the route.
    Explore {
        scene: SceneId,
        #[arg(long, value_enum, default_value = "random")]
        agent: explore_cmd::ExplorerKind,
        /// --agent explorer: policy checkpoint (default: weights/explorer.safetensors).
        #[arg(long)]
        checkpoint: Option<PathBuf>,
        #[arg(long, default_value_t = navmem::agents::EXPLORATION_STEPS, value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(1..=100_000))]
        steps: usize,
        /// Start state (default: a seeded random state at horizon 0).
        #[arg(long, allow_hyphen_values = true)]
        start: Option<StateKey>,
        #[arg(long, default_value_t = 0)]
        seed: u64,
        #[arg(short, long)]
        out: PathBuf,
        #[arg(long)]
        json: bool,
    },
    /// Objects found and positions visited by explorers on the rooms of a split.
    EvalExplore {
        #[arg(long, default_value = "test")]
        split: Split,
        /// Explorers to compare (comma-separated).
        #[arg(
            long,
            value_enum,
            value_delimiter = ',',
            default_value = "explorer,random,frontier"
        )]
        agents: Vec<explore_cmd::ExplorerKind>,
        /// The learned explorer's checkpoint (default: weights/explorer.safetensors).
        #[arg(long)]
        checkpoint: Option<PathBuf>,
        /// Seeded starts per room.
        #[arg(long, default_value_t = 10, value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(1..=10_000))]
        runs: usize,
        #[arg(long, default_value_t = navmem::agents::EXPLORATION_STEPS, value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(1..=100_000))]
        steps: usize,
        #[arg(long, default_value_t = 0)]
        seed: u64,
        #[arg(long)]
        json: bool,
    },
    /// Success and SPL of baselines trained on training sets of different sizes
    /// (`navmem --train-rooms N train baseline --out DIR`) against the number of their
    /// training rooms (each run's train_scenes.json), on the same episodes and seeds.
    EvalRooms {
        /// Run folders of `navmem train baseline`.
        #[arg(required = true, num_args = 1..)]
        runs: Vec<PathBuf>,
        /// Which checkpoint of each run.
        #[arg(long, value_enum, default_value = "best")]
        checkpoint: crate::rooms_cmd::RunCheckpoint,
        #[arg(long, default_value = "test")]
        split: Split,
        /// An even sample of this many episodes (default: all).
        #[arg(long)]
        sample: Option<usize>,
        /// Evaluation seeds 0..N.
        #[arg(long, default_value_t = 3, value_parser = clap::builder::RangedU64ValueParser::<u64>::new().range(1..=100))]
        seeds: u64,
        /// Draw Success and SPL against the training rooms into this PNG.
        #[arg(long)]
        plot: Option<PathBuf>,
        #[arg(long)]
        json: bool,
    },
    /// Map-memory diagnostics against the simulator's ground truth: per episode the
    /// learned explorer explores, the S_f graph is built, S_o picks the target node and the
    /// start is relocalised; reports shortcut precision, target-node and relocalisation
    /// accuracy and how often the route hint points closer to the target.
    EvalMemory {
        #[arg(long, default_value = "test")]
        split: Split,
        /// Episodes (an even sample of the split's shipped episodes).
        #[arg(long, default_value_t = 200, value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(1..))]
        episodes: usize,
        /// S_f score for a shortcut.
        #[arg(long, default_value_t = navmem::memory::ShortcutRule::default().threshold)]
        threshold: f32,
        /// Minimum steps apart along the exploration for a shortcut.
        #[arg(long, default_value_t = navmem::memory::ShortcutRule::default().min_gap)]
        min_gap: usize,
        #[arg(long, default_value_t = navmem::agents::EXPLORATION_STEPS, value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(1..=100_000))]
        steps: usize,
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Explorer checkpoint (default: weights/explorer.safetensors).
        #[arg(long)]
        checkpoint: Option<PathBuf>,
        /// Write every episode's checks, each node's S_o score, pose and truth included,
        /// to this file (JSON lines).
        #[arg(long)]
        dump: Option<PathBuf>,
        #[arg(long)]
        json: bool,
    },
    /// Benchmarks: `sim` (render frames/s per core, graph steps/s, scene builds), `memory` (memory-graph cost against its size), `dataset` (with --dataset: load time per scene and peak memory of a split's scenes and features), `eval` (lock-step against per-episode evaluation) `acting` (one policy forward against its rows and weight packing) and `lstm` (the LSTM's forward and backward over a training unroll, two ways).
    Bench {
        #[arg(value_enum)]
        what: BenchWhat,
        /// `dataset`: the split whose scenes are loaded (default train); `eval`: the split
        /// whose episodes are played (default test).
        #[arg(long)]
        split: Option<Split>,
        /// `eval`: an even sample of this many episodes (default: all).
        #[arg(long)]
        sample: Option<usize>,
        /// `eval`: the lock-step widths compared with per-episode play (comma-separated).
        #[arg(long, value_delimiter = ',', default_value = "16,64,256")]
        widths: Vec<usize>,
        /// `eval`: the agents timed (comma-separated; baseline, control, memory,
        /// pose-memory).
        #[arg(long, value_delimiter = ',', default_value = "baseline,memory")]
        agents: Vec<AgentKind>,
        #[arg(long)]
        json: bool,
    },
    /// Train a network (`navmem train encoder`: the compact default image encoder).
    Train {
        #[command(subcommand)]
        what: train::TrainWhat,
    },
    /// Draw the evaluation episodes of a split by the shipped sets' rules (random reachable
    /// start at horizon 0, a target of the room type seen from some state and not from the
    /// start, 250 per room type, seeded): from the built-in rooms (the files under
    /// episodes/) or from the scenes of a SAVN-format dataset.
    GenEpisodes {
        #[arg(long)]
        split: Split,
        #[arg(short, long)]
        out: PathBuf,
        /// How scene numbers map to splits (with --dataset).
        #[arg(long, default_value = "paper")]
        scheme: SplitScheme,
    },
}

#[derive(Clone, Copy, ValueEnum)]
pub(crate) enum BenchWhat {
    /// Rendering, stepping and scene building.
    Sim,
    /// Memory graph building, routes and per-step relocalisation against graph size.
    Memory,
    /// Loading a dataset's scenes and features as the trainers do (--dataset).
    Dataset,
    /// Evaluation speed: frames/s of each agent (--agents) played per episode (--batch 1)
    /// and in lock-step batches, on the same episodes, with the figures of each and the
    /// memory agents' time per phase.
    Eval,
    /// One policy forward against the number of rows acting together, with plain f32,
    /// a rollout's packed f32 and a frozen policy's f16 LSTM weights.
    Acting,
    /// Forward and backward of SAVN's LSTM over the trainers' unrolls: the input product,
    /// and the recurrence as tensor operations and as one differentiable operation.
    Lstm,
}
