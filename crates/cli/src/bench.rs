//! `navmem bench sim`: rendering frames/s on one core, graph steps/s, scene build times;
//! `navmem bench memory`: the memory graph's cost against its size; `navmem bench
//! dataset`: loading a dataset split as the trainers do; `navmem bench acting`: one
//! policy forward against the number of rows and the weights' packing.

use std::time::Instant;

use anyhow::Result;
use serde_json::json;

use navmem::world::render::Outputs;
use navmem::world::{
    generate, Action, Camera, NavScene, RenderScene, Renderer, SceneId, VisibilityConfig,
    DEFAULT_FOV,
};

pub fn sim(json_out: bool) -> Result<()> {
    // One scene of each type from the test split.
    let ids: Vec<SceneId> = [26, 226, 326, 426]
        .iter()
        .map(|&n| SceneId::new(n).expect("valid"))
        .collect();
    let t = Instant::now();
    let layouts: Vec<_> = ids.iter().map(|&id| generate(id)).collect();
    let gen_ms = t.elapsed().as_secs_f64() * 1e3 / ids.len() as f64;
    let vis = VisibilityConfig::default();
    // Scene build (state graph + visibility of every state) uses every core via rayon.
    let t = Instant::now();
    let scenes: Vec<NavScene> = layouts
        .iter()
        .map(|l| NavScene::from_layout(l, &vis))
        .collect();
    let build_ms = t.elapsed().as_secs_f64() * 1e3 / ids.len() as f64;
    let states: usize = scenes.iter().map(|s| s.graph.len()).sum();

    let mut results = Vec::new();
    for (w, h) in [(128usize, 128usize), (300, 300)] {
        for (label, what) in [("rgb+depth+instance", Outputs::ALL), ("rgb", Outputs::RGB)] {
            let mut frames = 0usize;
            let t = Instant::now();
            for (layout, scene) in layouts.iter().zip(&scenes) {
                let rs = RenderScene::new(layout);
                let mut r = Renderer::new(w, h);
                let mut f = navmem::world::Frame::default();
                // Every 3rd state, all headings and horizons.
                for key in scene.graph.keys().iter().step_by(3) {
                    r.render_into(&rs, &Camera::at_state(*key, DEFAULT_FOV), what, &mut f);
                    frames += 1;
                }
            }
            let fps = frames as f64 / t.elapsed().as_secs_f64();
            results.push(json!({"size": format!("{w}x{h}"), "outputs": label, "frames": frames, "frames_per_s_one_core": fps}));
        }
    }
    // Stepping on the precomputed graph.
    let scene = &scenes[0];
    let n_steps = 20_000_000usize;
    let t = Instant::now();
    let mut s = 0u32;
    let mut x = 0x2545_f491_4f6c_dd1du64;
    let mut ok = 0usize;
    for _ in 0..n_steps {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        let st = scene.graph.step(s, Action::MOVES[(x % 5) as usize]);
        ok += st.success as usize;
        s = st.state;
    }
    let steps_per_s = n_steps as f64 / t.elapsed().as_secs_f64();
    std::hint::black_box(ok);
    let report = json!({
        "render": results,
        "graph_steps_per_s": steps_per_s,
        "scene_generate_ms": gen_ms,
        "scene_build_ms_all_cores": build_ms,
        "threads": rayon::current_num_threads(),
        "states_in_bench_scenes": states,
    });
    if json_out {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        let names: Vec<String> = ids.iter().map(|id| id.name()).collect();
        println!(
            "navmem bench sim (single-threaded rendering; scenes {})",
            names.join(", ")
        );
        for r in &results {
            println!(
                "  render {:>7} {:<20} {:>9.0} frames/s on one core",
                r["size"].as_str().unwrap_or(""),
                r["outputs"].as_str().unwrap_or(""),
                r["frames_per_s_one_core"].as_f64().unwrap_or(0.0)
            );
        }
        println!("  graph steps          {:>12.0} steps/s", steps_per_s);
        println!("  scene generation     {:>9.1} ms per scene", gen_ms);
        println!(
            "  scene build          {:>9.1} ms per scene (state graph + visibility, {} threads)",
            build_ms,
            rayon::current_num_threads()
        );
    }
    Ok(())
}

/// `navmem bench memory`: per-episode and per-step cost of the memory graph against its
/// size, with a small MLP-like head standing in for S_f's pair head (embeddings of 128
/// values). Graph building scores every pair min_gap apart; the per-step cost is one
/// batched relocalisation (top-3) plus three next-hop look-ups.
pub fn memory(json_out: bool) -> Result<()> {
    use navmem::memory::{hints, MemoryGraph, ShortcutRule, Similarity};
    use rand::{Rng, SeedableRng};

    /// A pair head of the size S_f's will have: |a - b| and a * b through one layer.
    struct Head {
        w: Vec<f32>,
    }
    impl Similarity for Head {
        fn score(&self, a: &[f32], b: &[f32]) -> f32 {
            let d = a.len();
            let mut s = 0.0;
            for i in 0..d {
                s += self.w[i] * (a[i] - b[i]).abs() + self.w[d + i] * a[i] * b[i];
            }
            1.0 / (1.0 + (-s).exp())
        }
    }
    let dim = 128;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    let head = Head {
        w: (0..2 * dim).map(|_| rng.random_range(-0.1..0.1)).collect(),
    };
    let mut rows = Vec::new();
    for n in [200usize, 1000, 5000, 20000] {
        // A random walk in embedding space, so nearby nodes look alike.
        let mut cur: Vec<f32> = (0..dim).map(|_| rng.random_range(-1.0..1.0)).collect();
        let emb: Vec<Vec<f32>> = (0..n)
            .map(|_| {
                for v in cur.iter_mut() {
                    *v += rng.random_range(-0.05..0.05);
                }
                cur.clone()
            })
            .collect();
        let rule = ShortcutRule {
            threshold: 0.6,
            ..Default::default()
        };
        let t = Instant::now();
        let build = if n <= 5000 {
            let g = MemoryGraph::build(emb.clone(), &head, &rule);
            Some((t.elapsed().as_secs_f64() * 1e3, g))
        } else {
            None
        };
        // Larger graphs: temporal edges only for the per-step figures (building 20,000
        // nodes would score 2e8 pairs).
        let (build_ms, g) = match build {
            Some((ms, g)) => (Some(ms), g),
            None => (
                None,
                MemoryGraph::build(
                    emb.clone(),
                    &head,
                    &ShortcutRule {
                        threshold: 2.0,
                        ..rule
                    },
                ),
            ),
        };
        let t = Instant::now();
        let routes = g.routes_to(n / 2);
        let dijkstra_ms = t.elapsed().as_secs_f64() * 1e3;
        let steps = (2_000_000 / n).clamp(20, 2000);
        let t = Instant::now();
        let mut acc = 0usize;
        for s in 0..steps {
            acc += hints(&g, &routes, &head, &emb[(s * 7919) % n], 3)[0].next;
        }
        std::hint::black_box(acc);
        let step_us = t.elapsed().as_secs_f64() * 1e6 / steps as f64;
        rows.push(json!({"nodes": n, "build_ms": build_ms, "shortcuts": g.shortcut_count(), "reverse_dijkstra_ms": dijkstra_ms, "step_us": step_us}));
    }
    if json_out {
        println!(
            "{}",
            serde_json::to_string_pretty(&json!({"embedding_dim": dim, "rows": rows}))?
        );
    } else {
        println!("navmem bench memory (embedding {dim}, pair head ~4*{dim} flops, one thread)");
        println!(
            "{:>7} {:>12} {:>10} {:>14} {:>12}",
            "nodes", "build ms", "shortcuts", "dijkstra ms", "per step us"
        );
        for r in &rows {
            println!(
                "{:>7} {:>12} {:>10} {:>14.3} {:>12.1}",
                r["nodes"].as_u64().unwrap_or(0),
                r["build_ms"]
                    .as_f64()
                    .map_or("-".to_string(), |v| format!("{v:.1}")),
                r["shortcuts"].as_u64().unwrap_or(0),
                r["reverse_dijkstra_ms"].as_f64().unwrap_or(0.0),
                r["step_us"].as_f64().unwrap_or(0.0)
            );
        }
        if rows.iter().any(|r| r["build_ms"].is_null()) {
            println!(
                "(-: not built with shortcuts; a graph of 20,000 nodes would score 2e8 pairs, so \
                 its per-step figures are of the temporal edges alone, 0 shortcuts)"
            );
        }
    }
    Ok(())
}

/// `navmem --dataset DIR bench dataset --split S`: every scene of the split the dataset
/// holds loaded as the trainers load it (graph, objects, the feature file read and kept
/// as f16), all held at once: seconds per scene, bytes held, the file bytes read and the
/// process's peak resident memory.
pub fn dataset(
    settings: &navmem::Settings,
    split: navmem::task::Split,
    json_out: bool,
) -> Result<()> {
    let Some(root) = settings.dataset() else {
        anyhow::bail!("bench dataset loads a dataset's scenes: give it with --dataset DIR");
    };
    let navmem::FeatureOrigin::Dataset { file, .. } = &settings.features else {
        unreachable!("a dataset has a feature file");
    };
    let ids = navmem::world::split_scenes(settings, split)?;
    let bar = navmem::world::progress_bar(ids.len() as u64, "loading", !json_out);
    let (mut held, mut rows) = (Vec::new(), Vec::new());
    let t_all = Instant::now();
    for id in ids {
        bar.set_message(id.name());
        let t = Instant::now();
        let mut one = navmem::features::env_scenes(settings, &[id], None, false)?;
        let secs = t.elapsed().as_secs_f64();
        let es = one.pop().expect("one scene asked, one loaded");
        let dir = navmem::data::find_scene_dir(root, id)?;
        let file_bytes = std::fs::metadata(dir.join(file))
            .map(|m| m.len())
            .unwrap_or(0);
        rows.push(json!({
            "scene": id.name(), "states": es.scene.graph.len(), "seconds": secs,
            "file_bytes": file_bytes,
            "held_feature_bytes": es.features.len() * es.features.bytes_per_state(),
        }));
        held.push(es);
        bar.inc(1);
    }
    bar.finish_and_clear();
    let total_s = t_all.elapsed().as_secs_f64();
    let sum = |k: &str| rows.iter().map(|r| r[k].as_u64().unwrap_or(0)).sum::<u64>();
    let secs: Vec<f64> = rows
        .iter()
        .map(|r| r["seconds"].as_f64().unwrap_or(0.0))
        .collect();
    let max_s = secs.iter().copied().fold(0.0, f64::max);
    let peak = peak_resident_bytes();
    let shape = held.first().map(|e| e.features.header.shape.clone());
    let v = json!({
        "dataset": root.display().to_string(), "file": file, "split": split.name(),
        "scenes": rows.len(), "states": sum("states"), "feature_shape": shape,
        "seconds_total": total_s, "seconds_per_scene_mean": total_s / rows.len().max(1) as f64,
        "seconds_per_scene_max": max_s, "file_bytes": sum("file_bytes"),
        "held_feature_bytes": sum("held_feature_bytes"), "peak_resident_bytes": peak,
        "per_scene": rows,
    });
    if json_out {
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        let gb = |b: f64| b / 1e9;
        println!(
            "{} {split} scenes, {} states, features {:?}: loaded in {total_s:.1} s ({:.2} s per scene, at most {max_s:.2} s; {:.2} GB/s of the feature files)",
            v["scenes"], v["states"], shape.unwrap_or_default(),
            v["seconds_per_scene_mean"].as_f64().unwrap_or(0.0),
            gb(sum("file_bytes") as f64) / total_s.max(1e-9),
        );
        println!(
            "held as f16: {:.2} GB (the files' f32: {:.2} GB); peak resident memory {}",
            gb(sum("held_feature_bytes") as f64),
            gb(sum("file_bytes") as f64),
            peak.map_or("unknown".to_string(), |p| format!("{:.2} GB", gb(p as f64)))
        );
    }
    drop(held);
    Ok(())
}

/// The process's peak resident memory (Linux: VmHWM of /proc/self/status).
pub(crate) fn peak_resident_bytes() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024)
}

/// `navmem bench eval`: each of `agents` (the baseline, the memory agents) played on the
/// same episodes per episode (in parallel over the cores, batch-1 forwards) and in
/// lock-step batches of each width: seconds, frames per second (navigation actions plus
/// the exploration's steps), whether the figures equal the per-episode ones and, for the
/// memory agents in lock-step, the thread-seconds of each phase.
pub fn eval(
    settings: &navmem::Settings,
    split: navmem::task::Split,
    sample: Option<usize>,
    agents: &[navmem::AgentKind],
    widths: &[usize],
    json_out: bool,
) -> Result<()> {
    use navmem::agents::{Phase, PhaseTimes};
    use navmem::AgentKind;
    if let Some(k) = agents.iter().find(|k| {
        !matches!(
            k,
            AgentKind::Baseline | AgentKind::Control | AgentKind::Memory | AgentKind::PoseMemory
        )
    }) {
        anyhow::bail!(
            "bench eval --agents {}: choose among baseline, control, memory, pose-memory (the agents with a lock-step path)",
            k.name()
        );
    }
    let progress = !json_out;
    let t = Instant::now();
    let (eps, scenes) = navmem::evaluate::episodes_and_scenes(
        settings,
        split,
        None,
        sample,
        settings.dataset(),
        progress,
    )?;
    let bank = navmem::agents::feature_bank(
        settings,
        &navmem::evaluate::episode_scene_ids(&eps)?,
        progress,
    )?;
    let setup_s = t.elapsed().as_secs_f64();
    let threads = rayon::current_num_threads();
    let mut per_agent = Vec::new();
    for &kind in agents {
        let agent = navmem::make_agent(settings, kind, Some(&bank), None, false)?;
        let explore_steps = agent.exploration_steps() as u64;
        let mut rows = Vec::new();
        let mut reference: Option<Vec<navmem::evaluate::EpisodeOutcome>> = None;
        for &w in std::iter::once(&1).chain(widths.iter().filter(|&&w| w > 1)) {
            let s = navmem::Settings {
                eval_batch: w,
                ..settings.clone()
            };
            let times = std::sync::Arc::new(PhaseTimes::default());
            let t = Instant::now();
            let outs = navmem::evaluate::play_seed_timed(
                &s,
                &agent,
                &bank,
                &scenes,
                &eps,
                0,
                Some(&times),
                &|| {},
            )?;
            let secs = t.elapsed().as_secs_f64();
            let nav: u64 = outs.iter().map(|o| o.path_length as u64).sum();
            let frames = nav + explore_steps * outs.len() as u64;
            let differ = reference
                .as_ref()
                .map_or(0, |r| r.iter().zip(&outs).filter(|(a, b)| a != b).count());
            let m = navmem::evaluate::Metrics::of(&outs);
            let mut row = json!({
                "batch": w, "seconds": secs, "frames": frames, "navigation_frames": nav,
                "frames_per_s": frames as f64 / secs,
                "success": m.success, "spl": m.spl, "episodes_differing_from_batch_1": differ,
            });
            let phased: f64 = Phase::ALL.iter().map(|&p| times.seconds(p)).sum();
            if phased > 0.0 {
                let mut ph = serde_json::Map::new();
                for p in Phase::ALL {
                    ph.insert(p.name().into(), json!(times.seconds(p)));
                }
                ph.insert(
                    "rest".into(),
                    json!((secs * threads as f64 - phased).max(0.0)),
                );
                row["phase_thread_seconds"] = serde_json::Value::Object(ph);
            }
            rows.push(row);
            if reference.is_none() {
                reference = Some(outs);
            }
        }
        let base = rows[0]["seconds"].as_f64().unwrap_or(1.0);
        for r in &mut rows {
            r["speedup"] = json!(base / r["seconds"].as_f64().unwrap_or(base));
        }
        per_agent
            .push(json!({"agent": kind.name(), "exploration_steps": explore_steps, "runs": rows}));
    }
    let v = json!({
        "split": split.name(), "episodes": eps.len(), "threads": threads,
        "setup_seconds": setup_s, "agents": per_agent,
    });
    if json_out {
        println!("{}", serde_json::to_string_pretty(&v)?);
        return Ok(());
    }
    println!(
        "{} {split} episodes (seed 0, {threads} threads; scenes and features loaded in {setup_s:.1} s):",
        eps.len(),
    );
    let f = |r: &serde_json::Value, k: &str| r[k].as_f64().unwrap_or(0.0);
    for a in &per_agent {
        println!(
            "{} (frames: navigation actions + {} exploration steps per episode):",
            a["agent"].as_str().unwrap_or("?"),
            a["exploration_steps"]
        );
        for r in a["runs"].as_array().into_iter().flatten() {
            let phases = r["phase_thread_seconds"]
                .as_object()
                .map_or(String::new(), |ph| {
                    let parts: Vec<String> = ph
                        .iter()
                        .map(|(k, v)| format!("{k} {:.1}", v.as_f64().unwrap_or(0.0)))
                        .collect();
                    format!("; thread-s: {}", parts.join(", "))
                });
            println!(
                "  batch {:>4}: {:6.2} s, {:7.0} frames/s, {:.2}x; Success {:.1} SPL {:.2}; {} episodes differ from batch 1{phases}",
                r["batch"], f(r, "seconds"), f(r, "frames_per_s"), f(r, "speedup"),
                f(r, "success"), f(r, "spl"), r["episodes_differing_from_batch_1"]
            );
        }
    }
    Ok(())
}

/// `navmem bench acting`: the time of one acting forward (no autodiff, evaluation mode) of
/// the default policy (32x7x7 features) and of SAVN's (512x7x7), against the number of
/// rows (episodes acting together), with the LSTM weights as the trainers' rollouts and
/// the agents use them: plain f32 (gemm on the row-major weights), the packed f32 copy of
/// a rollout (2 to 32 rows) and the frozen f16 copy (1 row); with the largest difference
/// of each packed variant's logits from the plain ones.
pub fn acting(json_out: bool) -> Result<()> {
    use navmem::train::policy::{tensor2, PolicyInput};
    use navmem::train::{Policy, PolicyConfig, NUM_ACTIONS};
    use rand::{Rng, SeedableRng};

    let dev = navmem::train::Device::flex();
    let mut rows_out = Vec::new();
    for (net, cfg) in [
        ("default", PolicyConfig::default()),
        ("savn", PolicyConfig::savn()),
    ] {
        let plain = Policy::init(&cfg, 1, &dev);
        let f16 = plain.clone().with_f16_acting();
        let few = plain.clone().with_few_row_acting(None);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        for rows in [1usize, 4, 16, 32, 64, 128] {
            let p = cfg.positions();
            let feats: Vec<f32> = (0..rows * p * cfg.channels())
                .map(|_| rng.random::<f32>())
                .collect();
            let target: Vec<f32> = (0..rows * cfg.embed_dim).map(|_| rng.random()).collect();
            let input = || PolicyInput {
                features: tensor2(feats.clone(), [rows * p, cfg.channels()], &dev),
                hints: vec![],
                target: cfg
                    .has_target()
                    .then(|| tensor2(target.clone(), [rows, cfg.embed_dim], &dev)),
                prev_action: tensor2(vec![0.0; rows * NUM_ACTIONS], [rows, NUM_ACTIONS], &dev),
                keep: None,
                masks: None,
            };
            let zeros = || tensor2(vec![0.0; rows * cfg.hidden], [rows, cfg.hidden], &dev);
            let logits = |pol: &Policy| -> Vec<f32> {
                let out = pol.forward(input(), zeros(), zeros());
                out.logits
                    .into_data()
                    .try_to_vec::<f32>()
                    .unwrap_or_default()
            };
            // Repeat for at least 0.3 s (after one warm-up forward).
            let time_once = |pol: &Policy| -> f64 {
                let _ = logits(pol);
                let t = Instant::now();
                let mut n = 0u32;
                while n < 3 || t.elapsed().as_secs_f64() < 0.3 {
                    std::hint::black_box(logits(pol));
                    n += 1;
                }
                t.elapsed().as_secs_f64() * 1e3 / n as f64
            };
            let reference = logits(&plain);
            let mut variants = vec![("f32", &plain)];
            if rows == 1 {
                variants.push(("f16 (frozen)", &f16));
            }
            if navmem::train::packed::is_few_rows(rows) {
                variants.push(("f32 packed (rollout)", &few));
            }
            // Each variant timed twice, the variants alternating (A B A B), and the
            // faster of its two kept: the machine's speed drifts within a run (the first
            // configurations measured were the slowest when every variant was timed once).
            let mut ms = vec![f64::INFINITY; variants.len()];
            for _ in 0..2 {
                for (m, (_, pol)) in ms.iter_mut().zip(&variants) {
                    *m = m.min(time_once(pol));
                }
            }
            for ((weights, pol), ms) in variants.into_iter().zip(ms) {
                let diff = logits(pol)
                    .iter()
                    .zip(&reference)
                    .map(|(a, b)| (a - b).abs())
                    .fold(0f32, f32::max);
                rows_out.push(json!({
                    "net": net, "rows": rows, "weights": weights, "ms": ms,
                    "frames_per_s": rows as f64 * 1e3 / ms, "max_logit_diff": diff,
                }));
            }
        }
    }
    let report = json!({"threads": rayon::current_num_threads(), "forwards": rows_out});
    if json_out {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        println!(
            "navmem bench acting (one policy forward, no autodiff; {} threads)",
            rayon::current_num_threads()
        );
        for r in &rows_out {
            println!(
                "  {:<8} {:>4} rows  {:<21} {:>8.3} ms  {:>8.0} frames/s  max logit diff {:.1e}",
                r["net"].as_str().unwrap_or(""),
                r["rows"].as_u64().unwrap_or(0),
                r["weights"].as_str().unwrap_or(""),
                r["ms"].as_f64().unwrap_or(0.0),
                r["frames_per_s"].as_f64().unwrap_or(0.0),
                r["max_logit_diff"].as_f64().unwrap_or(0.0)
            );
        }
    }
    Ok(())
}

/// `navmem bench lstm`: forward and backward (autodiff, f32) of SAVN's LSTM (input 3136,
/// hidden 512) over the batched trainer's 20 x 16 unroll and SAVN's A3C worker's 30 x 1:
/// the input product `x @ W_ih` with both gradients (for scale), the recurrence as burn
/// tensor operations (`navmem::train::lstm::steps`) and as one operation
/// (`navmem::train::lstm::unroll`, what the trainers run), with the largest differences of
/// the two recurrences' hidden states and gradients.
pub fn lstm(json_out: bool) -> Result<()> {
    use burn::tensor::{Device, Tensor, TensorData};
    use navmem::train::lstm;
    use rand::{Rng, SeedableRng};

    let dev = Device::flex().autodiff();
    let (hd, k) = (512usize, 3136usize);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
    let mut host = |shape: [usize; 2], s: f32| -> TensorData {
        let v: Vec<f32> = (0..shape[0] * shape[1])
            .map(|_| rng.random_range(-s..s))
            .collect();
        TensorData::new(v, shape)
    };
    let leaf = |d: &TensorData| Tensor::<2>::from_data(d.clone(), &dev).require_grad();
    let (w_ih, w_hh) = (host([k, 4 * hd], 0.02), host([hd, 4 * hd], 0.04));
    let vec = |t: Tensor<2>| t.into_data().try_to_vec::<f32>().unwrap_or_default();
    let max_diff = |a: &[f32], b: &[f32]| {
        a.iter()
            .zip(b)
            .map(|(x, y)| (x - y).abs())
            .fold(0f32, f32::max)
    };
    let mut rows_out = Vec::new();
    for (unroll, t_len, b) in [("a2c 20 x 16", 20usize, 16usize), ("a3c 30 x 1", 30, 1)] {
        let n = t_len * b;
        let (xin, xp, r_xp, r_h) = (
            host([n, k], 1.0),
            host([n, 4 * hd], 2.0),
            host([n, 4 * hd], 1.0),
            host([n, hd], 1.0),
        );
        let zeros = || Tensor::<2>::zeros([b, hd], &dev);
        // One forward and backward: (forward ms, backward ms, hidden states, gradients).
        let run = |variant: &str| -> (f64, f64, Vec<f32>, Vec<Vec<f32>>) {
            let t0 = Instant::now();
            if variant == "input product" {
                let (x, w) = (leaf(&xin), leaf(&w_ih));
                let y = x.clone().matmul(w.clone());
                let loss = (y * Tensor::from_data(r_xp.clone(), &dev)).sum();
                let t1 = Instant::now();
                let g = loss.backward();
                let t2 = Instant::now();
                let grads = [x.grad(&g), w.grad(&g)].map(|g| g.map(vec).unwrap_or_default());
                return (ms(t1 - t0), ms(t2 - t1), Vec::new(), grads.to_vec());
            }
            let (x, w) = (leaf(&xp), leaf(&w_hh));
            let hs = if variant == "recurrence, tensor ops" {
                let x3 = x.clone().reshape([t_len, b, 4 * hd]);
                let w = w.clone();
                lstm::steps(x3, None, zeros(), zeros(), move |h| h.matmul(w.clone())).0
            } else {
                let keep = Tensor::<2>::ones([n, 1], &dev);
                lstm::unroll(x.clone(), w.clone(), zeros(), zeros(), keep).0
            };
            let loss = (hs.clone() * Tensor::from_data(r_h.clone(), &dev)).sum();
            let t1 = Instant::now();
            let g = loss.backward();
            let t2 = Instant::now();
            let grads = [x.grad(&g), w.grad(&g)].map(|g| g.map(vec).unwrap_or_default());
            (ms(t1 - t0), ms(t2 - t1), vec(hs), grads.to_vec())
        };
        let variants = [
            "input product",
            "recurrence, tensor ops",
            "recurrence, one op",
        ];
        // One warm-up each, then three rounds with the variants alternating; each keeps
        // its fastest forward and backward (the machine's speed drifts within a run).
        let mut best = [(f64::INFINITY, f64::INFINITY); 3];
        let mut last = Vec::new();
        for round in 0..4 {
            last.clear();
            for (i, v) in variants.iter().enumerate() {
                let (f, bw, hs, g) = run(v);
                if round > 0 {
                    best[i] = (best[i].0.min(f), best[i].1.min(bw));
                }
                last.push((hs, g));
            }
        }
        let (ops, one) = (&last[1], &last[2]);
        let hs_diff = max_diff(&ops.0, &one.0);
        let grad_diff = max_diff(&ops.1[0], &one.1[0]).max(max_diff(&ops.1[1], &one.1[1]));
        for (v, (f, bw)) in variants.iter().zip(best) {
            rows_out.push(json!({
                "unroll": unroll, "t": t_len, "batch": b, "part": v,
                "forward_ms": f, "backward_ms": bw, "total_ms": f + bw,
            }));
        }
        rows_out.push(json!({
            "unroll": unroll, "t": t_len, "batch": b, "part": "difference",
            "max_hidden_diff": hs_diff, "max_grad_diff": grad_diff,
        }));
    }
    let report = json!({"threads": rayon::current_num_threads(), "rows": rows_out});
    if json_out {
        println!("{}", serde_json::to_string_pretty(&report)?);
        return Ok(());
    }
    println!(
        "navmem bench lstm (SAVN's LSTM, 3136 -> 512, forward + backward, f32; {} threads)",
        rayon::current_num_threads()
    );
    for r in &rows_out {
        let unroll = r["unroll"].as_str().unwrap_or("");
        if r["part"] == "difference" {
            println!(
                "  {unroll:<12} tensor ops vs one op: hidden states differ by {:.1e}, gradients by {:.1e}",
                r["max_hidden_diff"].as_f64().unwrap_or(0.0),
                r["max_grad_diff"].as_f64().unwrap_or(0.0)
            );
        } else {
            println!(
                "  {unroll:<12} {:<23} forward {:>7.1} ms  backward {:>7.1} ms  total {:>7.1} ms",
                r["part"].as_str().unwrap_or(""),
                r["forward_ms"].as_f64().unwrap_or(0.0),
                r["backward_ms"].as_f64().unwrap_or(0.0),
                r["total_ms"].as_f64().unwrap_or(0.0)
            );
        }
    }
    Ok(())
}

fn ms(d: std::time::Duration) -> f64 {
    d.as_secs_f64() * 1e3
}
