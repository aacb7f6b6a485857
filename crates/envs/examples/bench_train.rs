//! Throughput of the batched A2C trainer on the exact SAVN network (512x7x7 features,
//! 300-d embedding, T x B unroll) and batch-1 acting latency, on synthetic features.
//!
//!   cargo run --release -p navmem-envs --example bench_train -- [threads=2] [updates=10] [T=20] [B=16] [a3c=0]
//!
//! With a3c = 1: the asynchronous trainer with B workers, one batch-1 episode each, T-step
//! unrolls (SAVN's per-worker mode; the torch script's `--mode a3c` uses T = 30).
//!
//! Compare with ../shared/bench/savn_torch_bench.py (tools/bench_vs_torch.sh runs both).

use std::sync::Arc;
use std::time::Instant;

use burn::tensor::{Device, Tensor};
use navmem_data::embeddings::TargetEmbeddings;
use navmem_data::features::SceneFeatures;
use navmem_envs::{EnvScene, FeatureEnv};
use navmem_rl::policy::{tensor2, PolicyInput};
use navmem_rl::{A2cConfig, A2cTrainer, PolicyConfig};
use navmem_sim::{GridPos, NavScene, SceneId, SceneObject, StateGraph, VisibilityMap};
use rand::{Rng, SeedableRng};

fn main() {
    let args: Vec<usize> = std::env::args()
        .skip(1)
        .map(|a| a.parse().expect("number"))
        .collect();
    let threads = args.first().copied().unwrap_or(2);
    let updates = args.get(1).copied().unwrap_or(10);
    let t_len = args.get(2).copied().unwrap_or(20);
    let b = args.get(3).copied().unwrap_or(16);
    let a3c = args.get(4).copied().unwrap_or(0) == 1;
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build_global()
        .unwrap();

    // A synthetic 8 x 8 room (1,024 states) with random 512x7x7 features.
    let positions: Vec<GridPos> = (0..8)
        .flat_map(|x| (0..8).map(move |z| GridPos::new(x, z)))
        .collect();
    let graph = StateGraph::from_positions(&positions);
    let per_state: Vec<Vec<u32>> = graph
        .keys()
        .iter()
        .map(|k| {
            if k.pos.ix == 7 && k.rotation == 90 {
                vec![0]
            } else {
                vec![]
            }
        })
        .collect();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    let per = 512 * 49;
    let values: Vec<f32> = (0..graph.len() * per)
        .map(|_| rng.random::<f32>())
        .collect();
    let feats = SceneFeatures::from_f32("random", "bench", &[512, 7, 7], graph.keys(), &values)
        .expect("finite features");
    drop(values);
    let scene = NavScene {
        id: SceneId::new(1).unwrap(),
        name: "bench".into(),
        graph,
        objects: vec![SceneObject {
            object_id: "Fridge|+01.75|+00.00|+00.00".into(),
            category: "Fridge".into(),
        }],
        visibility: VisibilityMap::from_per_state(per_state),
    };
    let es = EnvScene::with_targets(scene, feats, &["Fridge"]).unwrap();
    let emb = TargetEmbeddings::from_table(
        [(
            "Fridge".to_string(),
            (0..300).map(|i| (i as f32).sin()).collect(),
        )]
        .into(),
    );
    let cfg = A2cConfig {
        num_envs: b,
        unroll: t_len,
        policy: PolicyConfig::savn(),
        ..Default::default()
    };
    let scenes = Arc::new(vec![es]);
    if a3c {
        let envs = (0..b)
            .map(|i| FeatureEnv::new(scenes.clone(), emb.clone(), 1, 3 + i as u64).unwrap())
            .collect();
        let mut tr = navmem_rl::A3cTrainer::new(cfg, envs).unwrap();
        tr.rollouts_per_update = 5;
        tr.update().unwrap();
        let t0 = Instant::now();
        let f0 = tr.state().frames;
        let mut st = Vec::new();
        for _ in 0..updates {
            st.push(tr.update().unwrap());
        }
        let wall = t0.elapsed().as_secs_f64();
        let frames = (tr.state().frames - f0) as f64;
        let per = |f: &dyn Fn(&navmem_rl::UpdateStats) -> f64| {
            st.iter().map(f).sum::<f64>() * 1e3 / (frames / t_len as f64)
        };
        println!(
            "navmem bench_train: SAVN network, A3C with {b} workers (batch 1, T={t_len} unroll), {threads} rayon threads"
        );
        println!(
            "{:.0} frames/s in all, {:.0} frames/s per worker ({frames} frames in {wall:.1} s)",
            frames / wall,
            frames / wall / b as f64
        );
        println!(
            "  per unroll (summed over workers, ms): rollout {:.1} | train forward {:.1} | backward {:.1} | clip + Adam (incl. waiting for the lock) {:.1}",
            per(&|s| s.t_rollout),
            per(&|s| s.t_forward),
            per(&|s| s.t_backward),
            per(&|s| s.t_optim)
        );
        return;
    }
    let env = FeatureEnv::new(scenes, emb, b, 3).unwrap();
    let mut tr = A2cTrainer::new(cfg, env).unwrap();

    for _ in 0..2 {
        tr.update().unwrap();
    }
    let mut stats = Vec::new();
    let t0 = Instant::now();
    for _ in 0..updates {
        let t = Instant::now();
        let s = tr.update().unwrap();
        stats.push((t.elapsed().as_secs_f64(), s));
    }
    let wall = t0.elapsed().as_secs_f64();
    let frames = (updates * t_len * b) as f64;
    let med = |f: &dyn Fn(&navmem_rl::UpdateStats) -> f64| {
        let mut v: Vec<f64> = stats.iter().map(|(_, s)| f(s)).collect();
        v.sort_by(|a, b| a.partial_cmp(b).unwrap());
        v[v.len() / 2] * 1e3
    };
    let mut tot: Vec<f64> = stats.iter().map(|(t, _)| *t).collect();
    tot.sort_by(|a, b| a.partial_cmp(b).unwrap());
    let (pack, envt) = (med(&|s| s.t_rollout_pack), med(&|s| s.t_rollout_env));
    let (ro, fw, bw, op) = (
        med(&|s| s.t_rollout),
        med(&|s| s.t_forward),
        med(&|s| s.t_backward),
        med(&|s| s.t_optim),
    );
    let trainer_update = fw + bw + op;
    // The update as the torch script times it: the training pass computing its whole
    // forward (no rollout to take the LSTM's from), then backward and optimiser.
    tr.reuse_rollout_lstm = false;
    let mut alone: Vec<f64> = (0..updates)
        .map(|_| {
            let s = tr.update().unwrap();
            s.t_forward + s.t_backward + s.t_optim
        })
        .collect();
    alone.sort_by(|a, b| a.partial_cmp(b).unwrap());
    let upd = alone[alone.len() / 2] * 1e3;
    println!(
        "navmem bench_train: SAVN network ({} params), T={t_len} x B={b}, {threads} threads",
        {
            use burn::module::Module;
            tr.policy.num_params()
        }
    );
    println!(
        "full trainer (rollout + update): median {:.1} ms/update, {:.0} frames/s ({:.0} frames/s over {updates} updates)",
        tot[tot.len() / 2] * 1e3,
        (t_len * b) as f64 / tot[tot.len() / 2],
        frames / wall
    );
    println!(
        "  rollout (acting {}x batch-{b} forwards + env) {ro:.1} ms | train forward {fw:.1} ms | backward {bw:.1} ms | clip + Adam {op:.1} ms",
        t_len + 1
    );
    println!(
        "  in the rollout: packing the acting weights {pack:.1} ms | environment (observations + steps) {envt:.1} ms | the rest (forwards, sampling) {:.1} ms",
        ro - pack - envt
    );
    println!(
        "  the trainer's update (the LSTM's forward taken from the rollout): {trainer_update:.1} ms"
    );
    println!(
        "update alone (whole forward + backward + optimiser, what the torch script times; {updates} more updates): {upd:.1} ms, {:.0} frames/s",
        (t_len * b) as f64 * 1e3 / upd
    );
    let flops = (t_len * b) as f64 * trained_frame_flops(&tr.cfg.policy);
    let peak = fma_peak_gflops();
    println!(
        "  {:.1} MFLOP per trained frame: update alone {:.0} GFLOP/s, full trainer {:.0} GFLOP/s of trained frames; an FMA loop ran {peak:.0} GFLOP/s on {threads} thread(s) just after: {:.0}% and {:.0}% of it",
        flops / (t_len * b) as f64 / 1e6,
        flops / upd / 1e6,
        flops / (tot[tot.len() / 2] * 1e9),
        100.0 * flops / upd / 1e6 / peak,
        100.0 * flops / (tot[tot.len() / 2] * 1e9) / peak,
    );

    // Acting latency: batch 1, inference device, features given channels-last f32; with
    // f32 weights (what the trainer acts with) and frozen with f16 LSTM weights (what the
    // evaluated agents act with).
    let dev = Device::flex();
    let pc = PolicyConfig::savn();
    let f: Vec<f32> = (0..per).map(|i| (i % 97) as f32 / 97.0).collect();
    for (label, actor) in [
        ("f32 weights", tr.actor()),
        ("frozen, f16 LSTM weights", tr.actor().with_f16_acting()),
    ] {
        let mut lat = Vec::new();
        for i in 0..220 {
            let t = Instant::now();
            let x = PolicyInput {
                features: tensor2(f.clone(), [49, 512], &dev),
                hints: vec![],
                target: Some(tensor2(vec![0.1; 300], [1, 300], &dev)),
                prev_action: tensor2(vec![1.0 / 6.0; 6], [1, 6], &dev),
                keep: None,
                masks: None,
            };
            let o = actor.forward(
                x,
                Tensor::zeros([1, pc.hidden], &dev),
                Tensor::zeros([1, pc.hidden], &dev),
            );
            let _l: Vec<f32> = o.logits.into_data().try_to_vec().unwrap();
            if i >= 20 {
                lat.push(t.elapsed().as_secs_f64());
            }
        }
        lat.sort_by(|a, b| a.partial_cmp(b).unwrap());
        println!(
            "acting latency (batch 1, no autodiff, {label}): median {:.3} ms",
            lat[lat.len() / 2] * 1e3
        );
    }
    optimiser_step(tr.policy.clone(), &A2cConfig::default());
}

/// Random gradients for every parameter of `m` (on the inner backend, as backward gives).
struct RandomGrads(burn::optim::GradientsParams, u64);

impl burn::module::ModuleVisitor for RandomGrads {
    fn visit_float<const D: usize>(&mut self, p: &burn::module::Param<Tensor<D>>) {
        self.1 += 1;
        let g = Tensor::<D>::random(
            p.val().shape(),
            burn::tensor::Distribution::Normal(0.0, 0.01 * self.1 as f64),
            &Device::flex(),
        );
        self.0.register(p.id, g);
    }
}

/// Multiply-add FLOPs of one trained frame: the forward's products (image conv, fusion
/// conv, the LSTM's input and recurrent products, the heads) once, and twice again in the
/// backward (the gradients of weights and inputs; none for the features), as in the
/// torch script's count.
fn trained_frame_flops(pc: &PolicyConfig) -> f64 {
    let p = pc.positions() as f64;
    let (c, ic, fc) = (
        pc.channels() as f64,
        pc.image_channels as f64,
        pc.fused_channels as f64,
    );
    let g4 = 4.0 * pc.hidden as f64;
    let conv1 = p * c * ic;
    let rest = p * pc.fusion_in() as f64 * fc
        + pc.lstm_in() as f64 * g4
        + pc.hidden as f64 * g4
        + pc.hidden as f64 * 7.0
        + pc.embed_dim as f64 * pc.target_channels as f64;
    // 2 FLOP a multiply-add; the backward has one product per weight (conv1 included) and
    // one per input (not conv1's, whose input is the features).
    2.0 * (conv1 + rest) + 2.0 * (conv1 + 2.0 * rest)
}

/// f32 GFLOP/s of independent fused multiply-adds on every rayon thread for ~0.2 s (the
/// machine's arithmetic peak as this sitting gives it; 0 where AVX2 + FMA are missing).
fn fma_peak_gflops() -> f64 {
    #[cfg(target_arch = "x86_64")]
    if std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma") {
        #[target_feature(enable = "avx2,fma")]
        unsafe fn spin(iters: u64) -> f32 {
            use std::arch::x86_64::*;
            let mut a = [_mm256_set1_ps(1.0); 12];
            let (m, d) = (_mm256_set1_ps(0.999_999), _mm256_set1_ps(1e-7));
            for _ in 0..iters {
                for acc in a.iter_mut() {
                    *acc = _mm256_fmadd_ps(*acc, m, d);
                }
            }
            let mut out = [0f32; 8];
            let s = a
                .iter()
                .fold(_mm256_setzero_ps(), |s, v| _mm256_add_ps(s, *v));
            _mm256_storeu_ps(out.as_mut_ptr(), s);
            out.iter().sum()
        }
        let threads = rayon::current_num_threads();
        let iters = 100_000_000u64;
        let t0 = Instant::now();
        let sink: f32 = rayon::broadcast(|_| {
            // SAFETY: the features were detected just above.
            unsafe { spin(iters) }
        })
        .iter()
        .sum();
        let secs = t0.elapsed().as_secs_f64();
        assert!(sink.is_finite());
        return (threads as f64 * iters as f64 * 12.0 * 8.0 * 2.0) / secs / 1e9;
    }
    0.0
}

/// The optimiser step alone on the SAVN network: burn's AMSGrad against navmem's fused
/// one (the trainers' default), same parameters, same random gradients, median of 10.
fn optimiser_step(policy: navmem_rl::Policy, cfg: &A2cConfig) {
    use burn::module::Module;
    let grads = |m: &navmem_rl::Policy| {
        let mut v = RandomGrads(burn::optim::GradientsParams::new(), 0);
        m.visit(&mut v);
        v.0
    };
    let time = |mut opt: burn::optim::ModuleOptimizer| {
        let mut m = policy.clone();
        let mut t = Vec::new();
        for i in 0..13 {
            let g = grads(&m);
            let t0 = Instant::now();
            m = opt.step(cfg.lr, m, g);
            if i >= 3 {
                t.push(t0.elapsed().as_secs_f64() * 1e3);
            }
        }
        t.sort_by(|a, b| a.partial_cmp(b).unwrap());
        t[t.len() / 2]
    };
    let burn_adam = burn::optim::AdamConfig::new()
        .with_beta_1(cfg.beta1)
        .with_beta_2(cfg.beta2)
        .with_epsilon(cfg.adam_eps)
        .with_amsgrad(cfg.amsgrad)
        .init();
    let b = time(burn_adam);
    let f = time(cfg.optimizer());
    println!(
        "optimiser step alone ({} params, AMSGrad): burn Adam {b:.1} ms, navmem FusedAdam {f:.1} ms",
        policy.num_params()
    );
}
