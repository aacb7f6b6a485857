//! The `navmem` command: wiring only (the flags in `cli`, one module per command); the work
//! lives in the library crates.

mod bench;
mod cli;
mod dataset_cmd;
mod demo_cmd;
mod eval_cmd;
mod explore_cmd;
mod export_cmd;
mod features_cmd;
mod memory_cmd;
mod output;
mod pictures;
mod render_cmd;
mod report_cmd;
mod rooms_cmd;
mod scenes_cmd;
mod train;

use anyhow::{bail, Context, Result};
use clap::Parser;

use navmem::evaluate::LearnedOpts;
use navmem::task::Split;
use navmem::Settings;

use crate::cli::{BenchWhat, Cli, Command, Exploration, ExploreFrom, Relocalize, TargetNode, View};
use crate::output::print_json;

fn main() {
    // Output piped into a reader that stops early (`navmem scenes | head`) ends when the
    // pipe closes: exit quietly as Unix tools do instead of panicking on the write.
    #[cfg(unix)]
    // SAFETY: restoring the default disposition of SIGPIPE before any thread starts.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_env("NAVMEM_LOG")
                .unwrap_or_else(|_| "warn".into()),
        )
        .with_writer(std::io::stderr)
        // Colour only for a terminal: a log file or a pipe gets plain text.
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
        .init();
    if let Err(e) = run(Cli::parse()) {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}

fn run(cli: Cli) -> Result<()> {
    let settings = settings_of(&cli)?;
    let s = &settings;
    let dataset = cli.dataset.clone();
    match cli.command {
        Command::Scenes {
            split,
            room_type,
            scheme,
            json,
        } => match &dataset {
            Some(dir) => dataset_cmd::scenes(dir, split, room_type, scheme, json),
            None => scenes_cmd::cmd_scenes(s, split, room_type, scheme, json),
        },
        Command::Render {
            scene,
            state,
            size,
            fov,
            view,
            out,
            json,
        } => match &dataset {
            Some(dir) => dataset_cmd::render(dir, scene, state, view == View::Rgb, &out, json),
            None => render_cmd::cmd_render(scene, state, &size, fov, view, &out, json),
        },
        Command::Birdview {
            scene,
            out,
            path,
            episode,
            agent,
            split,
            json,
        } => render_cmd::cmd_birdview(s, scene, &out, path.as_deref(), episode, agent, split, json),
        Command::Eval {
            agent,
            split,
            episodes,
            sample,
            seed,
            seeds,
            checkpoint,
            greedy,
            alone,
            json,
        } => eval_cmd::cmd_eval(
            s,
            agent,
            split,
            episodes.as_deref(),
            sample,
            seed..seed.checked_add(seeds).with_context(|| {
                format!(
                    "--seed {seed} --seeds {seeds}: the seeds run past {}",
                    u64::MAX
                )
            })?,
            LearnedOpts { checkpoint, greedy },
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
        } => export_cmd::cmd_export(
            s,
            &out,
            scenes,
            split,
            scheme,
            images.then_some(size.as_str()),
            cli.features.as_deref(),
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
                    seeds: 0..seeds,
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
        } => demo_cmd::cmd_demo(s, agent, episode, &out, json, false).map(|_| ()),
        Command::Bench {
            what,
            split,
            sample,
            widths,
            agents,
            json,
        } => match what {
            BenchWhat::Sim => bench::sim(json),
            BenchWhat::Memory => bench::memory(json),
            BenchWhat::Acting => bench::acting(json),
            BenchWhat::Lstm => bench::lstm(json),
            BenchWhat::Dataset => bench::dataset(s, split.unwrap_or(Split::Train), json),
            BenchWhat::Eval => bench::eval(
                s,
                split.unwrap_or(Split::Test),
                sample,
                &agents,
                &widths,
                json,
            ),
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
            encoder,
            weights,
            split,
            scenes,
            cache,
            encode_images,
            json,
        } => match &dataset {
            Some(dir) => {
                let file = cli
                    .features
                    .as_deref()
                    .unwrap_or(navmem::data::RESNET18_FEATURES_FILE);
                if encode_images {
                    features_cmd::encode_dataset(s, dir, encoder, weights.as_deref(), file, json)
                } else {
                    features_cmd::dataset(dir, file, json)
                }
            }
            None if encode_images => {
                bail!("--encode-images encodes a dataset's images.hdf5: give the dataset with --dataset DIR")
            }
            None => features_cmd::run(
                s,
                encoder,
                weights.as_deref(),
                split,
                &scenes,
                cache.as_deref(),
                json,
            ),
        },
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
        Command::EvalRooms {
            runs,
            checkpoint,
            split,
            sample,
            seeds,
            plot,
            json,
        } => rooms_cmd::cmd_eval_rooms(
            s,
            &runs,
            checkpoint,
            split,
            sample,
            seeds,
            plot.as_deref(),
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
            dump,
            json,
        } => {
            if cli.relocalize != Relocalize::Sf || cli.target_node == TargetNode::Oracle {
                bail!("eval-memory measures S_f's relocalisation and S_o's target node against the simulator's truth; --relocalize oracle|random / --target-node oracle do not apply to it (they are for eval, demo and train memory)");
            }
            memory_cmd::run(
                s,
                split,
                episodes,
                navmem::memory::ShortcutRule {
                    threshold,
                    min_gap,
                    ..Default::default()
                },
                steps,
                seed,
                checkpoint.as_deref(),
                dump.as_deref(),
                json,
            )
        }
        Command::GenEpisodes { split, out, scheme } => {
            eval_cmd::cmd_gen_episodes(split, &out, dataset.as_deref(), scheme)
        }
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
    if let Some(g) = &cli.glove {
        if !g.is_file() {
            bail!("--glove {}: no such file", g.display());
        }
        s.target_words = Some(g.clone());
    }
    match (&cli.dataset, &cli.features) {
        (Some(d), f) => {
            s = s
                .with_dataset_features(
                    d,
                    f.as_deref().unwrap_or(navmem::data::RESNET18_FEATURES_FILE),
                )
                .with_context(|| format!("--dataset {}", d.display()))?;
        }
        (None, Some(f)) if !matches!(cli.command, Command::Export { .. }) => {
            bail!("--features {f}: the feature file of a dataset's scene folders; give the dataset with --dataset DIR (or write one with `navmem export --features {f}`)")
        }
        (None, _) => {}
    }
    if cli.dataset.is_some() && matches!(cli.command, Command::Export { .. }) {
        bail!("export writes the built-in rooms in SAVN's format; --dataset does not apply to it");
    }
    s.eval_batch = cli.batch;
    if let Some(n) = cli.train_rooms {
        s = s
            .with_train_rooms(n)
            .with_context(|| format!("--train-rooms {n}"))?;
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
    if !(0.0..1.0).contains(&cli.motion_noise) {
        bail!(
            "--motion-noise {}: expected a probability from 0 up to (not including) 1",
            cli.motion_noise
        );
    }
    s.motion_noise = cli.motion_noise;
    if let Some(scorer) = cli.pose_scorer {
        s.memory.pose_scorer = scorer;
    }
    if let Some(explorer) = cli.pose_explorer {
        s.memory.pose_explorer = explorer;
    }
    let rule = s.memory.pose_scorer.default_rule();
    let pose = |flag: &str, v: Option<f32>, default: f32| -> Result<f32> {
        match v {
            Some(v) if !v.is_finite() || v < 0.0 => {
                bail!("{flag} {v}: expected a score of 0 or more")
            }
            Some(v) => Ok(v),
            None => Ok(default),
        }
    };
    s.memory.pose = navmem::PoseRule {
        trust: pose("--pose-trust", cli.pose_trust, rule.trust)?,
        near: pose("--pose-near", cli.pose_near, rule.near)?,
        see: pose("--pose-see", cli.pose_see, rule.see)?,
        confirm: pose("--pose-confirm", cli.pose_confirm, rule.confirm)?,
        scout: pose("--pose-scout", cli.pose_scout, rule.scout)?,
    };
    s.memory.explore_from = match cli.explore_from {
        ExploreFrom::Start => ExplorationStart::EpisodeStart,
        ExploreFrom::Random => ExplorationStart::Random,
    };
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
