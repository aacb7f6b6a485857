//! `navmem train ...`: training commands (wiring only; the work is in navmem-nn).

use std::path::{Path, PathBuf};
use std::sync::Arc;

use anyhow::{bail, Context, Result};
use clap::{Args, Subcommand};
use serde_json::json;

use navmem::data::embeddings::TargetEmbeddings;
use navmem::task::Episode;
use navmem::task::Split;
use navmem::train::run::{self, RunOptions, Validation};
use navmem::train::{evaluate_explorer, evaluate_policy, ExploreFeatureEnv, FeatureEnv, SceneBank};
use navmem::train::{A2cConfig, A2cTrainer, ActionChoice, Checkpoint, PolicyConfig, TrainError};

use navmem::Settings;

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
    fn config(&self, default_steps: usize) -> navmem::train::similarity::SimilarityConfig {
        navmem::train::similarity::SimilarityConfig {
            steps: self.steps.unwrap_or(default_steps),
            lr: self.lr,
            seed: self.seed,
            progress: !self.json,
            ..Default::default()
        }
    }
    fn banks(&self, settings: &Settings) -> Result<(SceneBank, SceneBank)> {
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

fn train_similarity(settings: &Settings, a: SimilarityArgs, true_distance: bool) -> Result<()> {
    use navmem::train::similarity::{train_place, LabelRule};
    let mut cfg = a.config(navmem::train::similarity::SimilarityConfig::default().steps);
    if true_distance {
        cfg.rule = LabelRule::TrueDistance;
    }
    let out = a.out.clone().unwrap_or_else(|| settings.checkpoint("sf"));
    let (train, val) = a.banks(settings)?;
    // S_f learns on the features it will score: the --place-encoder's where given.
    let (train, val) = (
        navmem::train::PlaceFeatures(&train),
        navmem::train::PlaceFeatures(&val),
    );
    let r = train_place(&train, &val, &cfg, &out)?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&r)?);
    } else {
        println!(
            "S_f ({} parameters, {:?} labels, {} training pairs, {:.0} s) on the val rooms, {} pairs: ROC-AUC {:.3}, precision {:.3}, recall {:.3} at 0.5; AUC against true distance < 2: {:.3}",
            r.parameters, r.rule, r.train_pairs, r.seconds, r.val_pairs, r.auc, r.precision, r.recall, r.auc_true_distance
        );
        println!(
            "place retrieval ({} queries): best-scoring other state within 1 step {:.1}%, within 2 {:.1}%; weights {}",
            r.retrieval_queries,
            100.0 * r.retrieval_within1,
            100.0 * r.retrieval_within2,
            r.weights_file
        );
    }
    Ok(())
}

fn train_object_similarity(settings: &Settings, a: SimilarityArgs, width: usize) -> Result<()> {
    if width < 2 {
        bail!("--width {width}: S_o's per-position MLP needs a width of at least 2");
    }
    let mut cfg = a.config(navmem::train::similarity::OBJECT_STEPS);
    cfg.object_width = width;
    let out = a.out.clone().unwrap_or_else(|| settings.checkpoint("so"));
    let (train, val) = a.banks(settings)?;
    let emb = navmem::agents::builtin_embeddings();
    let words: std::collections::BTreeMap<String, Vec<f32>> = emb
        .names()
        .map(|n| (n.to_string(), emb.get(n).expect("listed").to_vec()))
        .collect();
    let r = navmem::train::similarity::train_object(&train, &val, &words, &cfg, &out)?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&r)?);
    } else {
        println!(
            "S_o ({} parameters, {:.0} s) on the val rooms, {} state x target pairs: ROC-AUC {:.3}, mean per-category AUC {:.3}; the top-scoring state sees the target in {:.1}% of (room, target) cases; weights {}",
            r.parameters, r.seconds, r.val_pairs, r.auc, r.mean_category_auc, 100.0 * r.top1_sees_target, r.weights_file
        );
        for (k, v) in &r.per_category_auc {
            println!("  {k}: AUC {v:.3}");
        }
    }
    Ok(())
}

/// Defaults, then the TOML file, then the flags.
fn build_config(a: &PolicyTrainArgs, mut base: A2cConfig) -> Result<A2cConfig> {
    if let Some(p) = &a.config {
        base = A2cConfig::load(p).with_context(|| format!("config {}", p.display()))?;
    }
    if let Some(f) = a.frames {
        base.total_frames = f;
    }
    if let Some(lr) = a.lr {
        base.lr = lr;
    }
    if let Some(n) = a.num_envs {
        base.num_envs = n;
    }
    if let Some(s) = a.seed {
        base.seed = s;
    }
    if let Some(c) = a.checkpoint_every {
        base.checkpoint_every_frames = c;
    }
    // Before any features load: a bad value fails at once, named.
    base.validate()?;
    Ok(base)
}

/// The learning curve of a run (`OUT/learning_curve.png`), redrawn at each validation.
fn plot_curve(rows: &[serde_json::Value], o: &RunOptions) -> Result<(), String> {
    navmem::pictures::plot::learning_curve(
        rows,
        &o.label,
        &o.score_name,
        o.train_figure,
        &o.out.join(run::CURVE),
    )
}

/// The trainer: fresh, or resumed from `out/last.safetensors`, exactly when the run folder
/// holds the trainer state of that checkpoint (`resume.safetensors`); otherwise from the
/// weights and counters, the environment re-seeded from the frame count so that the
/// resumed run does not replay the same episodes.
fn trainer<E: navmem::train::TrainEnv>(
    cfg: A2cConfig,
    out: &Path,
    resume: bool,
    make_env: impl FnOnce(u64) -> Result<E>,
) -> Result<A2cTrainer<E>> {
    if resume {
        if !run::can_resume(out) {
            bail!(
                "--resume: {} holds no {} to resume from",
                out.display(),
                run::LAST
            );
        }
        let ck = run::prepare_resume(out)?;
        let env = make_env(cfg.seed ^ ck.state.frames)?;
        let state = run::resume_state(out, &ck)?;
        eprintln!(
            "resuming {} at {} frames ({} updates){}",
            out.display(),
            ck.state.frames,
            ck.state.updates,
            if state.is_some() {
                ""
            } else {
                " from the weights and counters (no trainer state of that update: Adam, \
                 the episodes and the random stream restart)"
            }
        );
        let mut tr = A2cTrainer::resume(cfg, env, &ck)?;
        if let Some(st) = state {
            tr.restore(st).with_context(|| {
                format!(
                    "{}: delete it to resume from the weights and counters alone",
                    out.join(run::RESUME).display()
                )
            })?;
        }
        return Ok(tr);
    }
    if run::can_resume(out) {
        bail!(
            "{} already holds a run ({}); pass --resume to continue it or choose another --out",
            out.display(),
            run::LAST
        );
    }
    let env = make_env(cfg.seed)?;
    Ok(A2cTrainer::new(cfg, env)?)
}

/// The run folder's list of its training rooms, written when a run starts.
pub(crate) const TRAIN_SCENES: &str = "train_scenes.json";

/// Write the names of the run's training rooms into `OUT/train_scenes.json`; a resumed run
/// must train on the same rooms (another `--train-rooms` or dataset would change the task
/// halfway through the run).
fn record_train_scenes(out: &Path, train: &[navmem::train::EnvScene], resume: bool) -> Result<()> {
    if !resume && run::can_resume(out) {
        return Ok(()); // the trainer refuses to start over a run: leave its record alone
    }
    let names: Vec<&str> = train.iter().map(|s| s.scene.name.as_str()).collect();
    let path = out.join(TRAIN_SCENES);
    if resume && path.exists() {
        let before = read_train_scenes(out)?;
        if before != names {
            bail!(
                "{}: the run trained on {} rooms ({}...), this resume would train on {} ({}...); resume with the run's --train-rooms and --dataset",
                path.display(),
                before.len(),
                before.first().map_or("", String::as_str),
                names.len(),
                names.first().copied().unwrap_or("")
            );
        }
        return Ok(());
    }
    navmem::data::write_atomic(&path, serde_json::to_string(&names)?.as_bytes())?;
    Ok(())
}

/// The training rooms' names a run folder records (`OUT/train_scenes.json`).
pub(crate) fn read_train_scenes(out: &Path) -> Result<Vec<String>> {
    let path = out.join(TRAIN_SCENES);
    let text = std::fs::read_to_string(&path).with_context(|| {
        format!(
            "{}: no training-room record (a run of `navmem train` writes it)",
            path.display()
        )
    })?;
    serde_json::from_str(&text)
        .with_context(|| format!("{}: not a JSON list of scene names", path.display()))
}

/// After a run: the best checkpoint also as f16 (`best_f16.safetensors`, what ships).
fn finish(out: &Path, summary: &run::RunSummary, json_out: bool) -> Result<()> {
    let best = out.join(run::BEST);
    let f16 = out.join("best_f16.safetensors");
    if best.exists() {
        Checkpoint::load(&best)?.save_f16(&f16)?;
    }
    let v = json!({"summary": summary, "out": out.display().to_string(),
                   "best": best.display().to_string(), "best_f16": f16.display().to_string()});
    if json_out {
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        println!(
            "{} frames in {:.0} s ({:.0} frames/s); best validation score {}; {} (f16 copy {})",
            summary.frames,
            summary.seconds,
            summary.frames_per_second,
            summary
                .best_score
                .map_or("-".to_string(), |s| format!("{s:.2}")),
            best.display(),
            f16.display()
        );
    }
    Ok(())
}

/// What the navigation trainers (baseline, memory) read: the target embeddings, the
/// training rooms' features, and the validation episodes with their rooms' features.
struct NavData {
    emb: TargetEmbeddings,
    train: Arc<Vec<navmem::train::EnvScene>>,
    val_eps: Vec<Episode>,
    val_bank: SceneBank,
}

/// The training scenes, the validation episodes and their scenes: the built-in rooms and
/// the shipped val episodes, or a dataset's scenes of each split with val episodes drawn
/// from its val scenes by the shipped sets' rules.
fn nav_data(settings: &Settings, a: &PolicyTrainArgs, val_episodes: usize) -> Result<NavData> {
    let train_ids = navmem::world::split_scenes(settings, Split::Train)?;
    let (val_eps, val_scenes) = navmem::evaluate::episodes_and_scenes(
        settings,
        Split::Val,
        None,
        Some(val_episodes),
        settings.dataset(),
        !a.json,
    )?;
    let val_ids: Vec<navmem::world::SceneId> = val_scenes
        .keys()
        .map(|n| n.parse().map_err(anyhow::Error::msg))
        .collect::<Result<_>>()?;
    let train = Arc::new(navmem::features::env_scenes(
        settings,
        &train_ids,
        a.cache.as_deref(),
        !a.json,
    )?);
    let val_bank = SceneBank::new(Arc::new(navmem::features::env_scenes(
        settings,
        &val_ids,
        a.cache.as_deref(),
        !a.json,
    )?));
    Ok(NavData {
        emb: navmem::agents::target_words(settings)?,
        train,
        val_eps,
        val_bank,
    })
}

/// The (C, H, W) of the scenes' features (all the same: one encoder or one feature file).
fn feature_shape_of(scenes: &[navmem::train::EnvScene]) -> Result<[usize; 3]> {
    let first = scenes.first().context("no training scenes")?;
    let shape = &first.features.header.shape;
    match shape[..] {
        [c, h, w] => Ok([c, h, w]),
        _ => bail!(
            "{}: features of shape {shape:?}, expected (C, H, W)",
            first.scene.name
        ),
    }
}

/// The policy of checkpoint `path` to warm-start a new run in `out` from (refused where
/// `out` already holds a run: that one resumes with --resume).
fn warm_start_policy(path: &Path, out: &Path) -> Result<navmem::train::Policy> {
    if run::can_resume(out) {
        bail!(
            "{} already holds a run; pass --resume to continue it or choose another --out",
            out.display()
        );
    }
    let policy = Checkpoint::load(path)?.policy(&navmem::train::Device::flex().autodiff())?;
    eprintln!("warm start from {}", path.display());
    Ok(policy)
}

/// A warm start's checkpoint must be there before the rooms are loaded.
fn check_init_from(init_from: Option<&Path>) -> Result<()> {
    match init_from {
        Some(p) if !p.is_file() => bail!("--init-from {}: no such file", p.display()),
        _ => Ok(()),
    }
}

fn train_baseline(
    settings: &Settings,
    a: PolicyTrainArgs,
    val_episodes: usize,
    init_from: Option<&Path>,
) -> Result<()> {
    check_init_from(init_from)?;
    // The measured budget and learning rate of the shipped checkpoint (README); the
    // rest is SAVN's.
    let base = A2cConfig {
        total_frames: 1_200_000,
        lr: 1e-3,
        checkpoint_every_frames: 100_000,
        ..Default::default()
    };
    let cfg = build_config(&a, base)?;
    let out = a
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("runs/baseline"));
    let NavData {
        emb,
        train,
        val_eps,
        val_bank,
    } = nav_data(settings, &a, val_episodes)?;
    record_train_scenes(&out, &train, a.resume)?;
    // The network takes the shape of the data (SAVN's 512 x 7 x 7 on its ResNet features).
    let mut cfg = cfg;
    cfg.policy.feature_shape = feature_shape_of(&train)?;
    // The target branch takes the words' size (SAVN's glove_map300d.hdf5: 300).
    cfg.policy.embed_dim = emb.dim();
    let (b, e2) = (cfg.num_envs, emb.clone());
    let mut tr: Box<dyn run::PolicyTrainer> = match (a.mode, init_from) {
        (TrainerMode::A2c, Some(p)) if !a.resume => {
            let policy = warm_start_policy(p, &out)?;
            if policy.config.num_hints() > 0 {
                bail!(
                    "--init-from {}: a memory policy (it has hint inputs); the baseline starts from a baseline",
                    p.display()
                );
            }
            let env = FeatureEnv::new(train.clone(), e2, b, cfg.seed)?;
            Box::new(A2cTrainer::warm_start(cfg, env, policy)?)
        }
        (TrainerMode::A2c, _) => Box::new(trainer(cfg, &out, a.resume, |seed| {
            Ok(FeatureEnv::new(train.clone(), e2, b, seed)?)
        })?),
        (TrainerMode::A3c, Some(_)) if !a.resume => {
            bail!("--init-from is implemented for the A2C trainer (--mode a2c)")
        }
        (TrainerMode::A3c, _) => {
            // One batch-1 environment per worker thread, each with its own seed.
            let envs = |seed: u64| -> Result<Vec<FeatureEnv>> {
                (0..b)
                    .map(|i| {
                        Ok(FeatureEnv::new(
                            train.clone(),
                            e2.clone(),
                            1,
                            seed.wrapping_add(i as u64),
                        )?)
                    })
                    .collect()
            };
            if a.resume {
                if !run::can_resume(&out) {
                    bail!(
                        "--resume: {} holds no {} to resume from",
                        out.display(),
                        run::LAST
                    );
                }
                let ck = run::prepare_resume(&out)?;
                Box::new(navmem::train::A3cTrainer::resume(
                    cfg.clone(),
                    envs(cfg.seed ^ ck.state.frames)?,
                    &ck,
                )?)
            } else {
                if run::can_resume(&out) {
                    bail!("{} already holds a run ({}); pass --resume to continue it or choose another --out", out.display(), run::LAST);
                }
                Box::new(navmem::train::A3cTrainer::new(
                    cfg.clone(),
                    envs(cfg.seed)?,
                )?)
            }
        }
    };
    let opts = RunOptions {
        out: out.clone(),
        // A warm start of the baseline without hints is the equal-budget control's recipe.
        label: if init_from.is_some() {
            "control (fine-tuned baseline)".into()
        } else {
            "baseline".into()
        },
        log_every_updates: 10,
        score_name: "val success %".into(),
        train_figure: "success",
        progress: !a.json,
        curve: Some(plot_curve),
    };
    let mut validate = |p: &navmem::train::Policy| -> Result<Validation, TrainError> {
        let outs = evaluate_policy(
            "baseline",
            p,
            &val_bank,
            &emb,
            &val_eps,
            ActionChoice::Sample,
            0,
        )
        .map_err(TrainError::Data)?;
        let m = navmem::evaluate::Metrics::of(&outs);
        Ok(Validation {
            score: m.success,
            figures: serde_json::to_value(m).expect("json"),
        })
    };
    let summary = run::run(tr.as_mut(), &opts, &mut validate)?;
    finish(&out, &summary, a.json)
}

fn train_explorer(
    settings: &Settings,
    a: PolicyTrainArgs,
    val_runs: usize,
    position_bonus: Option<f32>,
) -> Result<()> {
    if a.mode == TrainerMode::A3c {
        bail!("--mode a3c is implemented for `train baseline` only");
    }
    let base = A2cConfig {
        step_limit: navmem::agents::EXPLORATION_STEPS,
        total_frames: 500_000,
        lr: 1e-3,
        checkpoint_every_frames: 50_000,
        policy: PolicyConfig::explorer(),
        ..Default::default()
    };
    let mut cfg = build_config(&a, base)?;
    if let Some(b) = position_bonus {
        cfg.exploration_position_bonus = b;
    }
    if cfg.policy.has_target() {
        bail!("the explorer has no target branch: set policy.target_channels = 0 and policy.embed_dim = 0");
    }
    let out = a
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("runs/explorer"));
    let train = Arc::new(navmem::features::env_scenes(
        settings,
        &navmem::world::split_scenes(settings, Split::Train)?,
        a.cache.as_deref(),
        !a.json,
    )?);
    let val_bank = SceneBank::new(Arc::new(navmem::features::env_scenes(
        settings,
        &navmem::world::split_scenes(settings, Split::Val)?,
        a.cache.as_deref(),
        !a.json,
    )?));
    record_train_scenes(&out, &train, a.resume)?;
    // The network takes the shape of the data (SAVN's 512 x 7 x 7 on its ResNet features).
    cfg.policy.feature_shape = feature_shape_of(&train)?;
    let (b, bonus) = (cfg.num_envs, cfg.exploration_position_bonus);
    let steps = cfg.step_limit;
    let mut tr = trainer(cfg, &out, a.resume, |seed| {
        Ok(ExploreFeatureEnv::with_position_bonus(
            train.clone(),
            b,
            seed,
            bonus,
        )?)
    })?;
    let opts = RunOptions {
        out: out.clone(),
        label: "explorer".into(),
        log_every_updates: 10,
        score_name: "val objects found %".into(),
        train_figure: "found",
        progress: !a.json,
        curve: Some(plot_curve),
    };
    let mut validate = |p: &navmem::train::Policy| -> Result<Validation, TrainError> {
        let r = evaluate_explorer(
            "explorer",
            p,
            &val_bank,
            val_runs,
            steps,
            ActionChoice::Sample,
            0,
        )
        .map_err(TrainError::Data)?;
        Ok(Validation {
            score: r.overall.objects_found,
            figures: serde_json::to_value(&r).expect("json"),
        })
    };
    let summary = run::run(&mut tr, &opts, &mut validate)?;
    finish(&out, &summary, a.json)
}

/// The memory policy's architecture: the baseline plus 3 hint maps through one shared
/// 1x1 conv (each hint keeps its own rows of the fusion conv, so their order counts).
pub fn memory_policy_config() -> PolicyConfig {
    PolicyConfig {
        hints: Some(navmem::train::HintConfig {
            count: 3,
            shared: true,
        }),
        ..Default::default()
    }
}

fn train_memory(
    settings: &Settings,
    a: PolicyTrainArgs,
    val_episodes: usize,
    per_scene: usize,
    explorer_ck: Option<&Path>,
    init_from: Option<&Path>,
) -> Result<()> {
    use navmem::memory::{MemoryEnv, MemoryPool};
    check_init_from(init_from)?;
    if a.mode == TrainerMode::A3c {
        bail!("--mode a3c is implemented for `train baseline` only");
    }
    // The baseline's budget, learning rate and episodes (a fair comparison).
    let base = A2cConfig {
        total_frames: 1_200_000,
        lr: 1e-3,
        checkpoint_every_frames: 100_000,
        policy: memory_policy_config(),
        ..Default::default()
    };
    let cfg = build_config(&a, base)?;
    let k = cfg.policy.num_hints();
    if k == 0 {
        bail!(
            "the memory policy needs hint maps: set policy.hints = {{ count = 3, shared = true }}"
        );
    }
    if per_scene == 0 {
        bail!("--pool must be at least 1 exploration per room");
    }
    let out = a
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("runs/memory"));
    let NavData {
        emb,
        train,
        val_eps,
        val_bank,
    } = nav_data(settings, &a, val_episodes)?;
    record_train_scenes(&out, &train, a.resume)?;
    // The network takes the shape of the data and the words' size, as the baseline.
    let mut cfg = cfg;
    cfg.policy.feature_shape = feature_shape_of(&train)?;
    cfg.policy.embed_dim = emb.dim();
    let tools = Arc::new(navmem::agents::memory_tools(settings, &train)?);
    let explorer = navmem::agents::load_policy(settings, "explorer", explorer_ck)?;
    navmem::agents::check_scene_shape(explorer.config.feature_shape, &train, "explorer")?;
    let ex_agent =
        navmem::train::PolicyAgent::new("explorer", explorer.clone(), None, ActionChoice::Sample);
    let t0 = std::time::Instant::now();
    let bar =
        navmem::world::Progress::new(train.len() as u64, "exploring the training rooms", !a.json);
    let tick = || bar.inc();
    // S_o scores the target nodes with the built-in words it was trained on (the
    // policy's words may be another table: --glove).
    let pool = Arc::new(MemoryPool::build(
        &train,
        &ex_agent,
        &tools,
        &navmem::agents::builtin_embeddings(),
        per_scene,
        cfg.seed,
        Some(&tick),
    )?);
    bar.finish();
    eprintln!(
        "graph pool: {per_scene} explorations x {} training rooms in {:.0} s",
        train.len(),
        t0.elapsed().as_secs_f64()
    );
    let (b, e2) = (cfg.num_envs, emb.clone());
    let (p2, t2) = (pool.clone(), tools.clone());
    let make_env = |seed| -> Result<MemoryEnv> {
        let nav = FeatureEnv::new(train.clone(), e2, b, seed)?;
        Ok(MemoryEnv::new(nav, p2, t2, k, seed)?)
    };
    let hints = cfg.policy.hints.expect("checked above");
    let mut tr = match init_from {
        Some(p) if !a.resume => {
            let policy = warm_start_policy(p, &out)?
                .with_hint_branch(hints)
                .map_err(|e| anyhow::anyhow!("--init-from {}: {e}", p.display()))?;
            A2cTrainer::warm_start(cfg.clone(), make_env(cfg.seed)?, policy)?
        }
        _ => trainer(cfg, &out, a.resume, make_env)?,
    };
    let opts = RunOptions {
        out: out.clone(),
        label: "memory".into(),
        log_every_updates: 10,
        score_name: "val success %".into(),
        train_figure: "success",
        progress: !a.json,
        curve: Some(plot_curve),
    };
    let mut validate = |p: &navmem::train::Policy| -> Result<Validation, TrainError> {
        let agent = navmem::agents::memory_agent(
            p.clone(),
            explorer.clone(),
            tools.clone(),
            emb.clone(),
            ActionChoice::Sample,
        )
        .map_err(|e| TrainError::Config(format!("{e:#}")))?;
        let opts = navmem::evaluate::EvalOptions {
            seed: 0,
            explore_from: tools.explore_from,
        };
        let outs = navmem::evaluate::evaluate_player(
            &val_bank.nav_scenes(),
            &val_eps,
            &agent,
            &val_bank,
            &opts,
            &|| {},
        )
        .map_err(TrainError::Data)?;
        let outs: Vec<_> = outs.into_iter().map(|(o, _)| o).collect();
        let m = navmem::evaluate::Metrics::of(&outs);
        Ok(Validation {
            score: m.success,
            figures: serde_json::to_value(m).expect("json"),
        })
    };
    let summary = run::run(&mut tr, &opts, &mut validate)?;
    finish(&out, &summary, a.json)
}

pub fn run(settings: &Settings, what: TrainWhat) -> Result<()> {
    match what {
        TrainWhat::Memory {
            args,
            val_episodes,
            pool,
            explorer,
            init_from,
        } => train_memory(
            settings,
            args,
            val_episodes,
            pool,
            explorer.as_deref(),
            init_from.as_deref(),
        ),
        TrainWhat::Baseline {
            args,
            val_episodes,
            init_from,
        } => train_baseline(settings, args, val_episodes, init_from.as_deref()),
        TrainWhat::Explorer {
            args,
            val_runs,
            position_bonus,
        } => train_explorer(settings, args, val_runs, position_bonus),
        TrainWhat::Similarity { sim, true_distance } => {
            train_similarity(settings, sim, true_distance)
        }
        TrainWhat::ObjectSimilarity { sim, width } => train_object_similarity(settings, sim, width),
        TrainWhat::Encoder {
            images,
            epochs,
            out,
            seed,
            place_weight,
            channels,
            json,
        } => {
            let mut arch = navmem::train::CompactConfig::default();
            if let Some(c) = channels {
                arch = arch.with_output_channels(c);
            }
            let mut cfg = navmem::train::TrainConfig {
                arch,
                images,
                epochs,
                seed,
                place_weight,
                progress: !json,
                train_rooms: settings
                    .train_rooms
                    .map(|_| navmem::world::split_scenes(settings, Split::Train))
                    .transpose()?,
                ..Default::default()
            };
            if let Some(out) = out {
                cfg.out = out;
            }
            let r = navmem::train::train_encoder(&cfg)?;
            if json {
                println!("{}", serde_json::to_string_pretty(&r)?);
                return Ok(());
            }
            let q = &r.retrieval;
            println!(
                "encoder {}x{}x{} ({} parameters, {} bytes per state in f16), {} images of {} training rooms, {} epochs",
                r.output_shape[0], r.output_shape[1], r.output_shape[2], r.parameters,
                r.bytes_per_state_f16, r.train_images, r.train_scenes, cfg.epochs
            );
            println!(
                "time: data {:.0} s, training {:.0} s, validation {:.0} s; encode {:.0} images/s on one thread",
                r.seconds_data, r.seconds_train, r.seconds_validate, r.encode_images_per_s_1thread
            );
            println!(
                "val ({} rooms, {} states): visibility mean AUC {:.3} over {} categories; depth MAE {:.3} m (per-cell mean baseline {:.3} m)",
                r.val_scenes, r.val_states, r.mean_auc, r.auc_categories, r.depth_mae_m, r.depth_mae_baseline_m
            );
            println!(
                "place retrieval ({} queries), nearest other state within 1 / 2 actions: trained {:.1}% / {:.1}%, random CNN {:.1}% / {:.1}%, pixels {:.1}% / {:.1}%, chance {:.1}% / {:.1}%",
                q.queries,
                100.0 * q.trained_within1, 100.0 * q.trained_within2,
                100.0 * q.random_cnn_within1, 100.0 * q.random_cnn_within2,
                100.0 * q.pixels_within1, 100.0 * q.pixels_within2,
                100.0 * q.chance_within1, 100.0 * q.chance_within2
            );
            println!(
                "weights: {} ({} bytes); report: {}",
                r.weights_file.display(),
                r.weights_bytes,
                r.weights_file.with_extension("json").display()
            );
            Ok(())
        }
    }
}
