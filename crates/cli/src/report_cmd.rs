//! `navmem report`: the paper's Table 1 and everything behind it as one markdown file, and
//! `navmem reproduce`: retrain every network from scratch, then write that report.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use serde_json::json;

use navmem::task::Split;

use navmem::agents::ExplorationStart;
use navmem::evaluate::{evaluate_agents, sample_episodes, LearnedOpts};
use navmem::{AgentKind, Settings};

/// What `navmem report` evaluates and where it writes.
pub struct ReportOptions {
    pub out: PathBuf,
    pub seeds: std::ops::Range<u64>,
    /// An even sample of this many test episodes (None: all).
    pub episodes: Option<usize>,
    /// Training runs folder with explorer/, baseline/, memory/, baseline_control/ (learning curves, metrics);
    /// default: the pictures shipped under docs/img.
    pub runs: Option<PathBuf>,
    /// The demo's test episode (None: the demo's default).
    pub demo_episode: Option<usize>,
    pub progress: bool,
}

/// The validation whose checkpoint the run kept as its best (frames, score): the first
/// of equal best scores, as the run keeps a new best only when the score improves.
fn best_val(run: &Path) -> Option<(u64, f64)> {
    let rows = navmem::train::run::read_metrics(run).ok()?;
    rows.iter()
        .filter(|r| r["kind"] == "val")
        .filter_map(|r| Some((r["frames"].as_u64()?, r["score"].as_f64()?)))
        .fold(None, |best: Option<(u64, f64)>, v| match best {
            Some(b) if b.1 >= v.1 => Some(b),
            _ => Some(v),
        })
}

pub fn report(settings: &Settings, o: &ReportOptions) -> Result<serde_json::Value> {
    let img = o.out.join("img");
    std::fs::create_dir_all(&img).with_context(|| format!("cannot create {}", img.display()))?;
    // The shipped test episodes, or a dataset's drawn from its test scenes.
    let (all, scenes) = navmem::evaluate::episodes_and_scenes(
        settings,
        Split::Test,
        None,
        None,
        settings.dataset(),
        o.progress,
    )?;
    let eps = sample_episodes(&all, o.episodes.unwrap_or(usize::MAX));
    // The new memory agent, the paper's, the baseline, the equal-budget control where the
    // weights have one (the shipped ones and reproduce's do), and the bounds.
    let mut kinds = vec![
        AgentKind::PoseMemory,
        AgentKind::Memory,
        AgentKind::Baseline,
    ];
    if settings.has_control() {
        kinds.push(AgentKind::Control);
    }
    kinds.extend([AgentKind::Random, AgentKind::Planner]);
    let summaries = evaluate_agents(
        settings,
        &kinds,
        &scenes,
        &eps,
        o.seeds.clone(),
        &LearnedOpts::default(),
        o.progress,
    )?;
    let diag_eps = sample_episodes(&eps, 200);
    let diag = navmem::memory::MemoryDiagnostics::of(&crate::memory_cmd::diagnose(
        settings,
        &diag_eps,
        &navmem::memory::ShortcutRule::default(),
        navmem::agents::EXPLORATION_STEPS,
        0,
        None,
        o.progress,
    )?);

    // Learning curves: from the given runs, else the shipped pictures.
    let shipped = navmem::settings::home()
        .map(|h| h.join("docs").join("img"))
        .unwrap_or_default();
    let mut curves = Vec::new();
    for name in ["explorer", "baseline", "memory", "baseline_control"] {
        let src = match &o.runs {
            Some(r) => r.join(name).join("learning_curve.png"),
            None => shipped.join(name).join("learning_curve.png"),
        };
        if src.exists() {
            let dst = img.join(format!("{name}_learning_curve.png"));
            std::fs::copy(&src, &dst)
                .with_context(|| format!("cannot copy {} to {}", src.display(), dst.display()))?;
            let best = o.runs.as_ref().and_then(|r| best_val(&r.join(name)));
            curves.push((name, dst, best));
        }
    }
    let demo = crate::demo_cmd::cmd_demo(
        settings,
        AgentKind::PoseMemory,
        o.demo_episode,
        &img.join("demo"),
        true,
        true,
    )?;

    let mut md = String::new();
    md.push_str("# navmem report: target-driven navigation with an environment map memory\n\n");
    md.push_str(&format!(
        "Test episodes: {} of {} {} (rooms never seen in training); seeds {:?}; actions sampled from the policies as SAVN evaluates. \
         Memory agents first explore each room for {} steps from {} (not counted in the path; the paper's agent with the trained explorer, \
         the pose-aware agent with its occupancy-map explorer), build the memory (S_f's graph), choose the target node (S_o; the pose-aware agent: the detector), then navigate. Weights: {}.\n\n",
        eps.len(),
        all.len(),
        match settings.dataset() {
            Some(d) => format!("drawn from the test scenes of dataset {}", d.display()),
            None => "shipped".to_string(),
        },
        summaries[0].seeds,
        navmem::agents::EXPLORATION_STEPS,
        settings.memory.explore_from.describe(),
        settings.weights_dir.display()
    ));
    // Rows that read the simulator's truth (diagnostic settings) never share Table 1.
    let (privileged, honest): (Vec<_>, Vec<_>) =
        summaries.iter().cloned().partition(|s| s.is_privileged());
    md.push_str("## Table 1 (Success and SPL in %, mean ± std over seeds)\n\n");
    md.push_str(&navmem::evaluate::table1(&honest));
    if !privileged.is_empty() {
        md.push_str(
            "\n## Privileged diagnostics (they read the simulator's truth: upper bounds, not navigation results)\n\n",
        );
        md.push_str(&navmem::evaluate::table1(&privileged));
    }
    md.push_str("\n`pose-memory` explores with an occupancy map from its depth images and odometry, gives each node a pose by odometry (its actions and whether each succeeded), scores every node with the target detector (RGB + depth), walks the shortest route through the explored cells to the node with the best evidence and says Done; where the memory is not trusted the no-memory control (or the baseline) searches. The memory agents explore 200 steps first (not counted in the path), which the control does not. `memory` is the paper's method: the policy with the route hints of the S_f graph. `control` is the baseline fine-tuned as many frames as the memory policy, without hints (the equal-budget comparison). `planner` follows the graph's route with the exploration's own actions (no policy): the SPTM-style check of how far the graph hints alone go.\n\n");
    // One summary per kind, in the order of `kinds`.
    for (_, s) in kinds.iter().zip(&summaries).filter(|(k, _)| {
        matches!(
            k,
            AgentKind::PoseMemory | AgentKind::Memory | AgentKind::Control
        )
    }) {
        md.push_str(&format!("### {} per room type\n\n{}\n", s.agent, s.table()));
    }
    md.push_str(&format!(
        "## Memory diagnostics ({} test episodes, seed 0)\n\n{}\n",
        diag.episodes,
        crate::memory_cmd::table(&diag)
    ));
    md.push_str("## Learning curves\n\n");
    for (name, file, best) in &curves {
        let rel = file.strip_prefix(&o.out).unwrap_or(file);
        let best = best.map_or(String::new(), |(f, s)| {
            format!(" (best validation {s:.1} at {f} frames)")
        });
        md.push_str(&format!(
            "**{name}**{best}\n\n![{name}]({})\n\n",
            rel.display()
        ));
    }
    md.push_str(&format!(
        "## Demo episode {} (the pose-aware memory agent)\n\n{} in {}: {} after {} actions (optimal {}).\n\n",
        demo["episode"],
        demo["target"].as_str().unwrap_or(""),
        demo["scene"].as_str().unwrap_or(""),
        if demo["success"] == true {
            "success"
        } else {
            "failure"
        },
        demo["path_length"],
        demo["optimal_length"]
    ));
    if let Some(pics) = demo["pictures"].as_array() {
        for p in pics.iter().filter_map(|p| p.as_str()) {
            let p = Path::new(p);
            let rel = p.strip_prefix(&o.out).unwrap_or(p);
            md.push_str(&format!("![{}]({})\n\n", rel.display(), rel.display()));
        }
    }
    let md_file = o.out.join("report.md");
    navmem::data::write_atomic(&md_file, md.as_bytes())?;
    let v = json!({
        "episodes": eps.len(),
        "seeds": summaries[0].seeds,
        "table1": honest.iter().map(|s| json!({
            "agent": s.agent, "mean": s.mean.overall, "std": s.std.overall
        })).collect::<Vec<_>>(),
        "privileged_rows": privileged.iter().map(|s| json!({
            "agent": s.agent, "privileged": s.privileged, "mean": s.mean.overall, "std": s.std.overall
        })).collect::<Vec<_>>(),
        "summaries": summaries,
        "diagnostics": diag,
        "demo": demo,
        "report": md_file.display().to_string(),
    });
    navmem::data::write_atomic(
        &o.out.join("report.json"),
        serde_json::to_string_pretty(&v)?.as_bytes(),
    )?;
    Ok(v)
}

/// Budgets of `navmem reproduce`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Preset {
    /// Small budgets: shows the whole pipeline and the ordering of Table 1, not its figures.
    Quick,
    /// The budgets of the shipped weights (several hours on 2 cores).
    Full,
    /// Tiny budgets (a few minutes): checks that every stage runs and hands on its weights.
    Smoke,
}

struct Budgets {
    explorer_frames: u64,
    /// S_f and S_o training steps.
    sim_steps: usize,
    so_steps: usize,
    /// S_o trains on this many generated rooms (`--train-rooms`; None: the 80 named
    /// training rooms), as the shipped S_o does.
    so_rooms: Option<usize>,
    baseline_frames: u64,
    /// Frames of each fine-tuning of the baseline: the memory policy and, beside it, the
    /// equal-budget no-hint control.
    finetune_frames: u64,
    val_episodes: usize,
    report_seeds: u64,
    report_episodes: Option<usize>,
    pool: usize,
    /// The detector: views per training room, generated rooms added, epochs, views per
    /// val room (None: every state).
    detector: (usize, usize, usize, Option<usize>),
}

/// Learning rate of the fine-tunings (the shipped memory policy's and control's).
const FINETUNE_LR: f64 = 5e-4;

/// Generated rooms the shipped S_o trains on (docs/encoders.md: val AUC 0.851 against
/// 0.822 on the 80 named rooms).
const SO_TRAIN_ROOMS: usize = 320;

impl Preset {
    /// The name `--preset` takes.
    fn name(self) -> &'static str {
        match self {
            Preset::Quick => "quick",
            Preset::Full => "full",
            Preset::Smoke => "smoke",
        }
    }

    fn budgets(self) -> Budgets {
        match self {
            Preset::Quick => Budgets {
                explorer_frames: 100_000,
                sim_steps: 1_000,
                so_steps: 4_000,
                // The 320 rooms' feature cache alone takes ~25 minutes to build.
                so_rooms: None,
                baseline_frames: 300_000,
                finetune_frames: 150_000,
                val_episodes: 100,
                report_seeds: 1,
                report_episodes: Some(300),
                pool: 4,
                detector: (100, 0, 2, None),
            },
            // The shipped weights' recipe (docs/training.md).
            Preset::Full => Budgets {
                explorer_frames: 500_000,
                sim_steps: navmem::train::similarity::SimilarityConfig::default().steps,
                so_steps: navmem::train::similarity::OBJECT_STEPS,
                so_rooms: Some(SO_TRAIN_ROOMS),
                baseline_frames: 1_100_000,
                finetune_frames: 300_000,
                val_episodes: 200,
                report_seeds: 3,
                report_episodes: None,
                pool: 8,
                detector: (300, 160, 4, None),
            },
            Preset::Smoke => Budgets {
                explorer_frames: 3_200,
                sim_steps: 30,
                so_steps: 30,
                so_rooms: None,
                baseline_frames: 3_200,
                finetune_frames: 3_200,
                val_episodes: 20,
                report_seeds: 1,
                report_episodes: Some(20),
                pool: 1,
                detector: (8, 0, 1, Some(20)),
            },
        }
    }
}

/// Retrain explorer, S_f, S_o, the target detector and the baseline into OUT/weights, then fine-tune the
/// baseline twice with the same budget: the memory policy (with the hint branch) and the
/// no-hint control (each run in OUT/runs/<name>, resumable), then write the report to
/// OUT. Stages whose weights exist are kept, so a killed reproduce continues where it
/// stopped.
pub fn reproduce(settings: &Settings, preset: Preset, out: &Path, json_out: bool) -> Result<()> {
    use crate::train::{PolicyTrainArgs, SimilarityArgs, TrainWhat};
    let b = preset.budgets();
    let weights = out.join("weights");
    let runs = out.join("runs");
    std::fs::create_dir_all(&weights)
        .with_context(|| format!("cannot create {}", weights.display()))?;
    let settings = &settings.clone().with_weights_dir(&weights)?;
    let t0 = std::time::Instant::now();
    let policy_args =
        |name: &str, frames: u64, lr: Option<f64>, validations: u64| PolicyTrainArgs {
            config: None,
            frames: Some(frames),
            out: Some(runs.join(name)),
            resume: navmem::train::run::can_resume(&runs.join(name)),
            lr,
            num_envs: None,
            seed: None,
            checkpoint_every: Some((frames / validations).max(1_600)),
            cache: None,
            json: json_out,
            mode: crate::train::TrainerMode::A2c,
        };
    let sim_args = |name: &str, steps: usize| SimilarityArgs {
        steps: Some(steps),
        lr: navmem::train::similarity::SimilarityConfig::default().lr,
        seed: 1,
        out: Some(weights.join(format!("{name}.safetensors"))),
        cache: None,
        json: json_out,
    };
    // A run from scratch ships its best checkpoint (f16); a fine-tuning its last, as the
    // shipped memory policy and control are (validation cannot rank checkpoints a point
    // apart).
    let ship = |run: &str, checkpoint: &str, shipped_as: &str| -> Result<()> {
        let src = runs.join(run).join(checkpoint);
        let dst = weights.join(format!("{shipped_as}.safetensors"));
        navmem::train::Checkpoint::load(&src)
            .and_then(|ck| ck.save_f16(&dst))
            .with_context(|| format!("cannot ship {} as {}", src.display(), dst.display()))
    };
    // Each finished stage's time and the process's peak memory so far, kept across
    // resumes, so a reproduce run over several sittings still has its total.
    let stages = std::cell::RefCell::new(StageTimes::load(out, preset)?);
    let stage = |shipped_as: &str, f: &mut dyn FnMut() -> Result<()>| -> Result<()> {
        if weights.join(format!("{shipped_as}.safetensors")).exists() {
            eprintln!(
                "reproduce: {shipped_as} already trained in {}, kept",
                weights.display()
            );
            return Ok(());
        }
        eprintln!(
            "reproduce: training {shipped_as} ({:.0} s so far)",
            t0.elapsed().as_secs_f64()
        );
        let t = std::time::Instant::now();
        f()?;
        stages
            .borrow_mut()
            .record(shipped_as, t.elapsed().as_secs_f64())
    };
    stage("explorer", &mut || {
        crate::train::run(
            settings,
            TrainWhat::Explorer {
                args: policy_args("explorer", b.explorer_frames, None, 10),
                val_runs: 2,
                position_bonus: None,
            },
        )?;
        ship("explorer", "best.safetensors", "explorer")
    })?;
    stage("sf", &mut || {
        crate::train::run(
            settings,
            TrainWhat::Similarity {
                sim: sim_args("sf", b.sim_steps),
                true_distance: false,
            },
        )
    })?;
    stage("so", &mut || {
        // Generated rooms for the built-in world only, unless --train-rooms chose the
        // training rooms of every stage.
        let rooms = match (b.so_rooms, settings.dataset(), settings.train_rooms) {
            (Some(n), None, None) => settings.clone().with_train_rooms(n)?,
            _ => settings.clone(),
        };
        crate::train::run(
            &rooms,
            TrainWhat::ObjectSimilarity {
                sim: sim_args("so", b.so_steps),
                width: navmem::train::similarity::OBJECT_HIDDEN,
            },
        )
    })?;
    // A dataset has no instance labels to train it on (its pose-aware agent scores with
    // S_o).
    if settings.dataset().is_some() {
        eprintln!("reproduce: a dataset has no instance labels: no detector is trained (the pose-aware agent scores with S_o)");
    } else {
        stage("detector", &mut || {
            let (views_per_room, generated_rooms, epochs, val_views_per_room) = b.detector;
            navmem::detector::train(
                settings,
                &navmem::detector::DetectorTraining {
                    views_per_room,
                    generated_rooms,
                    val_views_per_room,
                    train: navmem::train::DetectorTrainConfig {
                        epochs,
                        progress: !json_out,
                        ..Default::default()
                    },
                    out: weights.join("detector.safetensors"),
                    progress: !json_out,
                },
            )
            .map(|_| ())
        })?;
    }
    // The weights folder's own detector from here on.
    let settings = &settings.clone().with_weights_dir(&weights)?;
    stage("baseline", &mut || {
        crate::train::run(
            settings,
            TrainWhat::Baseline {
                args: policy_args("baseline", b.baseline_frames, None, 10),
                val_episodes: b.val_episodes,
                init_from: None,
            },
        )?;
        ship("baseline", "best.safetensors", "baseline")
    })?;
    let baseline = settings.checkpoint("baseline");
    // The memory agents load the policy trained for their exploration start.
    let memory_as = match settings.memory.explore_from {
        ExplorationStart::EpisodeStart => "memory_start",
        ExplorationStart::Random => "memory",
    };
    stage(memory_as, &mut || {
        crate::train::run(
            settings,
            TrainWhat::Memory {
                args: policy_args("memory", b.finetune_frames, Some(FINETUNE_LR), 3),
                val_episodes: b.val_episodes,
                pool: b.pool,
                explorer: None,
                init_from: Some(baseline.clone()),
            },
        )?;
        ship("memory", navmem::train::run::LAST, memory_as)
    })?;
    stage("baseline_control", &mut || {
        crate::train::run(
            settings,
            TrainWhat::Baseline {
                args: policy_args("baseline_control", b.finetune_frames, Some(FINETUNE_LR), 3),
                val_episodes: b.val_episodes,
                init_from: Some(baseline.clone()),
            },
        )?;
        ship(
            "baseline_control",
            navmem::train::run::LAST,
            "baseline_control",
        )
    })?;
    eprintln!(
        "reproduce: writing the report ({:.0} s so far)",
        t0.elapsed().as_secs_f64()
    );
    let t = std::time::Instant::now();
    let v = report(
        settings,
        &ReportOptions {
            out: out.to_path_buf(),
            seeds: 0..b.report_seeds,
            episodes: b.report_episodes,
            runs: Some(runs.clone()),
            demo_episode: None,
            progress: !json_out,
        },
    )?;
    let mut stages = stages.into_inner();
    stages.record("report", t.elapsed().as_secs_f64())?;
    if json_out {
        crate::output::print_json(&json!({
            "preset": preset.name(), "seconds": t0.elapsed().as_secs_f64(),
            "stages": stages.value, "report": v,
        }));
    } else {
        println!(
            "reproduce ({}) done in {:.0} s (every stage, resumed ones included: {:.0} s, peak memory {:.2} GB, {}): weights in {}, report {}",
            preset.name(),
            t0.elapsed().as_secs_f64(),
            stages.total_seconds(),
            stages.peak_bytes() as f64 / 1e9,
            stages.path.display(),
            weights.display(),
            out.join("report.md").display()
        );
    }
    Ok(())
}

/// `OUT/stages.json`: the wall time of each finished stage of `reproduce` and the peak
/// resident memory of the process that ran it (written after every stage, atomically).
struct StageTimes {
    path: PathBuf,
    value: serde_json::Value,
}

impl StageTimes {
    /// The record in `out`, else an empty one; a record of another preset is an error
    /// (its stages' weights would be mixed with this preset's).
    fn load(out: &Path, preset: Preset) -> Result<Self> {
        let path = out.join("stages.json");
        let value = match std::fs::read_to_string(&path) {
            Ok(text) => {
                let v: serde_json::Value = serde_json::from_str(&text)
                    .with_context(|| format!("{}: not a stage record", path.display()))?;
                let was = v["preset"].as_str().unwrap_or("?");
                if was != preset.name() {
                    anyhow::bail!(
                        "{}: {} holds the {was} preset's stages, not {}'s: choose another --out",
                        path.display(),
                        out.display(),
                        preset.name()
                    );
                }
                v
            }
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
                json!({"preset": preset.name(), "stages": []})
            }
            Err(e) => return Err(anyhow::anyhow!("cannot read {}: {e}", path.display())),
        };
        Ok(StageTimes { path, value })
    }

    fn record(&mut self, stage: &str, seconds: f64) -> Result<()> {
        let peak = crate::bench::peak_resident_bytes();
        if let Some(list) = self.value["stages"].as_array_mut() {
            list.retain(|s| s["stage"] != stage);
            list.push(json!({"stage": stage, "seconds": seconds, "peak_resident_bytes": peak}));
        }
        self.value["total_seconds"] = json!(self.total_seconds());
        self.value["peak_resident_bytes"] = json!(self.peak_bytes());
        navmem::data::write_atomic(
            &self.path,
            serde_json::to_string_pretty(&self.value)?.as_bytes(),
        )?;
        Ok(())
    }

    fn stages(&self) -> impl Iterator<Item = &serde_json::Value> {
        self.value["stages"].as_array().into_iter().flatten()
    }

    fn total_seconds(&self) -> f64 {
        self.stages().filter_map(|s| s["seconds"].as_f64()).sum()
    }

    fn peak_bytes(&self) -> u64 {
        self.stages()
            .filter_map(|s| s["peak_resident_bytes"].as_u64())
            .max()
            .unwrap_or(0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_best_validation_is_the_first_of_equal_best_scores() {
        let dir = std::env::temp_dir().join(format!("navmem-best-val-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let rows = [(100, 20.0), (200, 33.5), (300, 30.0), (400, 33.5)]
            .map(|(f, s)| format!("{{\"kind\":\"val\",\"frames\":{f},\"score\":{s}}}\n"))
            .concat();
        std::fs::write(dir.join(navmem::train::run::METRICS_FILE), rows).unwrap();
        let best = best_val(&dir);
        std::fs::remove_dir_all(&dir).unwrap();
        assert_eq!(best, Some((200, 33.5)));
    }
}
