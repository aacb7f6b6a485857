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

mod args;
mod memory;
mod similarity;
pub use args::*;
use memory::train_memory;
use similarity::{train_object_similarity, train_similarity};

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

/// A navigation trainer's run (baseline, memory): its folder (`--out`, else
/// `runs/<name>`), its data ([`nav_data`]; the training scenes recorded in the folder) and
/// `cfg` shaped by the data: the features' (C, H, W) (SAVN's 512 x 7 x 7 on its ResNet
/// features) and the words' size (SAVN's glove_map300d.hdf5: 300).
fn nav_run(
    settings: &Settings,
    a: &PolicyTrainArgs,
    name: &str,
    val_episodes: usize,
    mut cfg: A2cConfig,
) -> Result<(PathBuf, NavData, A2cConfig)> {
    let out = a
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("runs").join(name));
    let data = nav_data(settings, a, val_episodes)?;
    record_train_scenes(&out, &data.train, a.resume)?;
    cfg.policy.feature_shape = feature_shape_of(&data.train)?;
    cfg.policy.embed_dim = data.emb.dim();
    Ok((out, data, cfg))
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
    let (
        out,
        NavData {
            emb,
            train,
            val_eps,
            val_bank,
        },
        cfg,
    ) = nav_run(
        settings,
        &a,
        "baseline",
        val_episodes,
        build_config(&a, base)?,
    )?;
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
        TrainWhat::Detector {
            views_per_room,
            generated_rooms,
            epochs,
            seed,
            out,
            json,
        } => {
            let t = navmem::detector::DetectorTraining {
                views_per_room,
                generated_rooms,
                val_views_per_room: None,
                train: navmem::train::DetectorTrainConfig {
                    epochs,
                    seed,
                    progress: !json,
                    ..Default::default()
                },
                out: out.unwrap_or_else(|| settings.checkpoint("detector")),
                progress: !json,
            };
            let r = navmem::detector::train(settings, &t)?;
            if json {
                println!("{}", serde_json::to_string_pretty(&r)?);
            } else {
                println!(
                    "detector ({} parameters, {} training views, {:.0} s) on {} val views: mean per-category AUC {:.3}; the top-scoring view of a room sees the target in {:.1}% of (room, target) cases; weights {}",
                    r.parameters, r.train_views, r.seconds, r.val_views, r.mean_auc, 100.0 * r.top1_sees_target, r.weights_file
                );
                for (k, v) in &r.per_category_auc {
                    let (p, rc) = r.per_category_precision_recall[k];
                    println!("  {k}: AUC {v:.3}, precision {p:.3}, recall {rc:.3} at 0.5");
                }
            }
            Ok(())
        }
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
