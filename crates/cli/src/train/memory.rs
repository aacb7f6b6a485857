//! `navmem train memory`: the memory-guided policy, fine-tuned with the hints of a pool
//! of explorer graphs per training room and validated with the whole pipeline.

use super::*;

/// The memory policy's architecture: the baseline plus 3 hint maps through one shared
/// 1x1 conv (each hint keeps its own rows of the fusion conv, so their order counts).
pub fn memory_policy_config() -> PolicyConfig {
    PolicyConfig {
        hints: Some(navmem::train::HintConfig {
            count: 3,
            shared: true,
        }),
        ..Default::default()
    }
}

pub(super) fn train_memory(
    settings: &Settings,
    a: PolicyTrainArgs,
    val_episodes: usize,
    per_scene: usize,
    explorer_ck: Option<&Path>,
    init_from: Option<&Path>,
) -> Result<()> {
    use navmem::memory::{MemoryEnv, MemoryPool};
    check_init_from(init_from)?;
    if a.mode == TrainerMode::A3c {
        bail!("--mode a3c is implemented for `train baseline` only");
    }
    // The baseline's budget, learning rate and episodes (a fair comparison).
    let base = A2cConfig {
        total_frames: 1_200_000,
        lr: 1e-3,
        checkpoint_every_frames: 100_000,
        policy: memory_policy_config(),
        ..Default::default()
    };
    let cfg = build_config(&a, base)?;
    let k = cfg.policy.num_hints();
    if k == 0 {
        bail!(
            "the memory policy needs hint maps: set policy.hints = {{ count = 3, shared = true }}"
        );
    }
    if per_scene == 0 {
        bail!("--pool must be at least 1 exploration per room");
    }
    let (
        out,
        NavData {
            emb,
            train,
            val_eps,
            val_bank,
        },
        cfg,
    ) = nav_run(settings, &a, "memory", val_episodes, cfg)?;
    let tools = Arc::new(navmem::agents::memory_tools(
        settings,
        &train,
        navmem::memory::TargetScorer::So,
    )?);
    let explorer = navmem::agents::load_policy(settings, "explorer", explorer_ck)?;
    navmem::agents::check_scene_shape(explorer.config.feature_shape, &train, "explorer")?;
    let ex_agent =
        navmem::train::PolicyAgent::new("explorer", explorer.clone(), None, ActionChoice::Sample);
    let t0 = std::time::Instant::now();
    let bar =
        navmem::world::Progress::new(train.len() as u64, "exploring the training rooms", !a.json);
    let tick = || bar.inc();
    // S_o scores the target nodes with the built-in words it was trained on (the
    // policy's words may be another table: --glove).
    let pool = Arc::new(MemoryPool::build(
        &train,
        &ex_agent,
        &tools,
        &navmem::agents::builtin_embeddings(),
        per_scene,
        cfg.seed,
        Some(&tick),
    )?);
    bar.finish();
    eprintln!(
        "graph pool: {per_scene} explorations x {} training rooms in {:.0} s",
        train.len(),
        t0.elapsed().as_secs_f64()
    );
    let (b, e2) = (cfg.num_envs, emb.clone());
    let (p2, t2) = (pool.clone(), tools.clone());
    let make_env = |seed| -> Result<MemoryEnv> {
        let nav = FeatureEnv::new(train.clone(), e2, b, seed)?;
        Ok(MemoryEnv::new(nav, p2, t2, k, seed)?)
    };
    let hints = cfg.policy.hints.expect("checked above");
    let mut tr = match init_from {
        Some(p) if !a.resume => {
            let policy = warm_start_policy(p, &out)?
                .with_hint_branch(hints)
                .map_err(|e| anyhow::anyhow!("--init-from {}: {e}", p.display()))?;
            A2cTrainer::warm_start(cfg.clone(), make_env(cfg.seed)?, policy)?
        }
        _ => trainer(cfg, &out, a.resume, make_env)?,
    };
    let opts = RunOptions {
        out: out.clone(),
        label: "memory".into(),
        log_every_updates: 10,
        score_name: "val success %".into(),
        train_figure: "success",
        progress: !a.json,
        curve: Some(plot_curve),
    };
    let mut validate = |p: &navmem::train::Policy| -> Result<Validation, TrainError> {
        let agent = navmem::agents::memory_agent(
            p.clone(),
            explorer.clone(),
            tools.clone(),
            emb.clone(),
            ActionChoice::Sample,
        )
        .map_err(|e| TrainError::Config(format!("{e:#}")))?;
        let opts = navmem::evaluate::EvalOptions {
            seed: 0,
            explore_from: tools.explore_from,
            ..Default::default()
        };
        let outs = navmem::evaluate::evaluate_player(
            &val_bank.nav_scenes(),
            &val_eps,
            &agent,
            &val_bank,
            &opts,
            &|| {},
        )
        .map_err(TrainError::Data)?;
        let outs: Vec<_> = outs.into_iter().map(|(o, _)| o).collect();
        let m = navmem::evaluate::Metrics::of(&outs);
        Ok(Validation {
            score: m.success,
            figures: serde_json::to_value(m).expect("json"),
        })
    };
    let summary = run::run(&mut tr, &opts, &mut validate)?;
    finish(&out, &summary, a.json)
}
