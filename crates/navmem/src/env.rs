//! Step-by-step environments for drivers outside the library (the Python package's
//! Gymnasium environments, other RL frameworks): the navigation task of `navmem eval`
//! and the exploration stage of the paper, one action at a time, observed as a robot
//! observes (the view as features, RGB and/or depth, the target word, whether the last
//! action succeeded). The simulator's state stays inside; it is reported only in the
//! per-step [`StepOutcome`] figures the task defines (reward, end, success, SPL).
//!
//! Rooms are loaded lazily: a split's room is built, rendered or encoded only when an
//! episode is played in it, so an RGB-only environment never builds the feature cache.
//!
//! ```
//! use navmem::env::{NavEnv, Observe, SplitRooms};
//! use navmem::{Settings, Split};
//! use navmem_sim::Action;
//!
//! let rooms = SplitRooms::new(Settings::new()?, Split::Test, Observe::RGB, (64, 64))?;
//! let mut env = NavEnv::new(std::sync::Arc::new(rooms));
//! env.reset_episode(753)?;
//! let mut rgb = vec![0u8; 64 * 64 * 3];
//! env.observe(None, Some(&mut rgb), None)?;
//! let step = env.step(Action::Done)?;
//! assert!(step.terminated && !step.success);
//! # Ok::<(), anyhow::Error>(())
//! ```

use std::collections::HashMap;
use std::str::FromStr;
use std::sync::{Arc, Mutex, OnceLock};

use anyhow::{anyhow, bail, Context, Result};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use navmem_data::embeddings::TargetEmbeddings;
use navmem_envs::EnvScene;
use navmem_nn::ImageEncoder;
use navmem_sim::{
    Action, Camera, Frame, NavScene, Outputs, RenderScene, Renderer, RoomType, SceneId, StateId,
    DEFAULT_FOV,
};
use navmem_task::{Episode, EpisodeDraw, ExplorationReward, NavigationReward, Split, SplitScheme};

use crate::features::{load_encoder, scene_features, EncoderKind};
use crate::world::World;
use crate::Settings;

mod memory;
mod rooms;
pub use memory::MemoryNavEnv;
pub use rooms::{Observe, SplitRooms};

/// What one action did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepOutcome {
    /// The task's reward (navigation: SAVN's; exploration: the paper's Eq. 1).
    pub reward: f32,
    /// The episode ended by the agent's Done (navigation only).
    pub terminated: bool,
    /// The episode hit its step limit.
    pub truncated: bool,
    /// Whether the action succeeded (AI2-THOR's lastActionSuccess).
    pub last_action_success: bool,
    /// Navigation: a Done with the target in view.
    pub success: bool,
}

/// Views of the current state into caller-given buffers (features C x H x W, RGB
/// H x W x 3, depth H x W): the shared part of both environments.
struct Viewer {
    renderer: Option<Renderer>,
    frame: Frame,
    row: Vec<f32>,
}

impl Viewer {
    fn new() -> Self {
        Viewer {
            renderer: None,
            frame: Frame::default(),
            row: Vec::new(),
        }
    }

    fn observe(
        &mut self,
        rooms: &SplitRooms,
        room: usize,
        state: StateId,
        features: Option<&mut [f32]>,
        rgb: Option<&mut [u8]>,
        depth: Option<&mut [f32]>,
    ) -> Result<()> {
        if let Some(out) = features {
            let sc = rooms.features(room)?;
            self.row.clear();
            sc.features_chw(state, &mut self.row);
            copy_view(out, &self.row, "feature")?;
        }
        if rgb.is_none() && depth.is_none() {
            return Ok(());
        }
        let (w, h) = rooms.image_size;
        let r = self.renderer.get_or_insert_with(|| Renderer::new(w, h));
        let key = rooms.nav(room).graph.key(state);
        let what = Outputs {
            rgb: rgb.is_some(),
            depth: depth.is_some(),
            instance: false,
        };
        r.render_into(
            rooms.render_scene(room),
            &Camera::at_state(key, DEFAULT_FOV),
            what,
            &mut self.frame,
        );
        if let Some(out) = rgb {
            copy_view(out, &self.frame.rgb, "RGB")?;
        }
        if let Some(out) = depth {
            copy_view(out, &self.frame.depth, "depth")?;
        }
        Ok(())
    }
}

/// `src` into the caller's buffer `out`, which must be its size.
fn copy_view<T: Copy>(out: &mut [T], src: &[T], what: &str) -> Result<()> {
    if out.len() != src.len() {
        bail!(
            "{what} buffer of {} values, the view has {}",
            out.len(),
            src.len()
        );
    }
    out.copy_from_slice(src);
    Ok(())
}

/// The episode being played.
struct Running {
    room: usize,
    episode: Episode,
    state: StateId,
    steps: usize,
    limit: usize,
    last_ok: bool,
    ended: bool,
    success: bool,
}

/// The navigation task of `navmem eval`, one action at a time: SAVN's rules (any Done
/// ends the episode, success = the target in view at the Done, the room type's step
/// limit ends it as a failure) and reward (+5 for a successful Done, -0.01 otherwise).
pub struct NavEnv {
    rooms: Arc<SplitRooms>,
    viewer: Viewer,
    rng: ChaCha8Rng,
    running: Option<Running>,
    reward: NavigationReward,
    /// A step limit for every episode instead of the room type's (100; 200 in living rooms).
    pub max_steps: Option<usize>,
}

impl NavEnv {
    /// An environment on `rooms`; no episode runs until a reset.
    pub fn new(rooms: Arc<SplitRooms>) -> Self {
        NavEnv {
            rooms,
            viewer: Viewer::new(),
            rng: ChaCha8Rng::seed_from_u64(0),
            running: None,
            reward: NavigationReward::default(),
            max_steps: None,
        }
    }

    /// The rooms it plays in.
    pub fn rooms(&self) -> &Arc<SplitRooms> {
        &self.rooms
    }

    /// Play the split's shipped episode `i` (as `navmem eval` plays it).
    pub fn reset_episode(&mut self, i: usize) -> Result<()> {
        let n = self.rooms.episodes.len();
        let ep = self.rooms.episodes.get(i).cloned().with_context(|| {
            format!(
                "episode {i}: the {} split has {n} shipped episodes in these rooms",
                self.rooms.split
            )
        })?;
        let room = self.rooms.index[&ep.scene];
        let start = self.rooms.nav(room).state_id(&ep.start).with_context(|| {
            format!(
                "episode {i}: start {} is not a state of {}",
                ep.start, ep.scene
            )
        })?;
        self.start(room, ep, start)
    }

    /// Play a new episode drawn by the shipped sets' rules (a room type, a room of it, a
    /// target visible somewhere, a horizon-0 start that does not see it): from a fresh
    /// stream seeded by `seed`, or, with `None`, the next draw of the current stream.
    pub fn reset_seeded(&mut self, seed: Option<u64>) -> Result<()> {
        if let Some(s) = seed {
            self.rng = ChaCha8Rng::seed_from_u64(s);
        }
        for _ in 0..1000 {
            let room = self.rooms.draw_room(&mut self.rng);
            let nav = self.rooms.nav(room);
            let draw = self.rooms.rooms[room]
                .draw
                .get_or_init(|| EpisodeDraw::new(nav));
            let Some(ep) = draw.as_ref().and_then(|d| d.draw(nav, &mut self.rng)) else {
                continue;
            };
            let start = nav
                .state_id(&ep.start)
                .expect("drawn from the scene's states");
            return self.start(room, ep, start);
        }
        bail!("no room of the {} split gives an episode", self.rooms.split)
    }

    fn start(&mut self, room: usize, episode: Episode, state: StateId) -> Result<()> {
        self.rooms.prepare(room)?;
        let limit = self
            .max_steps
            .unwrap_or_else(|| navmem_task::eval_step_limit(episode.room_type));
        self.running = Some(Running {
            room,
            episode,
            state,
            steps: 0,
            limit,
            last_ok: true,
            ended: false,
            success: false,
        });
        Ok(())
    }

    fn running(&self) -> Result<&Running> {
        self.running
            .as_ref()
            .context("no episode is running: reset the environment first")
    }

    /// The episode being played.
    pub fn episode(&self) -> Result<&Episode> {
        Ok(&self.running()?.episode)
    }

    /// Index of the episode's target in [`SplitRooms::categories`].
    pub fn target_index(&self) -> Result<usize> {
        let t = &self.running()?.episode.target;
        self.rooms
            .categories
            .iter()
            .position(|c| c == t)
            .with_context(|| format!("target {t} is not a category of the split"))
    }

    /// Actions taken so far (P of SPL once the episode ended).
    pub fn steps(&self) -> usize {
        self.running.as_ref().map_or(0, |r| r.steps)
    }

    /// The episode's SPL term, S * L / max(L, P) (0 until it succeeds).
    pub fn spl(&self) -> f64 {
        match &self.running {
            Some(r) if r.success => {
                let l = r.episode.optimal_length as f64;
                l / l.max(r.steps as f64)
            }
            _ => 0.0,
        }
    }

    /// The room index and the agent's state (for the memory environment's exploration,
    /// which runs in the same room from the episode's start).
    fn position(&self) -> Result<(usize, StateId)> {
        let r = self.running()?;
        Ok((r.room, r.state))
    }

    /// Whether the last action succeeded (true at the start).
    pub fn last_action_success(&self) -> bool {
        self.running.as_ref().is_none_or(|r| r.last_ok)
    }

    /// Write the current view into the buffers given (each of the size the rooms'
    /// [`Observe`] makes: features C x H x W, RGB H x W x 3 bytes, depth H x W).
    pub fn observe(
        &mut self,
        features: Option<&mut [f32]>,
        rgb: Option<&mut [u8]>,
        depth: Option<&mut [f32]>,
    ) -> Result<()> {
        let (room, state) = {
            let r = self.running()?;
            (r.room, r.state)
        };
        self.viewer
            .observe(&self.rooms, room, state, features, rgb, depth)
    }

    /// Take `action`; an error once the episode has ended (reset first).
    pub fn step(&mut self, action: Action) -> Result<StepOutcome> {
        let rooms = self.rooms.clone();
        let reward = self.reward;
        let r = self
            .running
            .as_mut()
            .context("no episode is running: reset the environment first")?;
        if r.ended {
            bail!("the episode has ended: reset the environment");
        }
        let nav = rooms.nav(r.room);
        let out = reward.evaluate(nav, r.state, action, &r.episode.target);
        let st = nav.graph.step(r.state, action);
        r.state = st.state;
        r.steps += 1;
        r.last_ok = st.success;
        let truncated = !out.done && r.steps >= r.limit;
        r.ended = out.done || truncated;
        r.success = out.success;
        Ok(StepOutcome {
            reward: out.reward,
            terminated: out.done,
            truncated,
            last_action_success: st.success,
            success: out.success,
        })
    }
}

/// The exploration stage (paper Sec. 3.3.1) one action at a time: no target, the reward
/// of Eq. 1 (+10 / N_obj for each object seen for the first time, else -0.01), 200 steps.
pub struct ExploreEnv {
    rooms: Arc<SplitRooms>,
    viewer: Viewer,
    rng: ChaCha8Rng,
    running: Option<(usize, StateId, usize, ExplorationReward, bool)>,
    /// Steps of a run (200, the paper's).
    pub steps_per_run: usize,
}

impl ExploreEnv {
    /// An environment on `rooms`; no run until a reset.
    pub fn new(rooms: Arc<SplitRooms>) -> Self {
        ExploreEnv {
            rooms,
            viewer: Viewer::new(),
            rng: ChaCha8Rng::seed_from_u64(0),
            running: None,
            steps_per_run: navmem_agent::EXPLORATION_STEPS,
        }
    }

    /// A run from the start of the split's shipped episode `i` (the protocol: the agent
    /// explores from where it is placed).
    pub fn reset_episode(&mut self, i: usize) -> Result<()> {
        let ep = self.rooms.episodes.get(i).with_context(|| {
            format!(
                "episode {i}: the {} split has {} shipped episodes",
                self.rooms.split,
                self.rooms.episodes.len()
            )
        })?;
        let room = self.rooms.index[&ep.scene];
        let start = self
            .rooms
            .nav(room)
            .state_id(&ep.start)
            .context("episode start")?;
        self.start(room, start)
    }

    /// A run from a random horizon-0 state of a drawn room (a fresh stream seeded by
    /// `seed`, or the current stream's next draw).
    pub fn reset_seeded(&mut self, seed: Option<u64>) -> Result<()> {
        if let Some(s) = seed {
            self.rng = ChaCha8Rng::seed_from_u64(s);
        }
        let room = self.rooms.draw_room(&mut self.rng);
        let nav = self.rooms.nav(room);
        let starts: Vec<StateId> = (0..nav.graph.len() as StateId)
            .filter(|&s| nav.graph.key(s).horizon == 0)
            .collect();
        let start = starts[self.rng.random_range(0..starts.len())];
        self.start(room, start)
    }

    fn start(&mut self, room: usize, state: StateId) -> Result<()> {
        self.rooms.prepare(room)?;
        let nav = self.rooms.nav(room);
        let mut reward = ExplorationReward::new(nav);
        reward.observe(nav, state);
        self.running = Some((room, state, 0, reward, true));
        Ok(())
    }

    /// The room being explored.
    pub fn scene(&self) -> Option<String> {
        self.running
            .as_ref()
            .map(|r| self.rooms.rooms[r.0].id.name())
    }

    /// Fraction of the room's objects seen so far in this run.
    pub fn objects_found(&self) -> f32 {
        self.running.as_ref().map_or(0.0, |r| r.3.fraction_found())
    }

    /// Write the current view (see [`NavEnv::observe`]).
    pub fn observe(
        &mut self,
        features: Option<&mut [f32]>,
        rgb: Option<&mut [u8]>,
        depth: Option<&mut [f32]>,
    ) -> Result<()> {
        let (room, state) = self
            .running
            .as_ref()
            .map(|r| (r.0, r.1))
            .context("no run: reset the environment first")?;
        self.viewer
            .observe(&self.rooms, room, state, features, rgb, depth)
    }

    /// Take `action` (Done is a no-op turn of the run); an error once the run has ended.
    pub fn step(&mut self, action: Action) -> Result<StepOutcome> {
        let rooms = self.rooms.clone();
        let limit = self.steps_per_run;
        let (room, state, steps, reward, ok) = self
            .running
            .as_mut()
            .context("no run: reset the environment first")?;
        if *steps >= limit {
            bail!("the run has ended: reset the environment");
        }
        let nav = rooms.nav(*room);
        let st = nav.graph.step(*state, action);
        *state = st.state;
        *steps += 1;
        *ok = st.success;
        let r = reward.observe(nav, st.state);
        Ok(StepOutcome {
            reward: r,
            terminated: false,
            truncated: *steps >= limit,
            last_action_success: st.success,
            success: false,
        })
    }
}

/// StepOutcome every environment of `envs` with its action in parallel (rayon), each writing
/// its next view into its own chunk of the batch buffers: the vector environment's one
/// call per step. Environments whose episode ended at the previous step (`ended`) are
/// reset instead (Gymnasium's next-step autoreset; their `out` is `None`): the resets run
/// first, one by one, because they may build a room (rayon work of its own).
pub fn step_batch(
    envs: &mut [NavEnv],
    actions: &[Action],
    ended: &[bool],
    out: &mut [Option<StepOutcome>],
    features: Option<&mut [f32]>,
    rgb: Option<&mut [u8]>,
    depth: Option<&mut [f32]>,
) -> Result<()> {
    use rayon::prelude::*;
    let n = envs.len();
    if actions.len() != n || ended.len() != n || out.len() != n {
        bail!("{n} environments, {} actions", actions.len());
    }
    for (env, &end) in envs.iter_mut().zip(ended) {
        if end {
            env.reset_seeded(None)?;
        }
    }
    let mut fs = split_opt(features, n);
    let mut rs = split_opt(rgb, n);
    let mut ds = split_opt(depth, n);
    envs.par_iter_mut()
        .zip(actions.par_iter())
        .zip(ended.par_iter())
        .zip(out.par_iter_mut())
        .zip(
            fs.par_iter_mut()
                .zip(rs.par_iter_mut())
                .zip(ds.par_iter_mut()),
        )
        .try_for_each(|((((env, &a), &end), o), ((f, r), d))| -> Result<()> {
            *o = if end { None } else { Some(env.step(a)?) };
            env.observe(f.as_deref_mut(), r.as_deref_mut(), d.as_deref_mut())
        })
}

/// Reset every environment (environment i with the stream seeded by `seed + i`, or each
/// stream's next draw) and write the views into the batch buffers.
pub fn reset_batch(
    envs: &mut [NavEnv],
    seed: Option<u64>,
    features: Option<&mut [f32]>,
    rgb: Option<&mut [u8]>,
    depth: Option<&mut [f32]>,
) -> Result<()> {
    for (i, env) in envs.iter_mut().enumerate() {
        env.reset_seeded(seed.map(|s| s.wrapping_add(i as u64)))?;
    }
    observe_batch(envs, features, rgb, depth)
}

/// Every environment's current view into its chunk of the batch buffers, in parallel.
pub fn observe_batch(
    envs: &mut [NavEnv],
    features: Option<&mut [f32]>,
    rgb: Option<&mut [u8]>,
    depth: Option<&mut [f32]>,
) -> Result<()> {
    use rayon::prelude::*;
    let n = envs.len();
    let fs = split_opt(features, n);
    let rs = split_opt(rgb, n);
    let ds = split_opt(depth, n);
    envs.par_iter_mut()
        .zip(
            fs.into_par_iter()
                .zip(rs.into_par_iter())
                .zip(ds.into_par_iter()),
        )
        .try_for_each(|(e, ((f, r), d))| e.observe(f, r, d))
}

/// `buf` cut into `n` equal chunks (all `None` without a buffer).
fn split_opt<T>(buf: Option<&mut [T]>, n: usize) -> Vec<Option<&mut [T]>> {
    match buf {
        Some(b) if n > 0 && !b.is_empty() => b.chunks_mut(b.len() / n).map(Some).collect(),
        _ => (0..n).map(|_| None).collect(),
    }
}
