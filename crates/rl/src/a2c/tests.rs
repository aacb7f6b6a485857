//! Tests of `a2c`.

use super::*;

#[test]
fn gae_matches_hand_computed_values() {
    // rewards r = [1, 0, 2], V = [0.5, 0.4, 0.3], V(s_3) = 1, no dones, gamma 0.9.
    let (adv, ret) = gae(
        &[1.0, 0.0, 2.0],
        &[0.5, 0.4, 0.3],
        1.0,
        &[false; 3],
        0.9,
        1.0,
    );
    // returns: R2 = 2 + .9*1 = 2.9; R1 = 0 + .9*2.9 = 2.61; R0 = 1 + .9*2.61 = 3.349.
    let want_ret = [3.349, 2.61, 2.9];
    // tau = 1: advantages = R - V.
    let want_adv = [2.849, 2.21, 2.6];
    for i in 0..3 {
        assert!((ret[i] - want_ret[i]).abs() < 1e-5, "{ret:?}");
        assert!((adv[i] - want_adv[i]).abs() < 1e-5, "{adv:?}");
    }
    // tau = 0.5: delta = [1 + .36 - .5, 0 + .27 - .4, 2 + .9 - .3] = [.86, -.13, 2.6];
    // A2 = 2.6; A1 = -.13 + .45*2.6 = 1.04; A0 = .86 + .45*1.04 = 1.328.
    let (adv, ret2) = gae(
        &[1.0, 0.0, 2.0],
        &[0.5, 0.4, 0.3],
        1.0,
        &[false; 3],
        0.9,
        0.5,
    );
    for (a, w) in adv.iter().zip([1.328, 1.04, 2.6]) {
        assert!((a - w).abs() < 1e-5, "{adv:?}");
    }
    assert_eq!(ret, ret2);
}

#[test]
fn gae_stops_at_episode_ends() {
    // Episode ends at step 1 (Done, reward 5): nothing flows back across it.
    let (adv, ret) = gae(
        &[-0.01, 5.0, -0.01],
        &[1.0, 2.0, 0.5],
        3.0,
        &[false, true, false],
        0.99,
        1.0,
    );
    // R2 = -.01 + .99*3 = 2.96; R1 = 5; R0 = -.01 + .99*5 = 4.94.
    for (r, w) in ret.iter().zip([4.94, 5.0, 2.96]) {
        assert!((r - w).abs() < 1e-5, "{ret:?}");
    }
    for (a, w) in adv.iter().zip([3.94, 3.0, 2.46]) {
        assert!((a - w).abs() < 1e-5, "{adv:?}");
    }
    // The batch version is the same per column.
    let (ab, rb) = gae_batch(
        &[-0.01, 0.0, 5.0, 0.0, -0.01, 0.0],
        &[1.0, 0.0, 2.0, 0.0, 0.5, 0.0],
        &[3.0, 0.0],
        &[false, false, true, false, false, false],
        3,
        2,
        0.99,
        1.0,
    );
    assert_eq!((ab[0], ab[2], ab[4]), (adv[0], adv[1], adv[2]));
    assert_eq!((rb[0], rb[2], rb[4]), (ret[0], ret[1], ret[2]));
}

#[test]
fn loss_matches_hand_computed_values_and_the_tensor_version() {
    // Two frames, uniform logits over 6 actions: log p = -ln 6, entropy ln 6 each.
    let logits = vec![0.0; 12];
    let lp = loss_host(
        &logits,
        &[0, 5],
        &[1.0, -2.0],
        &[1.0, 0.0],
        &[0.5, 1.0],
        1,
        0.5,
        0.01,
    );
    let l6 = 6f32.ln();
    // policy = -(-l6*1 + -l6*-2) = -l6; value = .5*(.25 + 1) = .625; entropy = 2 l6.
    assert!((lp.policy + l6).abs() < 1e-5);
    assert!((lp.value - 0.625).abs() < 1e-6);
    assert!((lp.entropy - 2.0 * l6).abs() < 1e-5);
    assert!((lp.total - (-l6 + 0.3125 - 0.02 * l6)).abs() < 1e-5);
    // Non-uniform logits, per = 2: tensor version equals the host version.
    let logits: Vec<f32> = (0..12).map(|i| (i as f32 * 0.37).sin()).collect();
    let dev = Device::flex();
    let h = loss_host(
        &logits,
        &[2, 4],
        &[0.3, -1.1],
        &[2.0, 1.0],
        &[0.1, 0.7],
        2,
        0.5,
        0.01,
    );
    let (tot, [p, v, e]) = loss_tensor(
        tensor2(logits, [2, 6], &dev),
        Tensor::from_data(TensorData::new(vec![0.1f32, 0.7], [2]), &dev),
        &[2, 4],
        &[0.3, -1.1],
        &[2.0, 1.0],
        2,
        0.5,
        0.01,
    );
    for (a, b) in [
        (tot.into_scalar::<f32>(), h.total),
        (p.into_scalar::<f32>(), h.policy),
        (v.into_scalar::<f32>(), h.value),
        (e.into_scalar::<f32>(), h.entropy),
    ] {
        assert!((a - b).abs() < 1e-5, "{a} vs {b}");
    }
}

#[test]
fn global_norm_clipping_scales_all_gradients_together() {
    let dev = Device::flex().autodiff();
    let cfg = PolicyConfig {
        feature_shape: [2, 1, 1],
        embed_dim: 2,
        hidden: 4,
        ..Default::default()
    };
    let pol = Policy::init(&cfg, 3, &dev);
    // Loss = 1000 * sum of the critic weights: gradient 1000 on 4 entries -> norm 2000.
    let loss = pol.critic_w.val().sum().mul_scalar(1000.0);
    let mut grads = GradientsParams::from_grads(loss.backward(), &pol);
    let before = clip_grad_norm(&pol, &mut grads, 100.0);
    assert!((before - 2000.0).abs() < 1e-2, "{before}");
    let after = grad_norm(&pol, &mut grads);
    assert!((after - 100.0).abs() < 1e-2, "{after}");
}

#[test]
fn config_round_trips_through_toml_with_savn_defaults() {
    let c = A2cConfig::default();
    assert_eq!(
        (c.gamma, c.gae_tau, c.entropy_coef, c.max_grad_norm),
        (0.99, 1.0, 0.01, 100.0)
    );
    assert_eq!((c.lr, c.adam_eps, c.amsgrad), (1e-4, 1e-3, true));
    let back = A2cConfig::from_toml(&c.to_toml()).unwrap();
    assert_eq!(back, c);
    let partial = A2cConfig::from_toml("num_envs = 4\n[policy]\nembed_dim = 300\n").unwrap();
    assert_eq!(partial.num_envs, 4);
    assert_eq!(partial.policy.embed_dim, 300);
    assert_eq!(partial.unroll, 20);
    assert!(A2cConfig::from_toml("bogus = 1").is_err());
}
