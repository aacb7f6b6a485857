//! The navigation task with the paper's map memory: each episode starts with the
//! exploration stage in its room, the memory graph is built over the views the explorer
//! saw, and every observation carries the memory's hints (the views of the next node on
//! the route from each of the top-k relocalisation candidates, the memory policy's extra
//! input). The memory is built from observations only, as the memory agent of
//! `navmem eval` builds it; the hints of an episode equal that agent's step for step.

use std::sync::Arc;

use anyhow::{anyhow, Context, Result};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use navmem_agent::{run_exploration, View};
use navmem_mapnav::hint_nodes;
use navmem_mapnav::{EpisodeMemory, MemoryStage};
use navmem_rl::policy::hwc_to_chw;
use navmem_sim::Action;

use super::{copy_view, NavEnv, SplitRooms, StepOutcome};

/// [`NavEnv`] with the exploration stage and the map memory (see the module's text).
pub struct MemoryNavEnv {
    nav: NavEnv,
    stage: Box<MemoryStage>,
    hints: usize,
    view: View,
    hwc: Vec<f32>,
    rng: ChaCha8Rng,
}

impl MemoryNavEnv {
    /// An environment on `rooms` whose memory `stage` explores (the shipped explorer, S_f
    /// and S_o: [`crate::agents::memory_stage`]) and gives `hints` hints per view.
    pub fn new(rooms: Arc<SplitRooms>, stage: MemoryStage, hints: usize) -> Result<Self> {
        if hints == 0 {
            anyhow::bail!("a memory environment gives at least one hint per view");
        }
        let need = stage.tools().privileged_settings();
        if !need.is_empty() {
            anyhow::bail!(
                "{} read the simulator's truth: not for an environment's memory",
                need.join(", ")
            );
        }
        Ok(MemoryNavEnv {
            nav: NavEnv::new(rooms),
            stage: Box::new(stage),
            hints,
            view: View::default(),
            hwc: Vec::new(),
            rng: ChaCha8Rng::seed_from_u64(0),
        })
    }

    /// The memory environment of the settings' shipped explorer, S_f and S_o.
    pub fn shipped(rooms: Arc<SplitRooms>, hints: usize) -> Result<Self> {
        let s = rooms.settings.clone();
        let explorer = crate::agents::load_policy(&s, "explorer", None)?;
        let tools = crate::agents::memory_tools(&s, &[], navmem_mapnav::TargetScorer::So)?;
        Self::new(
            rooms,
            crate::agents::memory_stage(explorer, Arc::new(tools)),
            hints,
        )
    }

    /// The navigation task underneath (episode, steps, SPL).
    pub fn nav(&self) -> &NavEnv {
        &self.nav
    }

    /// Mutable access to the task (its step limit).
    pub fn nav_mut(&mut self) -> &mut NavEnv {
        &mut self.nav
    }

    /// Hints per view.
    pub fn num_hints(&self) -> usize {
        self.hints
    }

    /// Play the split's shipped episode `i` with its exploration seeded as `navmem eval
    /// --seed seed` seeds it (`navmem_eval::episode_seed(seed, i)`).
    pub fn reset_episode(&mut self, i: usize, seed: u64) -> Result<()> {
        self.nav.reset_episode(i)?;
        self.explore(navmem_eval::episode_seed(seed, i))
    }

    /// Play a drawn episode (see [`NavEnv::reset_seeded`]), its exploration seeded from
    /// the same stream.
    pub fn reset_seeded(&mut self, seed: Option<u64>) -> Result<()> {
        if let Some(s) = seed {
            self.rng = ChaCha8Rng::seed_from_u64(s ^ 0x6d65_6d6f_7279);
        }
        self.nav.reset_seeded(seed)?;
        let s = self.rng.random();
        self.explore(s)
    }

    /// The exploration stage of the episode just reset, then its memory.
    fn explore(&mut self, seed: u64) -> Result<()> {
        let (room, start) = self.nav.position()?;
        let rooms = self.nav.rooms().clone();
        let es = rooms.features(room)?;
        let tools = self.stage.tools();
        tools
            .check_scenes(std::slice::from_ref(es))
            .map_err(|e| anyhow!("{e}"))?;
        let from = tools.explore_from.state(&es.scene, start, seed);
        let steps = tools.steps;
        let (_, exp) = run_exploration(self.stage.as_mut(), &es.scene, es, from, steps, seed)
            .map_err(|e| anyhow!("exploring {}: {e}", es.scene.name))?;
        let target = self.nav.episode()?.target.clone();
        self.stage
            .build(&target, seed, &exp)
            .map_err(|e| anyhow!("the memory of {}: {e}", es.scene.name))?;
        Ok(())
    }

    /// This episode's memory (after a reset).
    pub fn memory(&self) -> Option<&EpisodeMemory> {
        self.stage.memory()
    }

    /// The memory stage (its tools, for queries beyond the hints).
    pub fn stage(&self) -> &MemoryStage {
        &self.stage
    }

    /// The view as [`NavEnv::observe`] writes it, and the hints into `hints`
    /// (`num_hints` x C x H x W, the hint nodes' views as the exploration saw them);
    /// returns the hint nodes.
    pub fn observe(
        &mut self,
        features: Option<&mut [f32]>,
        rgb: Option<&mut [u8]>,
        depth: Option<&mut [f32]>,
        hints: Option<&mut [f32]>,
    ) -> Result<Vec<usize>> {
        self.nav.observe(features, rgb, depth)?;
        let (room, state) = self.nav.position()?;
        let rooms = self.nav.rooms().clone();
        let es = rooms.features(room)?;
        let at = navmem_agent::Viewpoint {
            room: &es.scene.name,
            state,
        };
        navmem_agent::Sensor::observe(es, at, &mut self.view);
        let mem = self
            .stage
            .memory()
            .context("no memory: reset the environment first")?;
        let hs = mem
            .hints(self.stage.tools(), &self.view, self.hints)
            .map_err(|e| anyhow!("{e}"))?;
        let nodes = hint_nodes(&hs, self.hints);
        if let Some(out) = hints {
            let [c, h, w] = rooms.feature_shape();
            self.hwc.clear();
            for &n in &nodes {
                hwc_to_chw(mem.node_features(n), c, h * w, &mut self.hwc);
            }
            copy_view(out, &self.hwc, "hints")?;
        }
        Ok(nodes)
    }

    /// Take `action` (see [`NavEnv::step`]).
    pub fn step(&mut self, action: Action) -> Result<StepOutcome> {
        self.nav.step(action)
    }
}
