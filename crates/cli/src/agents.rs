//! Every agent the CLI can play, behind one enum so `eval`, `demo` and `birdview` build
//! them the same way.

use std::path::Path;
use std::sync::Arc;

use anyhow::{bail, Result};
use navmem_agent::{Agent, EpisodeContext, Observation, OracleAgent, RandomAgent};
use navmem_sim::{Action, SceneId};
use navmem_train::{ActionChoice, MemoryAgent, PlannerAgent, PolicyAgent, SceneBank};

use crate::train::{builtin_embeddings, load_policy, memory_agent, memory_stage, memory_tools};
use crate::AgentKind;

/// One of the CLI's agents.
#[derive(Clone)]
pub(crate) enum AnyAgent {
    Random(RandomAgent),
    Oracle(OracleAgent),
    Policy(Box<PolicyAgent>),
    Memory(Box<MemoryAgent>),
    Planner(Box<PlannerAgent>),
}

impl Agent for AnyAgent {
    fn name(&self) -> &str {
        match self {
            AnyAgent::Random(a) => a.name(),
            AnyAgent::Oracle(a) => a.name(),
            AnyAgent::Policy(a) => Agent::name(a.as_ref()),
            AnyAgent::Memory(a) => a.name(),
            AnyAgent::Planner(a) => a.name(),
        }
    }
    fn begin(&mut self, ctx: &EpisodeContext) {
        match self {
            AnyAgent::Random(a) => a.begin(ctx),
            AnyAgent::Oracle(a) => a.begin(ctx),
            AnyAgent::Policy(a) => Agent::begin(a.as_mut(), ctx),
            AnyAgent::Memory(a) => a.begin(ctx),
            AnyAgent::Planner(a) => a.begin(ctx),
        }
    }
    fn act(&mut self, obs: &Observation) -> Action {
        match self {
            AnyAgent::Random(a) => a.act(obs),
            AnyAgent::Oracle(a) => a.act(obs),
            AnyAgent::Policy(a) => Agent::act(a.as_mut(), obs),
            AnyAgent::Memory(a) => a.act(obs),
            AnyAgent::Planner(a) => a.act(obs),
        }
    }
}

impl AgentKind {
    /// Whether the agent reads cached features (learned networks).
    pub(crate) fn learned(self) -> bool {
        matches!(
            self,
            AgentKind::Baseline | AgentKind::Memory | AgentKind::Planner
        )
    }
}

/// The scenes' features for learned agents (from the cache, built if missing).
pub(crate) fn feature_bank(ids: &[SceneId], progress: bool) -> Result<SceneBank> {
    Ok(SceneBank::new(Arc::new(crate::features_cmd::env_scenes(
        ids, None, progress,
    )?)))
}

/// Build an agent. Learned agents need `bank` (the scenes they will play) and read
/// `checkpoint` (default: the shipped weights of their policy).
pub(crate) fn make_agent(
    kind: AgentKind,
    bank: Option<&SceneBank>,
    checkpoint: Option<&Path>,
    greedy: bool,
) -> Result<AnyAgent> {
    let choice = if greedy {
        ActionChoice::Greedy
    } else {
        ActionChoice::Sample
    };
    let need_bank = || -> Result<&SceneBank> {
        bank.ok_or_else(|| anyhow::anyhow!("the {} agent needs cached features", kind.name()))
    };
    let check_shape = |p: &navmem_train::Policy, bank: &SceneBank, name: &str| -> Result<()> {
        let shape = &bank.scenes[0].features.header.shape;
        if shape[..] != p.config.feature_shape[..] {
            bail!(
                "the {name} policy wants {:?} features, the cache has {shape:?}",
                p.config.feature_shape
            );
        }
        Ok(())
    };
    Ok(match kind {
        AgentKind::Random => AnyAgent::Random(RandomAgent::default()),
        AgentKind::Oracle => AnyAgent::Oracle(OracleAgent::default()),
        AgentKind::Baseline => {
            let bank = need_bank()?;
            let p = load_policy("baseline", checkpoint)?;
            check_shape(&p, bank, "baseline")?;
            if p.config.num_hints() > 0 {
                bail!("--agent baseline: this checkpoint has hint inputs (a memory policy: use --agent memory)");
            }
            AnyAgent::Policy(Box::new(PolicyAgent::new(
                "baseline",
                p,
                bank.clone(),
                Some(builtin_embeddings()),
                choice,
            )))
        }
        AgentKind::Memory => {
            let bank = need_bank()?;
            let p = load_policy(crate::train::memory_policy_name(), checkpoint)?;
            check_shape(&p, bank, "memory")?;
            if p.config.num_hints() == 0 {
                bail!("--agent memory: this checkpoint has no hint inputs (a baseline policy?)");
            }
            let ex = load_policy("explorer", None)?;
            AnyAgent::Memory(Box::new(memory_agent(
                p,
                ex,
                bank,
                Arc::new(memory_tools(&bank.scenes)?),
                choice,
            )))
        }
        AgentKind::Planner => {
            let bank = need_bank()?;
            let ex = load_policy("explorer", None)?;
            AnyAgent::Planner(Box::new(PlannerAgent::new(memory_stage(
                ex,
                bank,
                Arc::new(memory_tools(&bank.scenes)?),
            ))))
        }
    })
}
