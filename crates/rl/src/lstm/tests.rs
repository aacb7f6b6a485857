//! Tests of `lstm`.

use burn::tensor::{Device, Distribution};

use super::*;

/// The same recurrence as burn tensor operations.
fn reference(
    xp: Tensor<2>,
    w_hh: Tensor<2>,
    h0: Tensor<2>,
    c0: Tensor<2>,
    keep: Tensor<2>,
) -> (Tensor<2>, Tensor<2>, Tensor<2>) {
    let [b, hd] = h0.dims();
    let n = xp.dims()[0];
    let xp = xp.reshape([n / b, b, 4 * hd]);
    steps(xp, Some(keep), h0, c0, |h| h.matmul(w_hh.clone()))
}

fn max_diff(a: Tensor<2>, b: Tensor<2>) -> f32 {
    (a - b).abs().max().into_scalar()
}

#[test]
fn unroll_and_its_gradients_equal_the_step_by_step_tensor_ops() {
    // 3 rows take the packed recurrent product, more than MAX_FEW_ROWS gemm's.
    for b in [3, MAX_FEW_ROWS + 1] {
        gradients_equal_the_tensor_ops(5, b, 8);
    }
}

fn gradients_equal_the_tensor_ops(t_len: usize, b: usize, hd: usize) {
    let dev = Device::flex().autodiff();
    let n = t_len * b;
    let u = |shape: [usize; 2], s: f32| {
        Tensor::<2>::random(shape, Distribution::Uniform(-s as f64, s as f64), &dev)
    };
    let xp = u([n, 4 * hd], 2.0).require_grad();
    let w_hh = u([hd, 4 * hd], 0.5).require_grad();
    let h0 = u([b, hd], 1.0).require_grad();
    let c0 = u([b, hd], 1.0).require_grad();
    // Episode starts inside the unroll: a row of step 1 and one of step 3 reset.
    let mut kv = vec![1.0f32; n];
    kv[b + 1] = 0.0;
    kv[3 * b + b / 2] = 0.0;
    let keep = Tensor::<2>::from_data(TensorData::new(kv, [n, 1]), &dev);
    // Weights on every output, so each one's gradient path is checked.
    let r_h = u([n, hd], 1.0);
    let r_c = u([b, hd], 1.0);
    let r_hl = u([b, hd], 1.0);

    let (hs, hl, cl) = unroll(
        xp.clone(),
        w_hh.clone(),
        h0.clone(),
        c0.clone(),
        keep.clone(),
    );
    let (rhs, rhl, rcl) = reference(xp.clone(), w_hh.clone(), h0.clone(), c0.clone(), keep);
    assert!(max_diff(hs.clone(), rhs.clone()) < 1e-5);
    assert!(max_diff(hl.clone(), rhl.clone()) < 1e-5);
    assert!(max_diff(cl.clone(), rcl.clone()) < 1e-5);

    let loss = |hs: Tensor<2>, hl: Tensor<2>, cl: Tensor<2>| {
        (hs * r_h.clone()).sum() + (hl * r_hl.clone()).sum() + (cl * r_c.clone()).sum()
    };
    let g = loss(hs, hl, cl).backward();
    let rg = loss(rhs, rhl, rcl).backward();
    for (name, p) in [("xp", &xp), ("w_hh", &w_hh), ("h0", &h0), ("c0", &c0)] {
        let (a, e) = (p.grad(&g).unwrap(), p.grad(&rg).unwrap());
        let d: f32 = (a - e.clone()).abs().max().into_scalar();
        let scale: f32 = e.abs().max().into_scalar();
        assert!(
            d < 1e-5 * scale.max(1.0),
            "{name}: gradient differs by {d} (scale {scale})"
        );
    }
}

#[test]
fn without_autodiff_and_prepacked_the_unroll_gives_the_same_states() {
    let dev = Device::flex();
    let (t_len, b, hd) = (3, 4, 16);
    let n = t_len * b;
    let u = |shape: [usize; 2]| Tensor::<2>::random(shape, Distribution::Uniform(-1.0, 1.0), &dev);
    let (xp, w_hh, h0, c0) = (u([n, 4 * hd]), u([hd, 4 * hd]), u([b, hd]), u([b, hd]));
    let mut kv = vec![1.0f32; n];
    kv[5] = 0.0;
    let keep = Tensor::<2>::from_data(TensorData::new(kv.clone(), [n, 1]), &dev);
    let packed = {
        let w = w_hh.clone().into_data();
        PackedF32::pack(w.as_slice::<f32>().unwrap(), hd, 4 * hd, None)
    };
    let host = |t: Tensor<2>| t.into_data().try_to_vec::<f32>().unwrap();
    let (hs, h, c) = unroll(
        xp.clone(),
        w_hh.clone(),
        h0.clone(),
        c0.clone(),
        keep.clone(),
    );
    let (rhs, _, rc) = reference(xp.clone(), w_hh, h0.clone(), c0.clone(), keep);
    assert!(max_diff(hs.clone(), rhs) < 1e-5);
    assert!(max_diff(c.clone(), rc) < 1e-5);
    // Step by step, as the rollout calls it, carrying the state: the same products,
    // so the same values to the last bit.
    let (mut hp, mut cp) = (h0, c0);
    let mut hs_p = Vec::new();
    for t in 0..t_len {
        let rows = t * b..(t + 1) * b;
        let x = xp.clone().slice([rows.clone(), 0..4 * hd]);
        let (s, h1, c1) = unroll_prepacked(x, &packed, hp, cp, Some(&kv[rows]), None);
        hs_p.extend(host(s));
        (hp, cp) = (h1, c1);
    }
    assert_eq!(host(hs), hs_p);
    assert_eq!(host(h), host(hp));
    assert_eq!(host(c), host(cp));
}
