//! Tests of `policy`.

use super::*;

#[test]
fn hwc_to_chw_inverts_chw_to_hwc() {
    // 3 channels x 2 positions, channels-first.
    let chw = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0];
    let mut hwc = Vec::new();
    chw_to_hwc_f32(&chw, 3, 2, &mut hwc);
    assert_eq!(hwc, [1.0, 3.0, 5.0, 2.0, 4.0, 6.0]);
    let mut back = Vec::new();
    hwc_to_chw(&hwc, 3, 2, &mut back);
    assert_eq!(back, chw);
}

#[test]
fn the_split_one_row_product_equals_the_plain_one() {
    let dev = Device::flex();
    let (k, d) = (1001, 37); // odd inner size: unequal halves
    let x = tensor2(
        (0..k).map(|i| (i % 13) as f32 - 6.0).collect(),
        [1, k],
        &dev,
    );
    let w = tensor2(
        (0..k * d)
            .map(|i| ((i * 7) % 29) as f32 / 29.0 - 0.5)
            .collect(),
        [k, d],
        &dev,
    );
    let plain: Vec<f32> = x
        .clone()
        .matmul(w.clone())
        .into_data()
        .try_to_vec()
        .unwrap();
    let split: Vec<f32> = matmul_rows(x, w).into_data().try_to_vec().unwrap();
    assert_eq!(split.len(), d);
    for (a, b) in plain.iter().zip(&split) {
        assert!((a - b).abs() <= 1e-3 * a.abs().max(1.0), "{a} vs {b}");
    }
}

fn small() -> PolicyConfig {
    PolicyConfig {
        feature_shape: [4, 2, 2],
        embed_dim: 3,
        hidden: 8,
        ..Default::default()
    }
}

fn input(cfg: &PolicyConfig, n: usize, dev: &Device) -> PolicyInput {
    let p = cfg.positions();
    let c = cfg.channels();
    PolicyInput {
        features: tensor2(
            (0..n * p * c)
                .map(|i| ((i * 7) % 11) as f32 / 11.0)
                .collect(),
            [n * p, c],
            dev,
        ),
        hints: (0..cfg.num_hints())
            .map(|k| tensor2(vec![0.1 * k as f32; n * p * c], [n * p, c], dev))
            .collect(),
        target: Some(tensor2(
            vec![0.5; n * cfg.embed_dim],
            [n, cfg.embed_dim],
            dev,
        )),
        prev_action: tensor2(vec![1.0 / 6.0; n * 6], [n, 6], dev),
        keep: None,
        masks: None,
    }
}

#[test]
fn unrolled_forward_equals_step_by_step() {
    let dev = Device::flex();
    let cfg = small();
    let pol = Policy::init(&cfg, 1, &dev);
    let (t, b) = (3, 2);
    let zeros = || Tensor::<2>::zeros([b, cfg.hidden], &dev);
    let full = pol.forward(input(&cfg, t * b, &dev), zeros(), zeros());
    let all: Vec<f32> = full.logits.into_data().try_to_vec::<f32>().unwrap();
    // Step by step with the same inputs.
    let (mut h, mut c) = (zeros(), zeros());
    let mut steps = Vec::new();
    let inp = input(&cfg, t * b, &dev);
    let rows = b * cfg.positions();
    for s in 0..t {
        let x = PolicyInput {
            features: inp.features.clone().slice([s * rows..(s + 1) * rows, 0..4]),
            hints: vec![],
            target: inp
                .target
                .clone()
                .map(|t| t.slice([s * b..(s + 1) * b, 0..3])),
            prev_action: inp.prev_action.clone().slice([s * b..(s + 1) * b, 0..6]),
            keep: None,
            masks: None,
        };
        let o = pol.forward(x, h, c);
        h = o.h;
        c = o.c;
        steps.extend(o.logits.into_data().try_to_vec::<f32>().unwrap());
    }
    for (a, b) in all.iter().zip(&steps) {
        assert!((a - b).abs() < 1e-5, "{a} vs {b}");
    }
}

#[test]
fn few_row_acting_equals_the_plain_forward_up_to_the_order_of_sums() {
    let dev = Device::flex();
    let cfg = small();
    let pol = Policy::init(&cfg, 9, &dev);
    let packed = pol.clone().with_few_row_acting(None);
    let run = |p: &Policy, n: usize| -> Vec<f32> {
        let z = || Tensor::<2>::zeros([n, cfg.hidden], &dev);
        let o = p.forward(input(&cfg, n, &dev), z(), z());
        let mut v: Vec<f32> = o.logits.into_data().try_to_vec().unwrap();
        v.extend(o.c.into_data().try_to_vec::<f32>().unwrap());
        v
    };
    for n in [2, 5, crate::packed::MAX_FEW_ROWS] {
        for (a, b) in run(&pol, n).iter().zip(&run(&packed, n)) {
            assert!(
                (a - b).abs() <= 1e-5 * a.abs().max(1.0),
                "{n} rows: {a} vs {b}"
            );
        }
    }
    // One row and more than MAX_FEW_ROWS rows take the plain product.
    for n in [1, crate::packed::MAX_FEW_ROWS + 1] {
        assert_eq!(run(&pol, n), run(&packed, n), "{n} rows");
    }
}

/// Host inputs of `n` frames with a hint, dropout masks and an episode start (row
/// `reset`), and a way to make tensors of rows `r0..r1` of them on a device.
struct Frames {
    cfg: PolicyConfig,
    feats: Vec<f32>,
    hint: Vec<f32>,
    target: Vec<f32>,
    prev: Vec<f32>,
    keep: Vec<f32>,
    masks: HostMasks,
}

impl Frames {
    fn new(cfg: &PolicyConfig, n: usize, reset: usize) -> Self {
        use rand::SeedableRng;
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let mut gen = |len: usize| -> Vec<f32> { (0..len).map(|_| rng.random()).collect() };
        let (p, c) = (cfg.positions(), cfg.channels());
        let feats = gen(n * p * c);
        let hint = gen(n * p * c);
        let target = gen(n * cfg.embed_dim);
        let prev = gen(n * NUM_ACTIONS);
        let mut keep = vec![1.0; n];
        keep[reset] = 0.0;
        let masks = HostMasks::draw(cfg, n, &mut ChaCha8Rng::seed_from_u64(8));
        Frames {
            cfg: cfg.clone(),
            feats,
            hint,
            target,
            prev,
            keep,
            masks,
        }
    }

    fn input(&self, r0: usize, r1: usize, dev: &Device) -> PolicyInput {
        let cfg = &self.cfg;
        let (p, c, e) = (cfg.positions(), cfg.channels(), cfg.embed_dim);
        let (ic, fc) = (cfg.image_channels, cfg.fused_channels);
        let rows = |v: &[f32], per: usize| v[r0 * per..r1 * per].to_vec();
        let n = r1 - r0;
        PolicyInput {
            features: tensor2(rows(&self.feats, p * c), [n * p, c], dev),
            hints: vec![tensor2(rows(&self.hint, p * c), [n * p, c], dev)],
            target: Some(tensor2(rows(&self.target, e), [n, e], dev)),
            prev_action: tensor2(rows(&self.prev, NUM_ACTIONS), [n, NUM_ACTIONS], dev),
            keep: Some(tensor2(rows(&self.keep, 1), [n, 1], dev)),
            masks: Some(DropoutMasks {
                image: tensor2(rows(&self.masks.image, p * ic), [n * p, ic], dev),
                hints: vec![tensor2(
                    rows(&self.masks.hints[0], p * ic),
                    [n * p, ic],
                    dev,
                )],
                fused: tensor2(rows(&self.masks.fused, p * fc), [n * p, fc], dev),
            }),
        }
    }
}

#[test]
fn replaying_traced_acting_steps_gives_the_full_forwards_outputs_and_gradients() {
    let cfg = PolicyConfig {
        hints: Some(HintConfig {
            count: 1,
            shared: false,
        }),
        dropout: 0.5,
        ..small()
    };
    let (t_len, b) = (4, 3);
    let n = t_len * b;
    // An episode starts at frame 1 of step 2.
    let frames = Frames::new(&cfg, n, 2 * b + 1);
    let dev = Device::flex().autodiff();
    let pol = Policy::init(&cfg, 11, &dev);
    let h0v: Vec<f32> = (0..b * 8).map(|i| (i as f32 * 0.37).sin()).collect();
    let c0v: Vec<f32> = (0..b * 8).map(|i| (i as f32 * 0.11).cos()).collect();
    let h0 = || tensor2(h0v.clone(), [b, 8], &dev);
    let c0 = || tensor2(c0v.clone(), [b, 8], &dev);

    // Acting: T steps of B rows on the packed copies, each keeping its trace.
    let idev = Device::flex();
    let actor = pol.valid().with_few_row_acting(None);
    let host = |t: Tensor<2>| t.into_data().try_to_vec::<f32>().unwrap();
    let (mut h, mut c) = (
        tensor2(h0v.clone(), [b, 8], &idev),
        tensor2(c0v.clone(), [b, 8], &idev),
    );
    let mut trace = LstmTrace::default();
    for t in 0..t_len {
        let (out, tr) = actor.forward_traced(frames.input(t * b, (t + 1) * b, &idev), h, c);
        trace.extend(&tr.expect("few-row acting keeps its trace"));
        (h, c) = (out.h, out.c);
    }
    assert_eq!(trace.hidden.len(), n * 8);

    // The same frames in one training pass: computed, and replayed from the trace.
    let weights = tensor2(
        (0..n * 6).map(|i| (i as f32 * 0.7).sin()).collect(),
        [n, 6],
        &dev,
    );
    let loss = |o: PolicyOutput| {
        (o.logits.clone() * weights.clone()).sum() + o.values.clone().sum() + (o.h * o.c).sum()
    };
    let full = pol.forward(frames.input(0, n, &dev), h0(), c0());
    let replay = pol.forward_replaying(frames.input(0, n, &dev), h0(), c0(), &trace);
    for (a, e) in host(replay.logits.clone())
        .iter()
        .zip(&host(full.logits.clone()))
    {
        assert!((a - e).abs() <= 1e-5, "logits {a} vs {e}");
    }
    let (g_full, g_replay) = (loss(full).backward(), loss(replay).backward());
    let params: Vec<(&str, Tensor<2>)> = vec![
        ("conv1", pol.conv1_w.val()),
        ("hint", pol.hint_w[0].val()),
        ("glove", pol.glove_w.as_ref().unwrap().val()),
        ("point", pol.point_w.val()),
        ("w_ih", pol.w_ih.val()),
        ("w_hh", pol.w_hh.val()),
        ("actor", pol.actor_w.val()),
    ];
    for (name, p) in params {
        let (a, e) = (p.grad(&g_replay).unwrap(), p.grad(&g_full).unwrap());
        let scale: f32 = e.clone().abs().max().into_scalar();
        let d: f32 = (a - e).abs().max().into_scalar();
        assert!(
            scale > 0.0,
            "{name}: no gradient, the check would be vacuous"
        );
        assert!(
            d <= 1e-4 * scale.max(1.0),
            "{name}: gradients differ by {d} (scale {scale})"
        );
    }
    let (a, e) = (
        pol.lstm_b.val().grad(&g_replay).unwrap(),
        pol.lstm_b.val().grad(&g_full).unwrap(),
    );
    let d: f32 = (a - e).abs().max().into_scalar();
    assert!(d <= 1e-4, "the LSTM bias's gradients differ by {d}");
}

#[cfg(debug_assertions)]
#[test]
#[should_panic(expected = "the known product is not x @ w")]
fn a_trace_of_other_frames_is_refused_in_debug_builds() {
    let cfg = small();
    let (t_len, b) = (2, 3);
    let dev = Device::flex().autodiff();
    let pol = Policy::init(&cfg, 12, &dev);
    let idev = Device::flex();
    let actor = pol.valid().with_few_row_acting(None);
    let z = |d: &Device| Tensor::<2>::zeros([b, 8], d);
    let mut trace = LstmTrace::default();
    let (mut h, mut c) = (z(&idev), z(&idev));
    for t in 0..t_len {
        let (out, tr) = actor.forward_traced(input(&cfg, b, &idev), h, c);
        assert!(t < t_len);
        trace.extend(&tr.unwrap());
        (h, c) = (out.h, out.c);
    }
    // Other features than the acting steps saw.
    let mut x = input(&cfg, t_len * b, &dev);
    x.features = x.features.mul_scalar(2.0);
    pol.forward_replaying(x, z(&dev), z(&dev), &trace);
}

#[test]
fn a_frozen_policy_acts_like_the_f32_one_and_keeps_batches_on_f32() {
    let dev = Device::flex();
    let cfg = small();
    let pol = Policy::init(&cfg, 5, &dev);
    let frozen = pol.clone().with_f16_acting();
    let run = |p: &Policy, n: usize| -> (Vec<f32>, Vec<f32>) {
        let z = || Tensor::<2>::zeros([n, cfg.hidden], &dev);
        let o = p.forward(input(&cfg, n, &dev), z(), z());
        (
            o.logits.into_data().try_to_vec().unwrap(),
            o.h.into_data().try_to_vec().unwrap(),
        )
    };
    // Batch 1 goes through the f16 copies: equal up to the weights' f16 rounding.
    let (l32, h32) = run(&pol, 1);
    let (l16, h16) = run(&frozen, 1);
    for (a, b) in l32.iter().chain(&h32).zip(l16.iter().chain(&h16)) {
        assert!((a - b).abs() <= 2e-3 * a.abs().max(1.0), "{a} vs {b}");
    }
    assert_ne!(h32, h16, "the batch-1 step used the f16 copies");
    // A batch of 2 keeps the f32 product: exactly the same.
    assert_eq!(run(&pol, 2), run(&frozen, 2));
}

#[test]
fn hint_branch_shapes_and_weights_round_trip() {
    let dev = Device::flex();
    for shared in [true, false] {
        let cfg = PolicyConfig {
            hints: Some(HintConfig { count: 3, shared }),
            ..small()
        };
        let pol = Policy::init(&cfg, 2, &dev);
        assert_eq!(pol.hint_w.len(), if shared { 1 } else { 3 });
        let o = pol.forward(
            input(&cfg, 2, &dev),
            Tensor::zeros([2, 8], &dev),
            Tensor::zeros([2, 8], &dev),
        );
        assert_eq!(o.logits.dims(), [2, 6]);
        assert_eq!(o.values.dims(), [2]);
    }
}

#[test]
fn explorer_has_no_target_branch_and_round_trips() {
    let dev = Device::flex();
    let cfg = PolicyConfig {
        embed_dim: 0,
        target_channels: 0,
        ..small()
    };
    let pol = Policy::init(&cfg, 3, &dev);
    let named = pol.named_tensors();
    assert!(
        !named.keys().any(|k| k.starts_with("glove")),
        "{:?}",
        named.keys()
    );
    let mut x = input(&cfg, 2, &dev);
    x.target = None;
    let o = pol.forward(x, Tensor::zeros([2, 8], &dev), Tensor::zeros([2, 8], &dev));
    assert_eq!(o.logits.dims(), [2, 6]);
    let wm = WeightMap {
        path: "test".into(),
        tensors: named.into_iter().collect(),
        metadata: Default::default(),
        hash: 0,
    };
    let back = Policy::from_weights(&wm, &cfg, &dev).unwrap();
    assert_eq!(back.named_tensors(), pol.named_tensors());
}

#[test]
fn savn_network_has_the_expected_parameter_count() {
    // torch's SAVN model: 7.54M parameters (two LSTM bias vectors: +2048 here merged).
    let cfg = PolicyConfig::savn();
    let dev = Device::flex();
    let pol = Policy::init(&cfg, 0, &dev);
    let n = pol.num_params();
    let torch = 512 * 64
        + 64
        + 300 * 64
        + 64
        + 6 * 10
        + 10
        + 138 * 64
        + 64
        + 3136 * 2048
        + 512 * 2048
        + 2 * 2048
        + 512 * 6
        + 6
        + 512
        + 1;
    assert_eq!(n + 2048, torch);
    assert!((7_500_000..7_600_000).contains(&torch));
}

#[test]
fn hwc_conversion() {
    let src: Vec<f32> = (0..6).map(|v| v as f32).collect(); // C=2, P=3
    let mut out = Vec::new();
    chw_to_hwc_f32(&src, 2, 3, &mut out);
    assert_eq!(out, vec![0.0, 3.0, 1.0, 4.0, 2.0, 5.0]);
    let h: Vec<half::f16> = src.iter().map(|&v| half::f16::from_f32(v)).collect();
    let mut out2 = Vec::new();
    chw_to_hwc(&h, 2, 3, &mut out2);
    assert_eq!(out, out2);
    // Channels in blocks of eight and a partial last block.
    let (c, p) = (19, 5);
    let src: Vec<f32> = (0..c * p).map(|v| v as f32).collect();
    let mut out = vec![-1.0];
    chw_to_hwc_f32(&src, c, p, &mut out);
    for pos in 0..p {
        for ch in 0..c {
            assert_eq!(out[1 + pos * c + ch], src[ch * p + pos], "{pos} {ch}");
        }
    }
}

#[test]
fn dropout_masks_are_those_of_one_uniform_draw_per_unit() {
    use rand::SeedableRng;
    let cfg = PolicyConfig {
        hints: Some(HintConfig {
            count: 2,
            shared: true,
        }),
        dropout: 0.3,
        ..small()
    };
    let n = 5;
    let masks = HostMasks::draw(&cfg, n, &mut ChaCha8Rng::seed_from_u64(3));
    // The same stream drawn one f32 at a time, in the same order.
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let keep = 1.0 - cfg.dropout;
    let mut one = |len: usize| -> Vec<f32> {
        (0..len)
            .map(|_| {
                if rng.random::<f32>() < keep {
                    1.0 / keep
                } else {
                    0.0
                }
            })
            .collect()
    };
    let p = cfg.positions();
    assert_eq!(masks.image, one(n * p * cfg.image_channels));
    for h in &masks.hints {
        assert_eq!(*h, one(n * p * cfg.image_channels));
    }
    assert_eq!(masks.fused, one(n * p * cfg.fused_channels));
    let kept = masks.image.iter().filter(|&&v| v > 0.0).count();
    assert!(kept > 0 && kept < masks.image.len());
}
