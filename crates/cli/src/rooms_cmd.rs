//! `navmem eval-rooms`: Success and SPL of baselines trained on training sets of different
//! sizes (`--train-rooms N`), against the number of their training rooms, on the same
//! episodes and seeds: a table, the JSON of every run and a plot.

use std::path::{Path, PathBuf};

use anyhow::{bail, Result};
use serde_json::json;

use navmem::evaluate::{episodes_and_scenes, evaluate_agents, LearnedOpts};
use navmem::pictures::plot::{save_charts, Chart, Series, PALETTE};
use navmem::task::Split;
use navmem::{AgentKind, Settings};

use crate::output::print_json;

/// Which checkpoint of each run is evaluated.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub(crate) enum RunCheckpoint {
    /// `best.safetensors`: the best validation score of the run (how the shipped baseline
    /// was chosen).
    Best,
    /// `last.safetensors`: the end of the run.
    Last,
}

/// One run folder's training set and validation record.
struct RunInfo {
    dir: PathBuf,
    rooms: usize,
    generated: bool,
    best_val: Option<f64>,
    frames: Option<u64>,
}

fn run_info(dir: &Path) -> Result<RunInfo> {
    let names = crate::train::read_train_scenes(dir)?;
    if names.is_empty() {
        bail!(
            "{}: an empty list of training rooms",
            dir.join(crate::train::TRAIN_SCENES).display()
        );
    }
    // The validation rows of the run: the best score and the frames trained.
    let metrics = dir.join(navmem::train::run::METRICS_FILE);
    let (mut best_val, mut frames) = (None::<f64>, None::<u64>);
    if let Ok(text) = std::fs::read_to_string(&metrics) {
        for row in text
            .lines()
            .filter_map(|l| serde_json::from_str::<serde_json::Value>(l).ok())
        {
            if row["kind"] == "val" {
                if let Some(s) = row["score"].as_f64() {
                    best_val = Some(best_val.map_or(s, |b| b.max(s)));
                }
            }
            if let Some(f) = row["frames"].as_u64() {
                frames = Some(frames.map_or(f, |m| m.max(f)));
            }
        }
    }
    Ok(RunInfo {
        dir: dir.to_path_buf(),
        rooms: names.len(),
        generated: names.iter().all(|n| n.starts_with("Gen-")),
        best_val,
        frames,
    })
}

#[allow(clippy::too_many_arguments)]
pub(crate) fn cmd_eval_rooms(
    settings: &Settings,
    runs: &[PathBuf],
    which: RunCheckpoint,
    split: Split,
    sample: Option<usize>,
    seeds: u64,
    plot: Option<&Path>,
    json_out: bool,
) -> Result<()> {
    let mut infos: Vec<RunInfo> = runs.iter().map(|d| run_info(d)).collect::<Result<_>>()?;
    infos.sort_by_key(|r| (r.rooms, !r.generated));
    let file = match which {
        RunCheckpoint::Best => navmem::train::run::BEST,
        RunCheckpoint::Last => navmem::train::run::LAST,
    };
    let (eps, scenes) =
        episodes_and_scenes(settings, split, None, sample, settings.dataset(), !json_out)?;
    let mut summaries = Vec::new();
    for r in &infos {
        let ck = r.dir.join(file);
        if !ck.is_file() {
            bail!("{}: no such checkpoint", ck.display());
        }
        let learned = LearnedOpts {
            checkpoint: Some(ck),
            greedy: false,
        };
        let mut s = evaluate_agents(
            settings,
            &[AgentKind::Baseline],
            &scenes,
            &eps,
            0..seeds,
            &learned,
            !json_out,
        )?
        .remove(0);
        s.agent = format!(
            "baseline, {} {} rooms ({}, {})",
            r.rooms,
            if r.generated { "generated" } else { "named" },
            r.dir.display(),
            file
        );
        summaries.push(s);
    }
    if let Some(p) = plot {
        draw(&infos, &summaries, split, p)?;
        if !json_out {
            println!("plot: {}", p.display());
        }
    }
    if json_out {
        let rows: Vec<serde_json::Value> = infos
            .iter()
            .zip(&summaries)
            .map(|(r, s)| {
                json!({
                    "run": r.dir.display().to_string(), "train_rooms": r.rooms,
                    "generated": r.generated, "frames": r.frames, "best_val_success": r.best_val,
                    "checkpoint": file, "mean": s.mean.overall, "std": s.std.overall,
                    "per_seed": s.per_seed.iter().map(|p| p.overall).collect::<Vec<_>>(),
                })
            })
            .collect();
        print_json(
            &json!({"split": split.to_string(), "seeds": seeds, "episodes": eps.len(), "runs": rows}),
        );
        return Ok(());
    }
    println!(
        "baselines against their training rooms ({split} split, {} episodes, seeds 0-{}):\n",
        eps.len(),
        seeds - 1
    );
    print!("{}", navmem::evaluate::table1(&summaries));
    for r in &infos {
        println!(
            "{}: {} rooms, {} frames, best validation success {}",
            r.dir.display(),
            r.rooms,
            r.frames.map_or("-".into(), |f| f.to_string()),
            r.best_val.map_or("-".into(), |v| format!("{v:.1}"))
        );
    }
    Ok(())
}

/// Success and SPL (all episodes and L>=5) against the training rooms, generated rooms only
/// joined by lines (a named-room run is its own dot).
fn draw(
    infos: &[RunInfo],
    summaries: &[navmem::evaluate::SeedSummary],
    split: Split,
    path: &Path,
) -> Result<()> {
    let series =
        |label: &str, color, pick: fn(&navmem::evaluate::Metrics) -> f64, generated| Series {
            label: label.to_string(),
            color,
            points: infos
                .iter()
                .zip(summaries)
                .filter(|(r, _)| r.generated == generated)
                .map(|(r, s)| (r.rooms as f64, pick(&s.mean.overall)))
                .collect(),
            dots: true,
        };
    let panel = |what: &str,
                 all: fn(&navmem::evaluate::Metrics) -> f64,
                 l5: fn(&navmem::evaluate::Metrics) -> f64| {
        let mut s = vec![
            series(&format!("{what}, all"), PALETTE[0], all, true),
            series(&format!("{what}, L>=5"), PALETTE[1], l5, true),
        ];
        if infos.iter().any(|r| !r.generated) {
            s.push(series("named rooms, all", PALETTE[2], all, false));
            s.push(series("named rooms, L>=5", PALETTE[3], l5, false));
        }
        s.retain(|x| !x.points.is_empty());
        // From zero, so that the gaps between the sets read at their true size.
        let top = s
            .iter()
            .flat_map(|x| x.points.iter().map(|p| p.1))
            .fold(1.0, f64::max);
        Chart {
            title: format!("baseline {what} % ({split})"),
            x_label: "training rooms".into(),
            series: s,
            y_range: Some((0.0, top * 1.25)),
        }
    };
    let charts = [
        panel("Success", |m| m.success, |m| m.success_l5),
        panel("SPL", |m| m.spl, |m| m.spl_l5),
    ];
    save_charts(&charts, path).map_err(anyhow::Error::msg)
}
