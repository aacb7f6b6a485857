//! Every agent the CLI can play, behind one enum so `eval`, `demo` and `birdview` build
//! them the same way.

use std::path::Path;
use std::sync::Arc;

use anyhow::{bail, Result};
use navmem_agent::{
    Action, AgentError, EpisodeContext, GroundTruth, Observation, OracleAgent, Player, Privileged,
    RandomAgent,
};
use navmem_sim::SceneId;
use navmem_train::{ActionChoice, MemoryAgent, PlannerAgent, PolicyAgent, SceneBank};

use crate::train::{builtin_embeddings, load_policy, memory_agent, memory_stage, memory_tools};
use crate::AgentKind;

/// One of the CLI's agents. The privileged ones (the oracle, and the memory agents with a
/// diagnostic that reads the simulator's truth) are wrapped in [`Privileged`].
#[derive(Clone)]
pub(crate) enum AnyAgent {
    Random(RandomAgent),
    Oracle(Privileged<OracleAgent>),
    Policy(Box<PolicyAgent>),
    Memory(Box<MemoryAgent>),
    MemoryDiagnostic(Box<Privileged<MemoryAgent>>),
    Planner(Box<PlannerAgent>),
    PlannerDiagnostic(Box<Privileged<PlannerAgent>>),
}

impl AnyAgent {
    fn player(&self) -> &dyn Player {
        match self {
            AnyAgent::Random(a) => a,
            AnyAgent::Oracle(a) => a,
            AnyAgent::Policy(a) => a.as_ref(),
            AnyAgent::Memory(a) => a.as_ref(),
            AnyAgent::MemoryDiagnostic(a) => a.as_ref(),
            AnyAgent::Planner(a) => a.as_ref(),
            AnyAgent::PlannerDiagnostic(a) => a.as_ref(),
        }
    }
    fn player_mut(&mut self) -> &mut dyn Player {
        match self {
            AnyAgent::Random(a) => a,
            AnyAgent::Oracle(a) => a,
            AnyAgent::Policy(a) => a.as_mut(),
            AnyAgent::Memory(a) => a.as_mut(),
            AnyAgent::MemoryDiagnostic(a) => a.as_mut(),
            AnyAgent::Planner(a) => a.as_mut(),
            AnyAgent::PlannerDiagnostic(a) => a.as_mut(),
        }
    }
    /// The memory agent, played plainly or as privileged.
    pub(crate) fn memory_agent(&self) -> Option<&MemoryAgent> {
        match self {
            AnyAgent::Memory(a) => Some(a),
            AnyAgent::MemoryDiagnostic(a) => Some(&a.0),
            _ => None,
        }
    }
}

/// The memory agent as it must be played with `tools`: privileged where a diagnostic
/// reads the simulator's truth.
pub(crate) fn memory_player(agent: MemoryAgent, tools: &navmem_train::MemoryTools) -> AnyAgent {
    if tools.privileged_settings().is_empty() {
        AnyAgent::Memory(Box::new(agent))
    } else {
        AnyAgent::MemoryDiagnostic(Box::new(Privileged(agent)))
    }
}

/// A dispatcher over agents of both kinds: each variant is played as it would be alone
/// (the plain agents ignore the truth).
impl Player for AnyAgent {
    fn name(&self) -> &str {
        self.player().name()
    }
    fn exploration_steps(&self) -> usize {
        self.player().exploration_steps()
    }
    fn begin_exploration(&mut self, seed: u64, t: &GroundTruth) -> Result<(), AgentError> {
        self.player_mut().begin_exploration(seed, t)
    }
    fn explore(&mut self, obs: &Observation, t: &GroundTruth) -> Action {
        self.player_mut().explore(obs, t)
    }
    fn begin(&mut self, ctx: &EpisodeContext, t: &GroundTruth) -> Result<(), AgentError> {
        self.player_mut().begin(ctx, t)
    }
    fn act(&mut self, obs: &Observation, t: &GroundTruth) -> Action {
        self.player_mut().act(obs, t)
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
        let Some(first) = bank.scenes.first() else {
            bail!("the {name} agent has no scenes to play (no episodes?)");
        };
        let shape = &first.features.header.shape;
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
        AgentKind::Oracle => AnyAgent::Oracle(Privileged(OracleAgent::default())),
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
            let tools = Arc::new(memory_tools(&bank.scenes)?);
            memory_player(memory_agent(p, ex, tools.clone(), choice), &tools)
        }
        AgentKind::Planner => {
            let bank = need_bank()?;
            let ex = load_policy("explorer", None)?;
            let tools = Arc::new(memory_tools(&bank.scenes)?);
            let privileged = !tools.privileged_settings().is_empty();
            let agent = PlannerAgent::new(memory_stage(ex, tools));
            if privileged {
                AnyAgent::PlannerDiagnostic(Box::new(Privileged(agent)))
            } else {
                AnyAgent::Planner(Box::new(agent))
            }
        }
    })
}
