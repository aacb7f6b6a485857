//! The agents that bound Table 1: uniformly random actions, and the oracle's shortest path
//! on the true map (privileged).

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::{Action, Agent, AgentError, EpisodeContext, GroundTruth, Observation, PrivilegedAgent};

/// Uniformly random actions, Done included (the usual lower bound).
#[derive(Debug, Clone)]
pub struct RandomAgent {
    rng: ChaCha8Rng,
}

impl Default for RandomAgent {
    fn default() -> Self {
        RandomAgent {
            rng: ChaCha8Rng::seed_from_u64(0),
        }
    }
}

impl Agent for RandomAgent {
    fn name(&self) -> &str {
        "random"
    }
    fn begin(&mut self, ctx: &EpisodeContext) -> Result<(), AgentError> {
        self.rng = ChaCha8Rng::seed_from_u64(ctx.seed);
        Ok(())
    }
    fn act(&mut self, _obs: &Observation) -> Action {
        Action::ALL[self.rng.random_range(0..Action::COUNT)]
    }
}

/// Follows a shortest path to the nearest state that sees the target, then says Done
/// (privileged: it reads the true state graph).
#[derive(Debug, Clone, Default)]
pub struct OracleAgent {
    dist: Vec<u32>,
}

impl PrivilegedAgent for OracleAgent {
    fn name(&self) -> &str {
        "oracle"
    }
    fn begin(&mut self, ctx: &EpisodeContext, truth: &GroundTruth) -> Result<(), AgentError> {
        self.dist = truth.scene().distances_to_category(ctx.target);
        Ok(())
    }
    fn act(&mut self, _obs: &Observation, truth: &GroundTruth) -> Action {
        let d = self.dist[truth.state() as usize];
        if d == 0 || d == u32::MAX {
            return Action::Done;
        }
        truth
            .scene()
            .graph
            .successors(truth.state())
            .find(|&(_, t)| self.dist[t as usize] + 1 == d)
            .map_or(Action::Done, |(a, _)| a)
    }
}
