//! `navmem eval-memory`: ground-truth diagnostics of the map memory on test episodes
//! (shortcut precision, target-node accuracy, relocalisation, hint quality), with the
//! shipped explorer, S_f and S_o.

use std::path::Path;

use anyhow::Result;
use serde_json::json;

use navmem::memory::ShortcutRule;
use navmem::memory::{check_episode, MemoryCheck, MemoryDiagnostics};
use navmem::task::Split;

use navmem::agents::{builtin_embeddings, load_policy, memory_tools};
use navmem::Settings;

/// Ground-truth checks of the memory on `eps` (explore, build, check), in parallel: every
/// episode's checks, node details included ([`MemoryDiagnostics::of`] aggregates them).
pub fn diagnose(
    settings: &Settings,
    eps: &[navmem::task::Episode],
    rule: &ShortcutRule,
    steps: usize,
    seed: u64,
    explorer_ck: Option<&Path>,
    progress: bool,
) -> Result<Vec<MemoryCheck>> {
    let ids = navmem::evaluate::episode_scene_ids(eps)?;
    // The pose-aware agent's explorer and scorer: the views carry their depth and
    // detections where it uses them.
    let bank = navmem::agents::feature_bank(settings, &ids, progress)?;
    let explorer = load_policy(settings, "explorer", explorer_ck)?;
    navmem::agents::check_scene_shape(explorer.config.feature_shape, &bank.scenes, "explorer")?;
    let explorer = navmem::train::PolicyAgent::new(
        "explorer",
        explorer,
        None,
        navmem::train::ActionChoice::Sample,
    );
    let mut tools = memory_tools(
        settings,
        &bank.scenes,
        navmem::agents::pose_scorer(settings)?,
    )?;
    if tools.exploration == navmem::settings::ExplorationPolicy::Learned
        && navmem::agents::uses_depth(settings)
    {
        tools.exploration = navmem::settings::ExplorationPolicy::Map;
    }
    let emb = builtin_embeddings();
    let bar = navmem::world::progress_bar(eps.len() as u64, "explore + build + check", progress);
    let checks: Vec<MemoryCheck> = navmem::evaluate::par_map_cloned(&explorer, eps, |ex, ep| {
        let word = emb.get(&ep.target).map_err(|e| anyhow::anyhow!("{e}"))?;
        let c = check_episode(
            ep,
            &bank,
            ex,
            &tools.sf,
            &tools.so,
            &tools.scorer,
            word,
            rule,
            steps,
            seed,
            tools.explore_from,
            tools.exploration,
            &settings.memory.pose,
        )
        .map_err(anyhow::Error::msg)?;
        bar.inc(1);
        Ok(c)
    })
    .into_iter()
    .collect::<Result<_>>()?;
    bar.finish_and_clear();
    Ok(checks)
}

/// Who explores in the diagnostics: the pose-aware agent's explorer (the occupancy-map
/// explorer where the views carry depth) unless `--exploration frontier` asks for the
/// privileged planner.
fn explorer_of(settings: &Settings) -> navmem::settings::ExplorationPolicy {
    use navmem::settings::ExplorationPolicy;
    match settings.memory.exploration {
        ExplorationPolicy::Learned if navmem::agents::uses_depth(settings) => {
            ExplorationPolicy::Map
        }
        e => e,
    }
}

/// The diagnostics as markdown table rows.
pub fn table(d: &MemoryDiagnostics) -> String {
    let mut s = String::from("| measure | value |\n|---|---|\n");
    for (k, v) in rows(d) {
        s.push_str(&format!("| {k} | {v} |\n"));
    }
    s
}

#[allow(clippy::too_many_arguments)]
pub fn run(
    settings: &Settings,
    split: Split,
    episodes: usize,
    rule: ShortcutRule,
    steps: usize,
    seed: u64,
    explorer_ck: Option<&Path>,
    dump: Option<&Path>,
    json_out: bool,
) -> Result<()> {
    let (eps, _) = navmem::evaluate::episodes_and_scenes(
        settings,
        split,
        None,
        Some(episodes.max(1)),
        settings.dataset(),
        !json_out,
    )?;
    let checks = diagnose(settings, &eps, &rule, steps, seed, explorer_ck, !json_out)?;
    if let Some(path) = dump {
        let mut text = String::new();
        for c in &checks {
            text.push_str(&serde_json::to_string(c)?);
            text.push('\n');
        }
        navmem::data::write_atomic(path, text.as_bytes())?;
    }
    let d = MemoryDiagnostics::of(&checks);
    if json_out {
        println!(
            "{}",
            serde_json::to_string_pretty(
                &json!({"split": split.name(), "steps": steps, "seed": seed, "rule": rule, "exploration": explorer_of(settings), "diagnostics": d})
            )?
        );
        return Ok(());
    }
    println!(
        "memory diagnostics on {} {split} episodes: {} explores {steps} steps, S_f shortcuts (threshold {}, min gap {}, {}), target node by {}\n",
        d.episodes,
        explorer_of(settings).describe(),
        rule.threshold,
        rule.min_gap,
        rule.per_node.map_or("any number per node".to_string(), |k| format!("at most {k} per node")),
        match settings.memory.pose_scorer {
            navmem::PoseScorer::Detector => "the detector",
            navmem::PoseScorer::So => "S_o",
        }
    );
    print!("{}", table(&d));
    Ok(())
}

fn rows(d: &MemoryDiagnostics) -> Vec<(&'static str, String)> {
    vec![
        ("nodes per graph", format!("{:.0}", d.mean_nodes)),
        ("shortcuts per graph", format!("{:.1}", d.mean_shortcuts)),
        (
            "shortcut precision (true distance < 2)",
            format!("{:.1}%", d.shortcut_precision),
        ),
        (
            "target seen during exploration",
            format!("{:.1}%", d.target_seen_in_exploration),
        ),
        (
            "target node (the scorer's best) sees the target",
            format!("{:.1}%", d.target_node_accuracy),
        ),
        (
            "relocalisation top-1 within 1 / 2 steps",
            format!(
                "{:.1}% / {:.1}%",
                d.reloc_top1_within1, d.reloc_top1_within2
            ),
        ),
        (
            "relocalisation any of top-3 within 1 / 2 steps",
            format!(
                "{:.1}% / {:.1}%",
                d.reloc_top3_within1, d.reloc_top3_within2
            ),
        ),
        (
            "some explored state within 1 / 2 steps of the start (ceiling)",
            format!(
                "{:.1}% / {:.1}%",
                d.reloc_possible_within1, d.reloc_possible_within2
            ),
        ),
        (
            "top-1 hint's next node truly closer to the target than the start",
            format!("{:.1}%", d.hint_closer),
        ),
        (
            "the same for a random node's next node (control)",
            format!("{:.1}%", d.random_hint_closer),
        ),
        (
            "pose map: grid frame of the start heading right",
            format!("{:.1}%", d.pose_frame_correct),
        ),
        (
            "pose-aware agent trusts the memory / its goal node sees the target (of those)",
            format!("{:.1}% / {:.1}%", d.pose_trusted, d.pose_goal_precision),
        ),
    ]
}
