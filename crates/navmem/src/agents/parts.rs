//! The pieces the agents are made of, loaded from the settings: checkpoints, target words,
//! the scenes' features, S_f / S_o and the memory stage.

use std::path::Path;
use std::sync::Arc;

use anyhow::{bail, Context, Result};
use navmem_data::embeddings::TargetEmbeddings;
use navmem_envs::SceneBank;
use navmem_rl::{ActionChoice, PolicyAgent};
use navmem_sim::SceneId;

use super::{action_choice, memory_or_diagnostic, AnyAgent};
use crate::Settings;

/// Refuse a policy `name` that wants `want` features on scenes whose features have
/// another shape, naming both (the source too: the cache's encoder or a dataset's file).
pub fn check_scene_shape(
    want: [usize; 3],
    scenes: &[navmem_envs::EnvScene],
    name: &str,
) -> Result<()> {
    let Some(first) = scenes.first() else {
        bail!("the {name} agent has no scenes to play (no episodes?)");
    };
    let shape = &first.features.header.shape;
    if shape[..] != want[..] {
        bail!(
            "the {name} policy wants {want:?} features; the scenes' features ({}) are {shape:?}",
            first.features.header.encoder
        );
    }
    Ok(())
}

/// The scenes' features for learned agents (from the cache, built if missing).
pub fn feature_bank(settings: &Settings, ids: &[SceneId], progress: bool) -> Result<SceneBank> {
    feature_bank_for(settings, ids, &[crate::AgentKind::PoseMemory], progress)
}

/// [`feature_bank`] for the agents `kinds`: the views carry the depth images and the
/// detector's scores only where the pose-aware agent is among them (and uses them).
pub fn feature_bank_for(
    settings: &Settings,
    ids: &[SceneId],
    kinds: &[crate::AgentKind],
    progress: bool,
) -> Result<SceneBank> {
    let mut scenes = crate::features::env_scenes(settings, ids, None, progress)?;
    let pose = kinds.contains(&crate::AgentKind::PoseMemory);
    if pose && uses_detector(settings) {
        scenes = crate::detector::with_detections(settings, scenes, progress)?;
    }
    if pose && uses_depth(settings) {
        scenes = crate::depth::with_depths(settings, scenes, progress)?;
    }
    Ok(SceneBank::new(Arc::new(scenes)))
}

/// Whether the agents' views carry the depth camera's images: the pose-aware agent
/// explores with the occupancy-map explorer on the built-in rooms.
pub fn uses_depth(settings: &Settings) -> bool {
    settings.memory.pose_explorer == crate::PoseExplorer::Map && settings.dataset().is_none()
}

/// Whether the agents' views carry the target detector's scores: the pose-aware agent
/// scores with the detector, its weights are there and the rooms are the built-in ones
/// (a dataset's images have no depth for it).
pub fn uses_detector(settings: &Settings) -> bool {
    settings.memory.pose_scorer == crate::PoseScorer::Detector
        && settings.detector_weights.exists()
        && settings.dataset().is_none()
}

/// The target words of every built-in category (GloVe 6B 50-d, shipped in the binary).
pub fn builtin_embeddings() -> TargetEmbeddings {
    let cats: Vec<String> = navmem_sim::generate::builtin_categories()
        .into_iter()
        .map(|c| c.to_string())
        .collect();
    TargetEmbeddings::builtin(&cats)
}

/// The navigation policies' target words: the settings' file ([`Settings::target_words`],
/// SAVN's `glove_map<D>d.hdf5`), else the built-in GloVe 50-d table.
pub fn target_words(settings: &Settings) -> Result<TargetEmbeddings> {
    let Some(path) = &settings.target_words else {
        return Ok(builtin_embeddings());
    };
    let words = read_words(path)?;
    if words.dim() == 0 {
        bail!("target words {}: no vectors", path.display());
    }
    // Every target the settings' rooms can give needs its word: name the ones the file
    // lacks up front. A dataset of some room types needs only their targets' words.
    let missing: Vec<&str> = room_types_of(settings)?
        .into_iter()
        .flat_map(|t| navmem_task::targets(t).iter().copied())
        .filter(|t| words.get(t).is_err())
        .collect();
    if !missing.is_empty() {
        bail!(
            "target words {}: no vector for the target(s) {}",
            path.display(),
            missing.join(", ")
        );
    }
    Ok(words)
}

/// The room types of the settings' world: those of the dataset's scene folders, else all.
fn room_types_of(settings: &Settings) -> Result<Vec<navmem_sim::RoomType>> {
    let Some(root) = settings.dataset() else {
        return Ok(navmem_sim::RoomType::ALL.to_vec());
    };
    let mut types: Vec<navmem_sim::RoomType> = navmem_data::list_scene_dirs(root)?
        .into_iter()
        .map(|(id, _)| id.room_type())
        .collect();
    types.sort();
    types.dedup();
    Ok(types)
}

#[cfg(feature = "hdf5")]
fn read_words(path: &Path) -> Result<TargetEmbeddings> {
    Ok(TargetEmbeddings::from_table(
        navmem_data::h5::read_named_vectors(path)?,
    ))
}

#[cfg(not(feature = "hdf5"))]
fn read_words(path: &Path) -> Result<TargetEmbeddings> {
    bail!(
        "target words {}: reading HDF5 needs navmem's hdf5 feature",
        path.display()
    )
}

/// The target words for `policy`, refusing words of another size than its target branch.
pub(crate) fn policy_words(
    settings: &Settings,
    policy: &navmem_rl::Policy,
    name: &str,
) -> Result<TargetEmbeddings> {
    let words = target_words(settings)?;
    let want = policy.config.embed_dim;
    if want != words.dim() {
        let from = settings.target_words.as_ref().map_or_else(
            || "the built-in GloVe table".to_string(),
            |p| p.display().to_string(),
        );
        bail!(
            "the {name} policy's target branch takes {want}-d words; {from} gives {}-d (--glove)",
            words.dim()
        );
    }
    Ok(words)
}

/// A trained policy from `checkpoint` (default: the settings' `<name>.safetensors`), as
/// an inference copy.
pub fn load_policy(
    settings: &Settings,
    name: &str,
    checkpoint: Option<&Path>,
) -> Result<navmem_rl::Policy> {
    let path = checkpoint.map_or_else(
        || settings.checkpoint(name),
        |c| settings.resolve_weights(c),
    );
    if !path.exists() {
        bail!(
            "no {name} checkpoint at {} (train one with `navmem train {name}` and pass --checkpoint OUT/best.safetensors)",
            path.display()
        );
    }
    let ck = navmem_rl::Checkpoint::load(&path)?;
    Ok(ck.inference_policy()?)
}

/// The policy `name` as an agent over the features of `ids` (from the cache, built if
/// missing), with those features.
pub fn policy_agent(
    settings: &Settings,
    name: &str,
    checkpoint: Option<&Path>,
    ids: &[SceneId],
    greedy: bool,
    progress: bool,
) -> Result<(PolicyAgent, SceneBank)> {
    let policy = load_policy(settings, name, checkpoint)?;
    let bank = feature_bank_for(settings, ids, &[], progress)?;
    check_scene_shape(policy.config.feature_shape, &bank.scenes, name)?;
    let emb = policy.config.has_target().then(builtin_embeddings);
    let choice = action_choice(greedy);
    Ok((PolicyAgent::new(name, policy, emb, choice), bank))
}

/// S_f, S_o (the settings' weights), the default graph rule and the settings' memory
/// options, checked against the features of `scenes` (S_f's input against the place
/// features).
pub fn memory_tools(
    settings: &Settings,
    scenes: &[navmem_envs::EnvScene],
    scorer: navmem_mapnav::TargetScorer,
) -> Result<navmem_mapnav::MemoryTools> {
    use navmem_nn::similarity::{ObjectNet, PlaceNet};
    let dev = navmem_nn::Device::flex();
    let (sf_path, so_path) = (settings.checkpoint("sf"), settings.checkpoint("so"));
    let m = &settings.memory;
    let tools = navmem_mapnav::MemoryTools {
        sf: navmem_mapnav::PlaceSimilarity::new(
            PlaceNet::load(&sf_path, &dev).with_context(|| format!("S_f {}", sf_path.display()))?,
        ),
        so: ObjectNet::load(&so_path, &dev)
            .with_context(|| format!("S_o {}", so_path.display()))?,
        scorer,
        rule: navmem_memory::ShortcutRule::default(),
        steps: navmem_agent::EXPLORATION_STEPS,
        reloc: m.relocalize,
        target: m.target_node,
        explore_from: m.explore_from,
        exploration: m.exploration,
    };
    tools
        .check_scenes(scenes)
        .with_context(|| format!("S_f {} / S_o {}", sf_path.display(), so_path.display()))?;
    Ok(tools)
}

/// The navigation stage's memory: the explorer, S_f, S_o, the target words.
pub fn memory_stage(
    explorer: navmem_rl::Policy,
    tools: Arc<navmem_mapnav::MemoryTools>,
) -> navmem_mapnav::MemoryStage {
    let ex = PolicyAgent::new("explorer", explorer, None, ActionChoice::Sample);
    navmem_mapnav::MemoryStage::new(ex, tools, builtin_embeddings())
}

/// The whole memory pipeline as an agent: explorer, graph, memory policy (its target
/// words: `words`, see [`target_words`]); its privileged diagnostic where a setting of
/// `tools` reads the simulator's truth.
pub fn memory_agent(
    policy: navmem_rl::Policy,
    explorer: navmem_rl::Policy,
    tools: Arc<navmem_mapnav::MemoryTools>,
    words: TargetEmbeddings,
    choice: ActionChoice,
) -> Result<AnyAgent> {
    let nav = PolicyAgent::new("memory", policy, Some(words), choice);
    memory_or_diagnostic(nav, memory_stage(explorer, tools))
}
