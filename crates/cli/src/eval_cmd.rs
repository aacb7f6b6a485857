//! `navmem eval` (success and SPL of agents on an episode set) and `navmem gen-episodes`
//! (regenerate a shipped episode set).

use std::path::Path;

use anyhow::Result;

use navmem::task::Split;

use navmem::evaluate::{episodes_and_scenes, evaluate_agents, LearnedOpts};
use navmem::world;
use navmem::{AgentKind, Settings};

use crate::output::{print_json, privileged_line};

#[allow(clippy::too_many_arguments)]
pub(crate) fn cmd_eval(
    settings: &Settings,
    agent: AgentKind,
    split: Split,
    episodes: Option<&Path>,
    sample: Option<usize>,
    seeds: std::ops::Range<u64>,
    learned: LearnedOpts,
    alone: bool,
    json: bool,
) -> Result<()> {
    let (eps, scenes) =
        episodes_and_scenes(settings, split, episodes, sample, settings.dataset(), !json)?;
    let kinds = agent.with_companions(alone);
    let summaries = evaluate_agents(
        settings,
        &kinds,
        &scenes,
        &eps,
        seeds.clone(),
        &learned,
        !json,
    )?;
    let mode = if learned.greedy { ", greedy" } else { "" };
    if json {
        let v = navmem::evaluate::summary_json(&summaries, split, seeds.start)?;
        print_json(&v);
        return Ok(());
    }
    for summary in &summaries {
        if summary.is_privileged() {
            println!("{}", privileged_line(&summary.agent, &summary.privileged));
        }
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
            navmem::evaluate::table1(&summaries)
        );
    }
    Ok(())
}

pub(crate) fn cmd_gen_episodes(
    split: Split,
    out: &Path,
    dataset: Option<&Path>,
    scheme: navmem::task::SplitScheme,
) -> Result<()> {
    let set = match dataset {
        None => world::generate_episode_set(split, true)?,
        Some(root) => {
            let (set, missing) = world::dataset_episode_set(root, split, scheme, true)?;
            if let Some(note) = world::missing_scenes_note(root, split, &missing) {
                eprintln!("{note}");
            }
            set
        }
    };
    navmem::data::write_atomic(out, set.to_json().as_bytes())?;
    println!(
        "{} episodes of the {split} split -> {}",
        set.episodes.len(),
        out.display()
    );
    Ok(())
}
