//! The `navmem` command: flags and wiring only; the work lives in the library crates.

mod bench;
mod dataset_cmd;
mod demo_cmd;
mod explore_cmd;
mod features_cmd;
mod memory_cmd;
mod report_cmd;
mod train;

use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use clap::{Parser, Subcommand, ValueEnum};
use serde_json::json;

use navmem_sim::render::Outputs;
use navmem_sim::{Camera, RenderScene, Renderer, RoomType, SceneId, Split, SplitScheme, StateKey};
use navmem_viz::{birdview, BirdviewOverlay};

use navmem::evaluate::{
    check_episodes, episodes_path, evaluate_agents, load_episodes, LearnedOpts,
};
use navmem::world::{self, World};
use navmem::{play, AgentKind, Settings};

/// The help heading of the flags that only the map-memory pipeline reads.
const MEMORY_FLAGS: &str =
    "Map-memory pipeline (eval/demo/report of the memory agents, eval-memory, train memory)";

#[derive(Parser)]
#[command(
    name = "navmem",
    version,
    about = "Target-driven visual navigation with an environment map memory"
)]
struct Cli {
    /// Folder of the default checkpoints (explorer, sf, so, baseline, memory, memory_start .safetensors) instead of the shipped weights/.
    #[arg(long, global = true)]
    weights_dir: Option<PathBuf>,
    /// How the memory agents match the view to graph nodes: `sf` (the paper's S_f),
    /// `oracle` (the truly nearest explored states: a diagnostic upper bound, privileged)
    /// or `random` (k random nodes, seeded per state: a control for what the hints give
    /// without relocalisation).
    #[arg(long, global = true, help_heading = MEMORY_FLAGS, value_enum, default_value_t = Relocalize::Sf)]
    relocalize: Relocalize,
    /// How the memory agents choose the target node: `so` (the paper's S_o) or `oracle`
    /// (the explored node truly nearest to a view of the target: a diagnostic, privileged).
    #[arg(long, global = true, help_heading = MEMORY_FLAGS, value_enum, default_value_t = TargetNode::So)]
    target_node: TargetNode,
    /// Where the memory agents' exploration starts (eval, demo, eval-memory): `random` (a
    /// seeded random state, the protocol) or `start` (the episode's start: a variant that
    /// puts the start on the graph; `train memory` then starts each training episode where
    /// its pooled graph's exploration began, and the memory agents default to
    /// weights/memory_start.safetensors, the policy trained so).
    #[arg(long, global = true, help_heading = MEMORY_FLAGS, value_enum, default_value_t = ExploreFrom::Random)]
    explore_from: ExploreFrom,
    /// Who explores for the memory agents (eval, demo, eval-memory, `train memory`'s graph
    /// pool): `learned` (the trained explorer, the paper's) or `frontier` (a planner with the
    /// true map that covers ~3x more positions: a diagnostic upper bound, privileged).
    #[arg(long, global = true, help_heading = MEMORY_FLAGS, value_enum, default_value_t = Exploration::Learned)]
    exploration: Exploration,
    /// Weights of a compact encoder (`navmem train encoder --out F`, e.g. one trained with
    /// --place-weight) whose features S_f and the map memory graph see, while the policies
    /// and S_o keep the default encoder's. S_f (--weights-dir's sf.safetensors) must have
    /// been trained on them: `navmem --place-encoder F train similarity`.
    #[arg(long, global = true, help_heading = MEMORY_FLAGS)]
    place_encoder: Option<PathBuf>,
    #[command(subcommand)]
    command: Command,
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
enum View {
    Rgb,
    Depth,
    Instance,
    /// RGB, depth and instance side by side.
    All,
}

#[derive(Subcommand)]
enum Command {
    /// List scenes: type, split, reachable positions, states, objects, targets present.
    Scenes {
        #[arg(long)]
        split: Option<Split>,
        #[arg(long = "type")]
        room_type: Option<RoomType>,
        #[arg(long, default_value = "paper")]
        scheme: SplitScheme,
        /// List the scene folders of a SAVN-format dataset instead of the built-in rooms.
        #[arg(long)]
        dataset: Option<PathBuf>,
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
        #[arg(long, default_value_t = navmem_sim::DEFAULT_FOV)]
        fov: f32,
        #[arg(long, value_enum, default_value = "rgb")]
        view: View,
        /// Show the stored image of a SAVN-format dataset folder (its images.hdf5) instead of rendering.
        #[arg(long)]
        dataset: Option<PathBuf>,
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
        /// Map a SAVN-format dataset scene (positions and objects from its files) instead of a built-in room.
        #[arg(long)]
        dataset: Option<PathBuf>,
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
        #[arg(long, default_value_t = 1)]
        seeds: u64,
        /// Learned agents: policy checkpoint (default: the shipped one under weights/).
        #[arg(long)]
        checkpoint: Option<PathBuf>,
        /// Learned agents: take the most probable action instead of sampling (SAVN samples).
        #[arg(long)]
        greedy: bool,
        /// Load the scenes from a SAVN-format dataset folder (as `navmem export` writes) instead of the built-in rooms.
        #[arg(long)]
        dataset: Option<PathBuf>,
        /// --agent memory / planner: skip the baseline and random rows of Table 1.
        #[arg(long)]
        alone: bool,
        #[arg(long)]
        json: bool,
    },
    /// Evaluate memory, baseline, random and the planner on the test episodes and write OUT/report.md (Table 1, per room type, memory diagnostics, learning curves, the demo's pictures) and report.json.
    Report {
        #[arg(long, default_value = "report")]
        out: PathBuf,
        #[arg(long, default_value_t = 3)]
        seeds: u64,
        /// An even sample of this many test episodes (default: all 1000).
        #[arg(long)]
        episodes: Option<usize>,
        /// Training runs folder with explorer/, baseline/, memory/ (default: the shipped learning curves).
        #[arg(long)]
        runs: Option<PathBuf>,
        #[arg(long, default_value_t = 753)]
        demo_episode: usize,
        #[arg(long)]
        json: bool,
    },
    /// Retrain explorer, S_f, S_o, baseline and the memory policy from scratch into OUT/weights (runs in OUT/runs, resumable), then write OUT/report.md.
    Reproduce {
        #[arg(long, value_enum, default_value = "quick")]
        preset: report_cmd::Preset,
        #[arg(long, default_value = "reproduce")]
        out: PathBuf,
        #[arg(long)]
        json: bool,
    },
    /// Write built-in scenes in SAVN's offline format: <out>/FloorPlanN_physics/{graph,grid,visible_object_map}.json [+ images.hdf5].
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
    /// One episode in a test room: the explorer explores, the map memory is built and the memory agent navigates to the target (default); prints the result and writes pictures (map, views, memory graph, episode GIF).
    Demo {
        #[arg(long, value_enum, default_value = "memory")]
        agent: AgentKind,
        /// Shipped test episode to play (753: bathroom FloorPlan426, SoapBottle, optimal length 6).
        #[arg(long, default_value_t = 753)]
        episode: usize,
        #[arg(long, default_value = "demo")]
        out: PathBuf,
        #[arg(long)]
        json: bool,
    },
    /// Render and encode every state of the chosen scenes once into the feature cache (reused when current).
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
        /// A SAVN-format dataset: its feature files are used as they are (read and checked, not re-encoded).
        #[arg(long)]
        dataset: Option<PathBuf>,
        /// The dataset's feature file in each scene folder.
        #[arg(long, default_value = navmem_data::RESNET18_FEATURES_FILE)]
        file: String,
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
        #[arg(long, default_value_t = navmem_agent::EXPLORATION_STEPS)]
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
        #[arg(long, default_value_t = 10)]
        runs: usize,
        #[arg(long, default_value_t = navmem_agent::EXPLORATION_STEPS)]
        steps: usize,
        #[arg(long, default_value_t = 0)]
        seed: u64,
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
        #[arg(long, default_value_t = 200)]
        episodes: usize,
        /// S_f score for a shortcut.
        #[arg(long, default_value_t = navmem_memory::ShortcutRule::default().threshold)]
        threshold: f32,
        /// Minimum steps apart along the exploration for a shortcut.
        #[arg(long, default_value_t = navmem_memory::ShortcutRule::default().min_gap)]
        min_gap: usize,
        #[arg(long, default_value_t = navmem_agent::EXPLORATION_STEPS)]
        steps: usize,
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Explorer checkpoint (default: weights/explorer.safetensors).
        #[arg(long)]
        checkpoint: Option<PathBuf>,
        #[arg(long)]
        json: bool,
    },
    /// Benchmarks: `sim` (render frames/s per core, graph steps/s, scene builds) and `memory` (memory-graph cost against its size).
    Bench {
        #[arg(value_enum)]
        what: BenchWhat,
        #[arg(long)]
        json: bool,
    },
    /// Train a network (`navmem train encoder`: the compact default image encoder).
    Train {
        #[command(subcommand)]
        what: train::TrainWhat,
    },
    /// Regenerate a shipped episode set (maintainers: the files under episodes/).
    GenEpisodes {
        #[arg(long)]
        split: Split,
        #[arg(short, long)]
        out: PathBuf,
    },
}

#[derive(Clone, Copy, ValueEnum)]
enum BenchWhat {
    /// Rendering, stepping and scene building.
    Sim,
    /// Memory graph building, routes and per-step relocalisation against graph size.
    Memory,
}

fn main() {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_env("NAVMEM_LOG")
                .unwrap_or_else(|_| "warn".into()),
        )
        .with_writer(std::io::stderr)
        .init();
    if let Err(e) = run(Cli::parse()) {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}

fn run(cli: Cli) -> Result<()> {
    let settings = settings_of(&cli)?;
    let s = &settings;
    match cli.command {
        Command::Scenes {
            split,
            room_type,
            scheme,
            dataset: Some(dir),
            json,
        } => dataset_cmd::scenes(&dir, split, room_type, scheme, json),
        Command::Scenes {
            split,
            room_type,
            scheme,
            dataset: None,
            json,
        } => cmd_scenes(split, room_type, scheme, json),
        Command::Render {
            scene,
            dataset: Some(dir),
            state,
            view,
            out,
            json,
            ..
        } => dataset_cmd::render(&dir, scene, state, view == View::Rgb, &out, json),
        Command::Render {
            scene,
            dataset: None,
            state,
            size,
            fov,
            view,
            out,
            json,
        } => cmd_render(scene, state, &size, fov, view, &out, json),
        Command::Birdview {
            scene,
            out,
            path,
            episode,
            agent,
            split,
            dataset: Some(dir),
            json,
        } => dataset_cmd::birdview(
            s,
            &dir,
            scene,
            &out,
            path.as_deref(),
            episode,
            agent,
            split,
            json,
        ),
        Command::Birdview {
            scene,
            out,
            path,
            episode,
            agent,
            split,
            dataset: None,
            json,
        } => cmd_birdview(s, scene, &out, path.as_deref(), episode, agent, split, json),
        Command::Eval {
            agent,
            split,
            episodes,
            sample,
            seed,
            seeds,
            checkpoint,
            greedy,
            dataset,
            alone,
            json,
        } => cmd_eval(
            s,
            agent,
            split,
            episodes.as_deref(),
            sample,
            seed..seed + seeds.max(1),
            LearnedOpts { checkpoint, greedy },
            dataset.as_deref(),
            alone,
            json,
        ),
        Command::Export {
            out,
            scenes,
            split,
            scheme,
            images,
            size,
            json,
        } => cmd_export(
            &out,
            scenes,
            split,
            scheme,
            images.then_some(size.as_str()),
            json,
        ),
        Command::Report {
            out,
            seeds,
            episodes,
            runs,
            demo_episode,
            json,
        } => {
            let v = report_cmd::report(
                s,
                &report_cmd::ReportOptions {
                    out: out.clone(),
                    seeds: 0..seeds.max(1),
                    episodes,
                    runs,
                    demo_episode,
                    progress: !json,
                },
            )?;
            if json {
                print_json(&v);
            } else {
                println!("report: {}", out.join("report.md").display());
            }
            Ok(())
        }
        Command::Reproduce { preset, out, json } => report_cmd::reproduce(s, preset, &out, json),
        Command::Demo {
            agent,
            episode,
            out,
            json,
        } => cmd_demo(s, agent, episode, &out, json, false).map(|_| ()),
        Command::Bench { what, json } => match what {
            BenchWhat::Sim => bench::sim(json),
            BenchWhat::Memory => bench::memory(json),
        },
        Command::Explore {
            scene,
            agent,
            checkpoint,
            steps,
            start,
            seed,
            out,
            json,
        } => explore_cmd::explore(
            s,
            scene,
            agent,
            checkpoint.as_deref(),
            steps,
            start,
            seed,
            &out,
            json,
        ),
        Command::Features {
            dataset: Some(dir),
            file,
            json,
            ..
        } => features_cmd::dataset(&dir, &file, json),
        Command::Features {
            encoder,
            weights,
            split,
            scenes,
            cache,
            json,
            dataset: None,
            ..
        } => features_cmd::run(
            s,
            encoder,
            weights.as_deref(),
            split,
            &scenes,
            cache.as_deref(),
            json,
        ),
        Command::EvalExplore {
            split,
            agents,
            checkpoint,
            runs,
            steps,
            seed,
            json,
        } => explore_cmd::eval_explore(
            s,
            split,
            &agents,
            checkpoint.as_deref(),
            runs,
            steps,
            seed,
            json,
        ),
        Command::EvalMemory {
            split,
            episodes,
            threshold,
            min_gap,
            steps,
            seed,
            checkpoint,
            json,
        } => {
            if cli.relocalize != Relocalize::Sf || cli.target_node == TargetNode::Oracle {
                bail!("eval-memory measures S_f's relocalisation and S_o's target node against the simulator's truth; --relocalize oracle|random / --target-node oracle do not apply to it (they are for eval, demo and train memory)");
            }
            memory_cmd::run(
                s,
                split,
                episodes,
                navmem_memory::ShortcutRule {
                    threshold,
                    min_gap,
                    ..Default::default()
                },
                steps,
                seed,
                checkpoint.as_deref(),
                json,
            )
        }
        Command::GenEpisodes { split, out } => cmd_gen_episodes(split, &out),
        Command::Train { what } => train::run(s, what),
    }
}

/// The library's settings from the global flags.
fn settings_of(cli: &Cli) -> Result<Settings> {
    use navmem::settings::{ExplorationPolicy, ExplorationStart, Relocalization, TargetChoice};
    let mut s = Settings::new()?;
    if let Some(w) = &cli.weights_dir {
        s = s
            .with_weights_dir(w)
            .with_context(|| format!("--weights-dir {}", w.display()))?;
    }
    if let Some(p) = &cli.place_encoder {
        if !p.is_file() {
            bail!("--place-encoder {}: no such file", p.display());
        }
        s.place_encoder = Some(p.clone());
    }
    s.memory.relocalize = match cli.relocalize {
        Relocalize::Sf => Relocalization::Sf,
        Relocalize::Oracle => Relocalization::Oracle,
        Relocalize::Random => Relocalization::Random,
    };
    if cli.target_node == TargetNode::Oracle {
        s.memory.target_node = TargetChoice::Oracle;
    }
    if cli.explore_from == ExploreFrom::Start {
        s.memory.explore_from = ExplorationStart::EpisodeStart;
    }
    if cli.exploration == Exploration::Frontier {
        let trains_something_else = match &cli.command {
            Command::Train { what } => !matches!(what, train::TrainWhat::Memory { .. }),
            Command::Reproduce { .. } => true,
            _ => false,
        };
        if trains_something_else {
            bail!("--exploration frontier is a diagnostic (privileged: it uses the true map) for evaluating the memory agents and for `train memory`'s graph pool only");
        }
        s.memory.exploration = ExplorationPolicy::Frontier;
    }
    Ok(s)
}

fn print_json(v: &serde_json::Value) {
    println!(
        "{}",
        serde_json::to_string_pretty(v).expect("JSON value serialises")
    );
}

fn cmd_scenes(
    split: Option<Split>,
    room_type: Option<RoomType>,
    scheme: SplitScheme,
    json: bool,
) -> Result<()> {
    let ids: Vec<SceneId> = SceneId::all()
        .filter(|s| split.is_none_or(|sp| s.split(scheme) == sp))
        .filter(|s| room_type.is_none_or(|t| s.room_type() == t))
        .collect();
    let rows = world::scene_summaries(&ids, scheme);
    print_scene_rows(&rows, json)
}

/// The `scenes` table or JSON list (shared by built-in rooms and dataset folders).
pub(crate) fn print_scene_rows(rows: &[world::SceneSummary], json: bool) -> Result<()> {
    if json {
        print_json(&serde_json::to_value(rows)?);
    } else {
        println!(
            "{:<20} {:<11} {:<6} {:>9} {:>7} {:>8}  targets present",
            "scene", "type", "split", "positions", "states", "objects"
        );
        for r in rows {
            println!(
                "{:<20} {:<11} {:<6} {:>9} {:>7} {:>8}  {}",
                r.name,
                r.room_type,
                r.split,
                r.positions,
                r.states,
                r.objects,
                r.targets_present.join(", ")
            );
        }
    }
    Ok(())
}

fn parse_size(s: &str) -> Result<(usize, usize)> {
    let (w, h) = s
        .split_once(['x', 'X'])
        .with_context(|| format!("bad --size {s:?}: expected WxH, e.g. 128x128"))?;
    let w: usize = w
        .parse()
        .with_context(|| format!("bad width in --size {s:?}"))?;
    let h: usize = h
        .parse()
        .with_context(|| format!("bad height in --size {s:?}"))?;
    if w == 0 || h == 0 || w > 4096 || h > 4096 {
        bail!("--size {s:?}: width and height must be 1-4096");
    }
    Ok((w, h))
}

fn cmd_render(
    scene: SceneId,
    state: Option<StateKey>,
    size: &str,
    fov: f32,
    view: View,
    out: &Path,
    json: bool,
) -> Result<()> {
    let (w, h) = parse_size(size)?;
    if !(10.0..=170.0).contains(&fov) {
        bail!("--fov {fov} is outside 10-170 degrees");
    }
    let world = World::builtin();
    let layout = world.layout(scene);
    let positions = world::reachable_positions(&layout);
    let key = match state {
        Some(k) => {
            if !positions.contains(&k.pos) {
                bail!("state {k} is not a reachable state of {scene} (see `navmem birdview {scene}` for its positions)");
            }
            k
        }
        None => world::central_state(&layout, &positions),
    };
    let rs = RenderScene::new(&layout);
    let frame = Renderer::new(w, h).render(&rs, &Camera::at_state(key, fov), Outputs::ALL);
    let img = match view {
        View::Rgb => navmem_viz::frame_rgb(&frame),
        View::Depth => navmem_viz::frame_depth(&frame, 6.0),
        View::Instance => navmem_viz::frame_instance(&frame),
        View::All => navmem_viz::hstack(&[
            navmem_viz::frame_rgb(&frame),
            navmem_viz::frame_depth(&frame, 6.0),
            navmem_viz::frame_instance(&frame),
        ]),
    };
    navmem_viz::save_png(&img, out).map_err(anyhow::Error::msg)?;
    if json {
        print_json(
            &json!({"scene": scene.name(), "state": key.to_string(), "width": w, "height": h, "file": out.display().to_string()}),
        );
    } else {
        println!("{scene} {key} -> {}", out.display());
    }
    Ok(())
}

#[allow(clippy::too_many_arguments)]
fn cmd_birdview(
    settings: &Settings,
    scene: SceneId,
    out: &Path,
    path: Option<&Path>,
    episode: Option<usize>,
    agent: AgentKind,
    split: Split,
    json: bool,
) -> Result<()> {
    let world = World::builtin();
    let layout = world.layout(scene);
    let positions = world::reachable_positions(&layout);
    let nav = world.nav_scene(scene);
    let RouteOverlay {
        route,
        highlight,
        title,
    } = route_overlay(settings, &nav, scene, path, episode, agent, split)?;
    let hl: Vec<&str> = highlight.iter().map(String::as_str).collect();
    let (img, _) = birdview(
        &layout,
        &BirdviewOverlay {
            positions: &positions,
            path: &route,
            highlight: &hl,
            title,
        },
    );
    navmem_viz::save_png(&img, out).map_err(anyhow::Error::msg)?;
    if json {
        print_json(
            &json!({"scene": scene.name(), "positions": positions.len(), "path_states": route.len(), "file": out.display().to_string()}),
        );
    } else {
        println!(
            "{scene}: {} reachable positions -> {}",
            positions.len(),
            out.display()
        );
    }
    Ok(())
}

/// A route to draw on a map: from a file of state keys, or played from a shipped episode.
pub(crate) struct RouteOverlay {
    pub route: Vec<StateKey>,
    pub highlight: Vec<String>,
    pub title: Option<String>,
}

pub(crate) fn route_overlay(
    settings: &Settings,
    nav: &navmem_sim::NavScene,
    scene: SceneId,
    path: Option<&Path>,
    episode: Option<usize>,
    agent: AgentKind,
    split: Split,
) -> Result<RouteOverlay> {
    let mut out = RouteOverlay {
        route: Vec::new(),
        highlight: Vec::new(),
        title: None,
    };
    if let Some(p) = path {
        let text = std::fs::read_to_string(p)
            .with_context(|| format!("cannot read path file {}", p.display()))?;
        out.route = serde_json::from_str(&text)
            .with_context(|| format!("{}: expected a JSON list of state keys", p.display()))?;
    }
    if let Some(id) = episode {
        let set = load_episodes(settings, split, None)?;
        let ep = set.episodes.get(id).with_context(|| {
            format!(
                "no episode {id} in the {split} set ({} episodes)",
                set.episodes.len()
            )
        })?;
        if ep.scene.parse::<SceneId>().ok() != Some(scene) {
            bail!(
                "episode {id} of the {split} set is in {}, not {scene}",
                ep.scene
            );
        }
        let (rec, _) = play(settings, nav, ep, agent, 0)?;
        out.route = rec.states.iter().map(|&s| nav.graph.key(s)).collect();
        out.highlight.push(ep.target.clone());
        out.title = Some(episode_title(&nav.name, agent, ep, &rec));
    }
    Ok(out)
}

/// "FloorPlan26: oracle -> Bowl (success, 10 steps, L=10)".
pub(crate) fn episode_title(
    scene: &str,
    agent: AgentKind,
    ep: &navmem_sim::Episode,
    rec: &navmem_agent::EpisodeRecord,
) -> String {
    format!(
        "{scene}: {} -> {} ({}, {} steps, L={})",
        agent.name(),
        ep.target,
        if rec.success { "success" } else { "failure" },
        rec.path_length(),
        ep.optimal_length
    )
}

#[allow(clippy::too_many_arguments)]
fn cmd_eval(
    settings: &Settings,
    agent: AgentKind,
    split: Split,
    episodes: Option<&Path>,
    sample: Option<usize>,
    seeds: std::ops::Range<u64>,
    learned: LearnedOpts,
    dataset: Option<&Path>,
    alone: bool,
    json: bool,
) -> Result<()> {
    let mut set = load_episodes(settings, split, episodes)?;
    if let Some(n) = sample {
        if n == 0 {
            bail!("--sample 0: choose at least one episode");
        }
        set.episodes = navmem::evaluate::sample_episodes(&set.episodes, n);
    }
    let path = episodes_path(settings, split, episodes);
    let scenes = match dataset {
        Some(root) => world::dataset_scenes_for(root, &set.episodes, !json),
        None => World::builtin().nav_scenes_for(&set.episodes, !json),
    }
    .with_context(|| format!("episode file {}", path.display()))?;
    check_episodes(&path, &set.episodes, &scenes)?;
    // The memory agents are judged against the baseline and random on the same episodes
    // and seeds (the paper's Table 1).
    let mut kinds = vec![agent];
    if matches!(agent, AgentKind::Memory | AgentKind::Planner) && !alone {
        kinds.extend([AgentKind::Baseline, AgentKind::Random]);
    }
    if dataset.is_some() && kinds.iter().any(|k| k.learned()) {
        bail!("--agent {}: learned agents read the built-in feature cache; --dataset is not supported for them yet", agent.name());
    }
    let summaries = evaluate_agents(
        settings,
        &kinds,
        &scenes,
        &set.episodes,
        seeds.clone(),
        &learned,
        !json,
    )?;
    let mode = if learned.greedy { ", greedy" } else { "" };
    if json {
        let per_agent = |summary: &navmem_eval::SeedSummary| -> Result<serde_json::Value> {
            let mut v = serde_json::to_value(&summary.mean)?;
            v["split"] = json!(split.name());
            v["seed"] = json!(seeds.start);
            v["seeds"] = json!(summary.seeds);
            v["std"] = serde_json::to_value(&summary.std)?;
            v["per_seed"] = serde_json::to_value(&summary.per_seed)?;
            Ok(v)
        };
        let mut v = per_agent(&summaries[0])?;
        if summaries.len() > 1 {
            let mut others = serde_json::Map::new();
            for s in &summaries[1..] {
                others.insert(s.agent.clone(), per_agent(s)?);
            }
            v["compared"] = serde_json::Value::Object(others);
        }
        print_json(&v);
        return Ok(());
    }
    for summary in &summaries {
        if summary.seeds.len() == 1 {
            println!(
                "agent {} on the {split} episodes (seed {}{mode}):\n",
                summary.agent, seeds.start
            );
            print!("{}", summary.mean.table());
        } else {
            println!(
                "agent {} on the {split} episodes, mean ± std over seeds {:?}{mode}:\n",
                summary.agent, summary.seeds
            );
            print!("{}", summary.table());
        }
        println!();
    }
    if summaries.len() > 1 {
        println!(
            "Table 1 ({split} episodes, {} seed(s)):\n\n{}",
            seeds.end - seeds.start,
            navmem_eval::table1(&summaries)
        );
    }
    Ok(())
}

fn cmd_export(
    out: &Path,
    scenes: Vec<SceneId>,
    split: Option<Split>,
    scheme: SplitScheme,
    images: Option<&str>,
    json: bool,
) -> Result<()> {
    let size = images.map(parse_size).transpose()?;
    let ids: Vec<SceneId> = match split {
        Some(sp) => SceneId::all().filter(|s| s.split(scheme) == sp).collect(),
        None => scenes,
    };
    let world = World::builtin();
    let bar = world::progress_bar(ids.len() as u64, "exporting scenes", !json);
    let mut rows = Vec::new();
    for id in ids {
        bar.set_message(id.name());
        let layout = world.layout(id);
        let nav = world.nav_scene(id);
        let dir = out.join(navmem_data::scene_folder_name(id));
        navmem_data::export_scene(&nav, Some(&layout), &dir, size)
            .with_context(|| format!("exporting {id}"))?;
        rows.push(json!({"scene": id.name(), "dir": dir.display().to_string(), "states": nav.graph.len(), "objects": nav.objects.len(), "images": size.is_some()}));
        bar.inc(1);
    }
    bar.finish_and_clear();
    if json {
        print_json(&json!(rows));
    } else {
        for r in &rows {
            println!(
                "{} -> {} ({} states, {} objects)",
                r["scene"].as_str().unwrap_or(""),
                r["dir"].as_str().unwrap_or(""),
                r["states"],
                r["objects"]
            );
        }
    }
    Ok(())
}

/// Play one test episode and write its pictures; prints unless `quiet`; returns the
/// result as JSON.
pub(crate) fn cmd_demo(
    settings: &Settings,
    agent: AgentKind,
    episode: usize,
    out: &Path,
    json: bool,
    quiet: bool,
) -> Result<serde_json::Value> {
    let set = load_episodes(settings, Split::Test, None)?;
    let ep = set.episodes.get(episode).with_context(|| {
        format!(
            "no test episode {episode} ({} episodes)",
            set.episodes.len()
        )
    })?;
    let scene: SceneId = ep.scene.parse().map_err(anyhow::Error::msg)?;
    let world = World::builtin();
    let layout = world.layout(scene);
    let nav = world.nav_scene(scene);
    let (rec, played) = play(settings, &nav, ep, agent, 0)?;
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    let route: Vec<StateKey> = rec.states.iter().map(|&s| nav.graph.key(s)).collect();
    let positions = nav.graph.positions().to_vec();
    let title = episode_title(&scene.name(), agent, ep, &rec);
    let hl = [ep.target.as_str()];
    let (map, _) = birdview(
        &layout,
        &BirdviewOverlay {
            positions: &positions,
            path: &route,
            highlight: &hl,
            title: Some(title.clone()),
        },
    );
    let map_file = out.join("birdview.png");
    navmem_viz::save_png(&map, &map_file).map_err(anyhow::Error::msg)?;
    let rs = RenderScene::new(&layout);
    let mut r = Renderer::new(300, 300);
    let first = r.render(
        &rs,
        &Camera::at_state(route[0], navmem_sim::DEFAULT_FOV),
        Outputs::RGB,
    );
    let last = r.render(
        &rs,
        &Camera::at_state(
            *route.last().expect("path has a start"),
            navmem_sim::DEFAULT_FOV,
        ),
        Outputs::RGB,
    );
    let views_file = out.join("start_and_end.png");
    navmem_viz::save_png(
        &navmem_viz::hstack(&[navmem_viz::frame_rgb(&first), navmem_viz::frame_rgb(&last)]),
        &views_file,
    )
    .map_err(anyhow::Error::msg)?;
    let path_file = out.join("path.json");
    navmem_data::write_atomic(&path_file, serde_json::to_string_pretty(&route)?.as_bytes())?;
    let mut pictures = vec![
        map_file.display().to_string(),
        views_file.display().to_string(),
    ];
    let mut memory = serde_json::Value::Null;
    if let (Some(m), Some(explored)) = (played.memory_agent(), &rec.exploration) {
        let mp = demo_cmd::memory_pictures(
            &layout,
            &nav,
            m,
            &explored.states,
            &route,
            &rec.actions,
            &ep.target,
            &title,
            out,
        )?;
        pictures.extend(mp.files.iter().map(|f| f.display().to_string()));
        memory = json!({"exploration_steps": navmem_agent::EXPLORATION_STEPS, "nodes": mp.nodes,
                        "shortcuts": mp.shortcuts, "target_node_sees_target": mp.target_node_sees_target});
    }
    let result = json!({
        "scene": scene.name(),
        "target": ep.target,
        "agent": agent.name(),
        "start": ep.start.to_string(),
        "success": rec.success,
        "path_length": rec.path_length(),
        "optimal_length": ep.optimal_length,
        "actions": rec.actions.iter().map(|a| a.name()).collect::<Vec<_>>(),
        "memory": memory,
        "pictures": pictures,
    });
    if quiet {
    } else if json {
        print_json(&result);
    } else {
        println!(
            "{scene} ({}): the {} agent looks for a {} from {}",
            scene.room_type(),
            agent.name(),
            ep.target,
            ep.start
        );
        println!(
            "{} after {} actions (optimal {}): {}",
            if rec.success { "SUCCESS" } else { "FAILURE" },
            rec.path_length(),
            ep.optimal_length,
            rec.actions
                .iter()
                .map(|a| a.name())
                .collect::<Vec<_>>()
                .join(" ")
        );
        if !memory.is_null() {
            println!(
                "memory: {} explored {} steps first from {} (not counted in the path); graph of {} nodes, {} shortcuts; the S_o target node {} the {}",
                settings.memory.exploration.describe(),
                memory["exploration_steps"],
                settings.memory.explore_from.describe(),
                memory["nodes"], memory["shortcuts"],
                if memory["target_node_sees_target"] == true { "sees" } else { "does not see" },
                ep.target
            );
        }
        println!(
            "pictures: {} (map with path), {} (first-person start | end){}",
            map_file.display(),
            views_file.display(),
            if pictures.len() > 2 {
                format!(
                    ", {} (memory graph, Fig. 2), {} (episode)",
                    pictures[2], pictures[3]
                )
            } else {
                String::new()
            }
        );
    }
    Ok(result)
}

fn cmd_gen_episodes(split: Split, out: &Path) -> Result<()> {
    let set = world::generate_episode_set(split, true)?;
    navmem_data::write_atomic(out, set.to_json().as_bytes())?;
    println!(
        "{} episodes of the {split} split -> {}",
        set.episodes.len(),
        out.display()
    );
    Ok(())
}
