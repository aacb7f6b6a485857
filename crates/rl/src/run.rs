//! A training run on disk, shared by every policy trainer (baseline, explorer, memory):
//!
//! ```text
//! OUT/config.toml         the A2C configuration of the run
//! OUT/metrics.jsonl       one row per log interval ("train") and per validation ("val")
//! OUT/last.safetensors    the latest checkpoint (every `checkpoint_every_frames`)
//! OUT/resume.safetensors  the trainer's state at that checkpoint (Adam, RNG, LSTM, episodes)
//! OUT/best.safetensors    the checkpoint with the best validation score so far
//! OUT/learning_curve.png  training and validation curves, redrawn at each validation
//! OUT/run.lock            held while a run writes here (one training per folder)
//! ```
//!
//! At every checkpoint interval the run validates, keeps `best` when the score improved,
//! then writes the trainer state and `last` (all atomically). A resume starts from `last`,
//! drops the metrics rows written after it (they belong to frames that will be replayed)
//! and, with the trainer state of the same update ([`resume_state`],
//! [`crate::A2cTrainer::restore`]), continues exactly: at one thread the resumed run ends
//! on the uninterrupted run's weights bit for bit. Without it (an environment that cannot
//! save its episodes, the asynchronous trainer, a kill between the two writes) the weights
//! and counters are exact and Adam, the episodes and the random stream restart. A kill
//! loses at most one checkpoint interval.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

use serde::{Deserialize, Serialize};
use serde_json::{json, Value};

use crate::a2c::{A2cConfig, A2cTrainer, UpdateStats};
use crate::checkpoint::{Checkpoint, TrainState};
use crate::env::TrainEnv;
use crate::policy::Policy;
use crate::resume::ResumeState;
use crate::TrainError;

/// The run folder's metrics log: one JSON row per line.
pub const METRICS_FILE: &str = "metrics.jsonl";
/// The latest checkpoint in the run folder (a run resumes from it).
pub const LAST: &str = "last.safetensors";
/// The checkpoint of the best validation score in the run folder.
pub const BEST: &str = "best.safetensors";
/// The learning-curve picture in the run folder.
pub const CURVE: &str = "learning_curve.png";
/// The run's trainer config, written at the start.
pub const CONFIG: &str = "config.toml";
/// The trainer's state at the latest checkpoint (what an exact resume needs).
pub const RESUME: &str = "resume.safetensors";
/// The run folder's lock file: locked while a run writes there.
pub const LOCK: &str = "run.lock";

/// Exclusive hold on a run folder while it lives: two trainings pointed at one folder
/// would interleave their metrics and overwrite each other's checkpoints. It is the
/// operating system's advisory lock on [`LOCK`], so a killed run leaves the file but not
/// the lock.
#[derive(Debug)]
pub struct RunLock {
    _file: std::fs::File,
}

impl RunLock {
    /// Lock `out` (created if missing); an error naming the folder if another process
    /// holds it.
    pub fn acquire(out: &Path) -> Result<Self, TrainError> {
        std::fs::create_dir_all(out).map_err(|e| TrainError::Io(out.to_path_buf(), e))?;
        let path = out.join(LOCK);
        let file = std::fs::OpenOptions::new()
            .create(true)
            .truncate(false)
            .write(true)
            .open(&path)
            .map_err(|e| TrainError::Io(path.clone(), e))?;
        match file.try_lock() {
            Ok(()) => Ok(RunLock { _file: file }),
            Err(std::fs::TryLockError::WouldBlock) => Err(TrainError::Config(format!(
                "{}: another training is writing to this run folder (it holds {}); \
                 wait for it to finish or choose another --out",
                out.display(),
                path.display()
            ))),
            Err(std::fs::TryLockError::Error(e)) => Err(TrainError::Io(path, e)),
        }
    }
}

/// What a validation pass found: `score` (higher is better) picks the best checkpoint;
/// `figures` go to the metrics log as they are.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Validation {
    /// The score that picks the best checkpoint (higher is better).
    pub score: f64,
    /// Every figure of the pass, written to the metrics log as is.
    pub figures: Value,
}

/// How a run logs.
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// The run folder (checkpoints, metrics, config, curve).
    pub out: PathBuf,
    /// Name in the progress bar and on the curve ("baseline", "explorer").
    pub label: String,
    /// A metrics row every this many updates.
    pub log_every_updates: u64,
    /// Name and unit of the score (for the curve), e.g. "val success %".
    pub score_name: String,
    /// Training figure to plot beside the score: "success" or "found".
    pub train_figure: &'static str,
    /// Whether to show a progress bar.
    pub progress: bool,
    /// Draws `OUT/learning_curve.png` from the metrics rows after each validation (the
    /// trainer draws nothing itself; the command passes a plotter).
    pub curve: Option<CurveFn>,
}

/// A learning-curve plotter: the metrics rows so far and the run's options.
pub type CurveFn = fn(&[Value], &RunOptions) -> Result<(), String>;

/// The run's outcome.
#[derive(Debug, Clone, Serialize)]
pub struct RunSummary {
    /// Frames trained in total (a resumed run's earlier frames included).
    pub frames: u64,
    /// Updates in total.
    pub updates: u64,
    /// Wall-clock seconds of this session.
    pub seconds: f64,
    /// Frames per second of this session.
    pub frames_per_second: f64,
    /// The best validation score (None without a validation).
    pub best_score: Option<f64>,
    /// The last validation of this session, if any.
    pub last_validation: Option<Validation>,
}

/// Metrics rows of `out` (empty when none).
pub fn read_metrics(out: &Path) -> Result<Vec<Value>, TrainError> {
    let path = out.join(METRICS_FILE);
    if !path.exists() {
        return Ok(Vec::new());
    }
    let text = std::fs::read_to_string(&path).map_err(|e| TrainError::Io(path.clone(), e))?;
    let mut rows = Vec::new();
    for (i, line) in text.lines().enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        match serde_json::from_str::<Value>(line) {
            Ok(v) => rows.push(v),
            // A kill can cut the last line short; anything else is corruption.
            Err(_) if i + 1 == text.lines().count() => break,
            Err(e) => {
                return Err(TrainError::Data(format!(
                    "{}: line {}: {e}",
                    path.display(),
                    i + 1
                )))
            }
        }
    }
    Ok(rows)
}

fn append(out: &Path, row: &Value) -> Result<(), TrainError> {
    let path = out.join(METRICS_FILE);
    let mut f = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(&path)
        .map_err(|e| TrainError::Io(path.clone(), e))?;
    writeln!(f, "{row}").map_err(|e| TrainError::Io(path.clone(), e))
}

/// Keep only the rows up to `frames` (resume), rewriting the log atomically.
fn truncate_metrics(out: &Path, frames: u64) -> Result<(), TrainError> {
    let rows = read_metrics(out)?;
    let kept: String = rows
        .iter()
        .filter(|r| r["frames"].as_u64().unwrap_or(0) <= frames)
        .map(|r| format!("{r}\n"))
        .collect();
    navmem_nn::weights::write_atomic(&out.join(METRICS_FILE), kept.as_bytes())?;
    Ok(())
}

/// Whether `out` holds a run to resume.
pub fn can_resume(out: &Path) -> bool {
    out.join(LAST).exists()
}

/// The checkpoint to resume from, with the metrics log cut back to it.
pub fn prepare_resume(out: &Path) -> Result<Checkpoint, TrainError> {
    let _lock = RunLock::acquire(out)?;
    let ck = Checkpoint::load(&out.join(LAST))?;
    truncate_metrics(out, ck.state.frames)?;
    Ok(ck)
}

/// The trainer state saved with `out`'s latest checkpoint `ck`, if there is one of the
/// same update (`None`: the resume is from the weights and counters alone).
pub fn resume_state(out: &Path, ck: &Checkpoint) -> Result<Option<ResumeState>, TrainError> {
    let path = out.join(RESUME);
    if !path.exists() {
        return Ok(None);
    }
    let st = ResumeState::load(&path)?;
    Ok((st.updates == ck.state.updates).then_some(st))
}

/// What [`run`] needs of a trainer: the batched [`A2cTrainer`] and the asynchronous
/// [`crate::A3cTrainer`] both drive the same on-disk run.
pub trait PolicyTrainer {
    /// Train some frames (one batched update, or a round of the asynchronous workers).
    fn update(&mut self) -> Result<UpdateStats, TrainError>;
    /// The training settings.
    fn config(&self) -> &A2cConfig;
    /// Frames, updates, episodes and the best validation score so far.
    fn counters(&self) -> TrainState;
    /// Record `score` as the best validation score so far (saved with the counters).
    fn set_best(&mut self, score: f64);
    /// The current weights and counters (refuses non-finite weights).
    fn checkpoint(&self) -> Result<Checkpoint, TrainError>;
    /// Inference-mode copy of the policy.
    fn actor(&self) -> Policy;
    /// What an exact resume needs beyond the checkpoint (`None`: not saved).
    fn resume_state(&self) -> Result<Option<ResumeState>, TrainError> {
        Ok(None)
    }
}

impl<E: TrainEnv> PolicyTrainer for A2cTrainer<E> {
    fn update(&mut self) -> Result<UpdateStats, TrainError> {
        A2cTrainer::update(self)
    }
    fn config(&self) -> &A2cConfig {
        &self.cfg
    }
    fn counters(&self) -> TrainState {
        self.state.clone()
    }
    fn set_best(&mut self, score: f64) {
        self.state.best_val_success = Some(score);
    }
    fn checkpoint(&self) -> Result<Checkpoint, TrainError> {
        A2cTrainer::checkpoint(self)
    }
    fn actor(&self) -> Policy {
        A2cTrainer::actor(self)
    }
    fn resume_state(&self) -> Result<Option<ResumeState>, TrainError> {
        A2cTrainer::resume_state(self)
    }
}

impl<E: TrainEnv + Send> PolicyTrainer for crate::A3cTrainer<E> {
    fn update(&mut self) -> Result<UpdateStats, TrainError> {
        crate::A3cTrainer::update(self)
    }
    fn config(&self) -> &A2cConfig {
        &self.cfg
    }
    fn counters(&self) -> TrainState {
        self.state()
    }
    fn set_best(&mut self, score: f64) {
        crate::A3cTrainer::set_best(self, score)
    }
    fn checkpoint(&self) -> Result<Checkpoint, TrainError> {
        crate::A3cTrainer::checkpoint(self)
    }
    fn actor(&self) -> Policy {
        crate::A3cTrainer::actor(self)
    }
}

fn remove_stale(path: &Path) -> Result<(), TrainError> {
    match std::fs::remove_file(path) {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
            Err(TrainError::Io(path.to_path_buf(), e))
        }
        _ => Ok(()),
    }
}

/// Train until the config's frame budget, validating and checkpointing on the way.
pub fn run(
    trainer: &mut dyn PolicyTrainer,
    opts: &RunOptions,
    validate: &mut dyn FnMut(&Policy) -> Result<Validation, TrainError>,
) -> Result<RunSummary, TrainError> {
    let out = &opts.out;
    let _lock = RunLock::acquire(out)?;
    navmem_nn::weights::write_atomic(&out.join(CONFIG), trainer.config().to_toml().as_bytes())?;
    let total = trainer.config().total_frames;
    let every = trainer.config().checkpoint_every_frames.max(1);
    let bar = if opts.progress {
        indicatif::ProgressBar::new(total)
    } else {
        indicatif::ProgressBar::hidden()
    };
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{prefix} [{elapsed_precise}] {wide_bar} {pos}/{len} frames ({per_sec}, eta {eta}) {msg}",
        )
        .expect("template")
        .progress_chars("=> "),
    );
    bar.set_prefix(opts.label.clone());
    bar.set_position(trainer.counters().frames);

    let t0 = Instant::now();
    let f0 = trainer.counters().frames;
    let mut window: Vec<UpdateStats> = Vec::new();
    let mut t_window = Instant::now();
    let mut f_window = trainer.counters().frames;
    let mut next_ck = (trainer.counters().frames / every + 1) * every;
    let mut last_val = None;
    while trainer.counters().frames < total {
        let st = trainer.update()?;
        window.push(st);
        bar.set_position(trainer.counters().frames);
        if window.len() as u64 >= opts.log_every_updates.max(1) {
            let eps: u64 = window.iter().map(|s| s.episodes).sum();
            let n = eps.max(1) as f64;
            let frames_w = (trainer.counters().frames - f_window) as f64;
            let last = window.last().expect("non-empty");
            let row = json!({
                "kind": "train",
                "frames": trainer.counters().frames,
                "updates": trainer.counters().updates,
                "seconds": t0.elapsed().as_secs_f64(),
                "fps": frames_w / t_window.elapsed().as_secs_f64(),
                "episodes": eps,
                "success": window.iter().map(|s| s.successes).sum::<u64>() as f64 / n,
                "found": window.iter().map(|s| s.found_sum).sum::<f64>() / n,
                "reward": window.iter().map(|s| s.reward_sum).sum::<f64>() / n,
                "loss": last.loss.total,
                "policy_loss": last.loss.policy,
                "value_loss": last.loss.value,
                "entropy": last.loss.entropy,
                "grad_norm": last.grad_norm,
            });
            bar.set_message(format!(
                "{} {:.1}% return {:+.2} H {:.2}",
                opts.train_figure,
                100.0 * row[opts.train_figure].as_f64().unwrap_or(0.0),
                row["reward"].as_f64().unwrap_or(0.0),
                last.loss.entropy
            ));
            append(out, &row)?;
            window.clear();
            t_window = Instant::now();
            f_window = trainer.counters().frames;
        }
        if trainer.counters().frames >= next_ck || trainer.counters().frames >= total {
            next_ck = (trainer.counters().frames / every + 1) * every;
            let ck = trainer.checkpoint()?;
            let v = validate(&trainer.actor())?;
            let better = trainer
                .counters()
                .best_val_success
                .is_none_or(|b| v.score > b);
            if better {
                trainer.set_best(v.score);
                let mut best = ck.clone();
                best.state.best_val_success = Some(v.score);
                best.save(&out.join(BEST))?;
            }
            append(
                out,
                &json!({"kind": "val", "frames": trainer.counters().frames, "score": v.score,
                        "best": better, "figures": v.figures}),
            )?;
            // The trainer state first: `last` names the update a resume starts from, and
            // a state of another update is ignored.
            match trainer.resume_state()? {
                Some(st) => navmem_nn::weights::write_atomic(&out.join(RESUME), &st.to_bytes()?)?,
                None => remove_stale(&out.join(RESUME))?,
            }
            trainer.checkpoint()?.save(&out.join(LAST))?;
            if let Some(draw) = opts.curve {
                draw(&read_metrics(out)?, opts).map_err(TrainError::Data)?;
            }
            let line = format!(
                "{} frames {}: {} {:.2}{}",
                opts.label,
                trainer.counters().frames,
                opts.score_name,
                v.score,
                if better { " (best)" } else { "" }
            );
            // A bar drawn on a terminal prints above itself; a log (stderr not a
            // terminal) gets the plain line.
            if !bar.is_hidden() {
                bar.println(line);
            } else if opts.progress {
                eprintln!("{line}");
            }
            last_val = Some(v);
        }
    }
    bar.finish_and_clear();
    let secs = t0.elapsed().as_secs_f64();
    Ok(RunSummary {
        frames: trainer.counters().frames,
        updates: trainer.counters().updates,
        seconds: secs,
        frames_per_second: (trainer.counters().frames - f0) as f64 / secs.max(1e-9),
        best_score: trainer.counters().best_val_success,
        last_validation: last_val,
    })
}
