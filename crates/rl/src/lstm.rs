//! The LSTM's steps over an unroll: as burn tensor operations ([`steps`], for acting and
//! evaluation) and as one differentiable operation ([`unroll`], for training).
//!
//! As tensor operations each of the T steps is a dozen small operations on `[B, 4H]`
//! tensors (a slice, the recurrent product, sigmoid, tanh, four slices, products and
//! sums), each one a node of the autodiff graph, and its backward as many again plus one
//! `[H, B] x [B, 4H]` product for `dW_hh` per step. For the trainer's 20 x 16 unroll that
//! cost nearly as much as the LSTM's input product, which has six times the arithmetic
//! (`navmem bench lstm`, docs/performance.md "The LSTM recurrence"). [`unroll`] runs the
//! T steps on host buffers instead (`h @ W_hh` with the weights packed once per unroll
//! for the few rows of a batch, [`PackedF32`]; one loop for the gates of each row) and
//! records one node; its backward runs backpropagation through time the same way and
//! forms `dW_hh` as one `[H, T B] x [T B, 4H]` product over the whole unroll.
//!
//! The operation is a burn backend extension: [`LstmBackend`] for the flex backend (the
//! forward alone) and for `Autodiff<Flex>` (the forward, keeping what the backward needs).
//! Two more operations let a trainer's training pass skip the forward its rollout already
//! ran ([`LstmTrace`]): the input product with its value known ([`matmul_known`]) and
//! the unroll with its states known ([`unroll_known`]); their backwards are the usual
//! ones, and debug builds check the known values against a fresh computation.

use std::sync::Arc;

use burn::backend::autodiff::checkpoint::base::Checkpointer;
use burn::backend::autodiff::checkpoint::strategy::CheckpointStrategy;
use burn::backend::autodiff::grads::Gradients;
use burn::backend::autodiff::ops::{Backward, Ops, OpsKind};
use burn::backend::flex::FlexTensor;
use burn::backend::tensor::FloatTensor;
use burn::backend::{backend_extension, Autodiff, Backend, Dispatch, Flex};
use burn::tensor::activation::{sigmoid, tanh};
use burn::tensor::{DType, Tensor, TensorData};
use rayon::prelude::*;

use crate::packed::{PackedF32, MAX_FEW_ROWS};

/// The LSTM recurrence as one backend operation (gates i, f, g, o, as in the policy).
#[backend_extension(Flex, Autodiff)]
pub trait LstmBackend: Backend {
    /// The T steps of an LSTM over `xp` (`[T B, 4H]`, time-major: the input projections
    /// with the bias) with recurrent weights `w_hh` (`[H, 4H]`) from the state `h0`, `c0`
    /// (`[B, H]`); before step t the state of row b is multiplied by `keep[t B + b]`
    /// (`[T B, 1]`: 0 where an episode starts). Returns `[2 T B, H]`: the hidden states
    /// of every step (rows `0..T B`), then the cell states. `keep` is a constant: no
    /// gradient flows into it.
    fn lstm_unroll(
        xp: FloatTensor<Self>,
        w_hh: FloatTensor<Self>,
        h0: FloatTensor<Self>,
        c0: FloatTensor<Self>,
        keep: FloatTensor<Self>,
    ) -> FloatTensor<Self>;

    /// `x @ w` (`[M, K] x [K, N]`) whose value `y` (`[M, N]`) is already known: returns
    /// `y`; the gradients of `x` and `w` are those of the product, `y` is a constant.
    /// Debug builds check `y` against the product.
    fn matmul_known(
        x: FloatTensor<Self>,
        w: FloatTensor<Self>,
        y: FloatTensor<Self>,
    ) -> FloatTensor<Self>;

    /// [`LstmBackend::lstm_unroll`] whose forward already ran on these inputs: `gates`
    /// (`[T B, 4H]`, the activations), `states` (its output, `[2 T B, H]`) and `tanh_c`
    /// (`[T B, H]`) are what it computed. Returns `states`; the gradients are those of
    /// `lstm_unroll`, the three are constants. Debug builds check them against a forward.
    #[allow(clippy::too_many_arguments)]
    fn lstm_unroll_known(
        xp: FloatTensor<Self>,
        w_hh: FloatTensor<Self>,
        h0: FloatTensor<Self>,
        c0: FloatTensor<Self>,
        keep: FloatTensor<Self>,
        gates: FloatTensor<Self>,
        states: FloatTensor<Self>,
        tanh_c: FloatTensor<Self>,
    ) -> FloatTensor<Self>;
}

/// What acting steps computed of the LSTM, time-major (row `t B + b`), kept so that a
/// training pass over the same frames (the same weights, inputs, dropout masks and
/// starting state: a trainer's rollout replayed) takes it instead of computing it again
/// ([`crate::Policy::forward_replaying`]): the input product, the largest product of
/// the forward, and the whole recurrence.
#[derive(Debug, Clone, Default)]
pub struct LstmTrace {
    /// `x @ W_ih` without the bias, `[N, 4H]`.
    pub input_products: Vec<f32>,
    /// Gate activations `[N, 4H]`: sigmoid(i), sigmoid(f), tanh(g), sigmoid(o).
    pub gates: Vec<f32>,
    /// Hidden states `[N, H]`.
    pub hidden: Vec<f32>,
    /// Cell states `[N, H]`.
    pub cells: Vec<f32>,
    /// tanh of the cell states `[N, H]`.
    pub tanh_cells: Vec<f32>,
}

impl LstmTrace {
    /// An empty trace with room for `n` rows of `hd` hidden units.
    pub fn with_capacity(n: usize, hd: usize) -> Self {
        LstmTrace {
            input_products: Vec::with_capacity(n * 4 * hd),
            gates: Vec::with_capacity(n * 4 * hd),
            hidden: Vec::with_capacity(n * hd),
            cells: Vec::with_capacity(n * hd),
            tanh_cells: Vec::with_capacity(n * hd),
        }
    }

    /// Append the rows of `later` (the next steps).
    pub fn extend(&mut self, later: &LstmTrace) {
        self.input_products.extend_from_slice(&later.input_products);
        self.gates.extend_from_slice(&later.gates);
        self.hidden.extend_from_slice(&later.hidden);
        self.cells.extend_from_slice(&later.cells);
        self.tanh_cells.extend_from_slice(&later.tanh_cells);
    }
}

/// The LSTM's steps as burn tensor operations: `xp` `[T, B, 4H]` (the input projections
/// with the bias), `keep` `[T B, 1]` (see [`LstmBackend::lstm_unroll`]) or `None`,
/// `recurrent` the product `h @ W_hh`. Returns (hidden states `[T B, H]`, last hidden
/// state, last cell state).
pub fn steps(
    xp: Tensor<3>,
    keep: Option<Tensor<2>>,
    h0: Tensor<2>,
    c0: Tensor<2>,
    recurrent: impl Fn(Tensor<2>) -> Tensor<2>,
) -> (Tensor<2>, Tensor<2>, Tensor<2>) {
    let [t_len, b, g4] = xp.dims();
    let hd = g4 / 4;
    let keep = keep.map(|k| k.reshape([t_len, b, 1]));
    let (mut h, mut c) = (h0, c0);
    let mut hs = Vec::with_capacity(t_len);
    for t in 0..t_len {
        if let Some(k) = &keep {
            let kt: Tensor<2> = k.clone().slice([t..t + 1, 0..b, 0..1]).reshape([b, 1]);
            h = h * kt.clone();
            c = c * kt;
        }
        let g: Tensor<2> =
            xp.clone().slice([t..t + 1, 0..b, 0..g4]).reshape([b, g4]) + recurrent(h);
        let ifo = sigmoid(g.clone());
        let i_g = ifo.clone().slice([0..b, 0..hd]);
        let f_g = ifo.clone().slice([0..b, hd..2 * hd]);
        let o_g = ifo.slice([0..b, 3 * hd..4 * hd]);
        let g_g = tanh(g.slice([0..b, 2 * hd..3 * hd]));
        c = f_g * c + i_g * g_g;
        h = o_g * tanh(c.clone());
        hs.push(h.clone());
    }
    let hall = if hs.len() == 1 {
        hs.pop().unwrap()
    } else {
        Tensor::cat(hs, 0)
    };
    (hall, h, c)
}

/// [`LstmBackend::lstm_unroll`] on tensors: returns `(hidden states [T B, H], last hidden
/// state [B, H], last cell state [B, H])`.
pub fn unroll(
    xp: Tensor<2>,
    w_hh: Tensor<2>,
    h0: Tensor<2>,
    c0: Tensor<2>,
    keep: Tensor<2>,
) -> (Tensor<2>, Tensor<2>, Tensor<2>) {
    let n = xp.dims()[0];
    let [b, hd] = h0.dims();
    let out = Tensor::<2>::from_dispatch(<Dispatch as LstmBackend>::lstm_unroll(
        xp.into_dispatch(),
        w_hh.into_dispatch(),
        h0.into_dispatch(),
        c0.into_dispatch(),
        keep.into_dispatch(),
    ));
    let hs = out.clone().slice([0..n, 0..hd]);
    let h = out.clone().slice([n - b..n, 0..hd]);
    let c = out.slice([2 * n - b..2 * n, 0..hd]);
    (hs, h, c)
}

/// `x @ w` with its value `y` already known ([`LstmBackend::matmul_known`]).
pub fn matmul_known(x: Tensor<2>, w: Tensor<2>, y: Tensor<2>) -> Tensor<2> {
    Tensor::<2>::from_dispatch(<Dispatch as LstmBackend>::matmul_known(
        x.into_dispatch(),
        w.into_dispatch(),
        y.into_dispatch(),
    ))
}

/// [`unroll`] with its forward taken from `trace` (whose hidden states, cells and gates
/// are those of these inputs, [`LstmBackend::lstm_unroll_known`]); `trace`'s input
/// products are not used here.
pub fn unroll_known(
    xp: Tensor<2>,
    w_hh: Tensor<2>,
    h0: Tensor<2>,
    c0: Tensor<2>,
    keep: Tensor<2>,
    trace: &LstmTrace,
) -> (Tensor<2>, Tensor<2>, Tensor<2>) {
    let n = xp.dims()[0];
    let [b, hd] = h0.dims();
    assert!(
        trace.hidden.len() == n * hd && trace.cells.len() == n * hd,
        "the trace's states are not [{n}, {hd}]"
    );
    let dev = xp.device();
    let t = |v: Vec<f32>, rows: usize, cols: usize| {
        Tensor::<2>::from_data(TensorData::new(v, [rows, cols]), &dev).into_dispatch()
    };
    let mut states = Vec::with_capacity(2 * n * hd);
    states.extend_from_slice(&trace.hidden);
    states.extend_from_slice(&trace.cells);
    let out = Tensor::<2>::from_dispatch(<Dispatch as LstmBackend>::lstm_unroll_known(
        xp.into_dispatch(),
        w_hh.into_dispatch(),
        h0.into_dispatch(),
        c0.into_dispatch(),
        keep.into_dispatch(),
        t(trace.gates.clone(), n, 4 * hd),
        t(states, 2 * n, hd),
        t(trace.tanh_cells.clone(), n, hd),
    ));
    let hs = out.clone().slice([0..n, 0..hd]);
    let h = out.clone().slice([n - b..n, 0..hd]);
    let c = out.slice([2 * n - b..2 * n, 0..hd]);
    (hs, h, c)
}

/// The same unroll outside autodiff with recurrent weights packed by the caller (a
/// trainer's rollout packs them once for its T one-step forwards): `xp` `[T B, 4H]`,
/// `w_hh` packed from `[H, 4H]`, `keep` `[T B]` or `None`. Returns what [`unroll`] does,
/// and appends the gates, states and tanh of the cells to `trace` if given (its input
/// products are the caller's). The products are those of [`unroll`] for up to [`MAX_FEW_ROWS`] rows, so
/// both give the same states for the same inputs.
pub fn unroll_prepacked(
    xp: Tensor<2>,
    w_hh: &PackedF32,
    h0: Tensor<2>,
    c0: Tensor<2>,
    keep: Option<&[f32]>,
    trace: Option<&mut LstmTrace>,
) -> (Tensor<2>, Tensor<2>, Tensor<2>) {
    assert!(!xp.is_autodiff(), "a prepacked unroll has no gradient");
    let dev = xp.device();
    let n = xp.dims()[0];
    let [b, hd] = h0.dims();
    assert_eq!(
        w_hh.rows() * 4,
        w_hh.cols(),
        "recurrent weights are not [H, 4H]"
    );
    let vec = |t: Tensor<2>| t.into_data().try_into_vec::<f32>().expect("f32 tensor");
    let ones;
    let keep = match keep {
        Some(k) => k,
        None => {
            ones = vec![1.0f32; n];
            &ones
        }
    };
    let (mut out, gates, tanh_c) = forward_host(
        &vec(xp),
        &Recurrent::Prepacked(w_hh),
        &vec(h0),
        &vec(c0),
        keep,
        b,
        hd,
    );
    if let Some(tr) = trace {
        tr.gates.extend_from_slice(&gates);
        tr.hidden.extend_from_slice(&out[..n * hd]);
        tr.cells.extend_from_slice(&out[n * hd..]);
        tr.tanh_cells.extend_from_slice(&tanh_c);
    }
    let c_last = out[(2 * n - b) * hd..].to_vec();
    let h_last = out[(n - b) * hd..n * hd].to_vec();
    out.truncate(n * hd);
    let t = |v: Vec<f32>, rows: usize| Tensor::<2>::from_data(TensorData::new(v, [rows, hd]), &dev);
    (t(out, n), t(h_last, b), t(c_last, b))
}

/// A flex tensor's f32 values in row-major order (a copy only where it is not contiguous).
fn host(t: &FlexTensor) -> std::borrow::Cow<'_, [f32]> {
    assert_eq!(
        t.dtype(),
        DType::F32,
        "the LSTM operation runs on f32 tensors"
    );
    match t.as_slice::<f32>() {
        Some(s) => std::borrow::Cow::Borrowed(s),
        None => std::borrow::Cow::Owned(
            t.to_contiguous()
                .as_slice::<f32>()
                .expect("contiguous")
                .to_vec(),
        ),
    }
}

fn flex(v: Vec<f32>, shape: [usize; 2]) -> FlexTensor {
    FlexTensor::from_data(TensorData::new(v, shape))
}

/// gemm's threads for an `m x k x n` product: as burn flex decides for its own products.
fn parallelism(m: usize, k: usize, n: usize) -> gemm::Parallelism {
    if m * k * n >= 192 * 192 * 192 && rayon::current_num_threads() > 1 {
        gemm::Parallelism::Rayon(0)
    } else {
        gemm::Parallelism::None
    }
}

/// `dst = a b` for row-major `a` (`[m, k]`, or `[k, m]` read transposed when `a_t`) and
/// `b` (`[k, n]`, or `[n, k]` read transposed when `b_t`), `dst` `[m, n]`.
#[allow(clippy::too_many_arguments)]
fn matmul_into(
    dst: &mut [f32],
    a: &[f32],
    a_t: bool,
    b: &[f32],
    b_t: bool,
    m: usize,
    k: usize,
    n: usize,
) {
    assert!(dst.len() == m * n && a.len() == m * k && b.len() == k * n);
    // Element (i, j) of a matrix lies at i * rs + j * cs.
    let (a_rs, a_cs) = if a_t {
        (1, m as isize)
    } else {
        (k as isize, 1)
    };
    let (b_rs, b_cs) = if b_t {
        (1, k as isize)
    } else {
        (n as isize, 1)
    };
    // SAFETY: the asserted lengths bound every index the strides reach.
    unsafe {
        gemm::gemm(
            m,
            n,
            k,
            dst.as_mut_ptr(),
            1,
            n as isize,
            false,
            a.as_ptr(),
            a_cs,
            a_rs,
            b.as_ptr(),
            b_cs,
            b_rs,
            1.0f32,
            1.0f32,
            false,
            false,
            false,
            parallelism(m, k, n),
        );
    }
}

/// The recurrent weights of one unroll, multiplied with `b` rows at every step: packed
/// once in panels ([`PackedF32`]) for the few rows of a trainer's batch, where gemm would
/// pack the 4 MB again at each of the T steps; with gemm above that.
enum Recurrent<'a> {
    Packed(PackedF32),
    /// Packed by the caller, for several unrolls (a rollout's one-step forwards).
    Prepacked(&'a PackedF32),
    Gemm {
        w: &'a [f32],
        k: usize,
        n: usize,
    },
}

impl<'a> Recurrent<'a> {
    /// `w` row-major `[k, n]`.
    fn new(w: &'a [f32], k: usize, n: usize, b: usize) -> Self {
        if b <= MAX_FEW_ROWS {
            Recurrent::Packed(PackedF32::pack(w, k, n, None))
        } else {
            Recurrent::Gemm { w, k, n }
        }
    }

    /// `y = x @ w` for row-major `x` `[b, k]`, `y` `[b, n]`.
    fn product(&self, x: &[f32], y: &mut [f32]) {
        match self {
            Recurrent::Packed(p) => p.matmul(x, x.len() / p.rows(), y),
            Recurrent::Prepacked(p) => p.matmul(x, x.len() / p.rows(), y),
            Recurrent::Gemm { w, k, n } => matmul_into(y, x, false, w, false, x.len() / k, *k, *n),
        }
    }
}

/// Row-major `[k, n]` to row-major `[n, k]`.
fn transpose(w: &[f32], k: usize, n: usize) -> Vec<f32> {
    let mut t = vec![0.0f32; k * n];
    t.par_chunks_mut(k).enumerate().for_each(|(j, row)| {
        for (i, v) in row.iter_mut().enumerate() {
            *v = w[i * n + j];
        }
    });
    t
}

/// The logistic function as burn flex computes it (so the gates equal the acting
/// path's for equal pre-activations).
fn logistic(x: f32) -> f32 {
    if x >= 0.0 {
        1.0 / (1.0 + (-x).exp())
    } else {
        let e = x.exp();
        e / (1.0 + e)
    }
}

/// What the forward leaves for the backward.
#[derive(Clone, Debug)]
struct Saved {
    /// `[H, 4H]`.
    w_hh: FlexTensor,
    /// `[B, H]` each.
    h0: Arc<Vec<f32>>,
    c0: Arc<Vec<f32>>,
    /// `[T B]`.
    keep: Arc<Vec<f32>>,
    /// Gate activations `[T B, 4H]`: sigmoid(i), sigmoid(f), tanh(g), sigmoid(o).
    gates: FlexTensor,
    /// The operation's output `[2 T B, H]`: hidden states, then cell states.
    out: FlexTensor,
    /// tanh of the cell states `[T B, H]`.
    tanh_c: FlexTensor,
    b: usize,
    hd: usize,
}

/// The forward pass on host slices; returns (output, gate activations, tanh of the cells).
fn forward_host(
    xp: &[f32],
    recurrent: &Recurrent<'_>,
    h0: &[f32],
    c0: &[f32],
    keep: &[f32],
    b: usize,
    hd: usize,
) -> (Vec<f32>, Vec<f32>, Vec<f32>) {
    let n = keep.len();
    let g4 = 4 * hd;
    assert!(n.is_multiple_of(b) && xp.len() == n * g4);
    assert!(h0.len() == b * hd && c0.len() == b * hd);
    let mut gates = xp.to_vec();
    let mut out = vec![0.0f32; 2 * n * hd];
    let mut tanh_c = vec![0.0f32; n * hd];
    let (mut h, mut c) = (h0.to_vec(), c0.to_vec());
    let mut hw = vec![0.0f32; b * g4];
    for t in 0..n / b {
        let rows = t * b..(t + 1) * b;
        for (r, k) in keep[rows.clone()].iter().enumerate() {
            h[r * hd..(r + 1) * hd].iter_mut().for_each(|v| *v *= k);
            c[r * hd..(r + 1) * hd].iter_mut().for_each(|v| *v *= k);
        }
        let g = &mut gates[rows.start * g4..rows.end * g4];
        recurrent.product(&h, &mut hw);
        let (hs, cs) = out.split_at_mut(n * hd);
        let hs = &mut hs[rows.start * hd..rows.end * hd];
        let cs = &mut cs[rows.start * hd..rows.end * hd];
        let tc = &mut tanh_c[rows.start * hd..rows.end * hd];
        g.par_chunks_mut(g4)
            .zip(hs.par_chunks_mut(hd))
            .zip(cs.par_chunks_mut(hd))
            .zip(tc.par_chunks_mut(hd))
            .zip(c.par_chunks(hd))
            .zip(hw.par_chunks(g4))
            .for_each(|(((((g, h), c), tc), c_prev), hw)| {
                g.iter_mut().zip(hw).for_each(|(g, hw)| *g += hw);
                let (gi, rest) = g.split_at_mut(hd);
                let (gf, rest) = rest.split_at_mut(hd);
                let (gg, go) = rest.split_at_mut(hd);
                for j in 0..hd {
                    let (i, f, gv, o) = (
                        logistic(gi[j]),
                        logistic(gf[j]),
                        gg[j].tanh(),
                        logistic(go[j]),
                    );
                    (gi[j], gf[j], gg[j], go[j]) = (i, f, gv, o);
                    let cv = f * c_prev[j] + i * gv;
                    let t = cv.tanh();
                    c[j] = cv;
                    tc[j] = t;
                    h[j] = o * t;
                }
            });
        h.copy_from_slice(hs);
        c.copy_from_slice(cs);
    }
    (out, gates, tanh_c)
}

/// Gradients of the inputs from the gradient of the output (`[2 T B, H]`).
struct Grads {
    xp: Vec<f32>,
    w_hh: Option<Vec<f32>>,
    h0: Vec<f32>,
    c0: Vec<f32>,
}

fn backward_host(s: &Saved, d_out: &[f32], want_w_hh: bool) -> Grads {
    let (b, hd) = (s.b, s.hd);
    let n = s.keep.len();
    let g4 = 4 * hd;
    assert_eq!(d_out.len(), 2 * n * hd);
    let (d_hs, d_cs) = d_out.split_at(n * hd);
    let out = host(&s.out);
    let (hs, cs) = out.split_at(n * hd);
    let (gates, tanh_c) = (host(&s.gates), host(&s.tanh_c));
    let mut d_pre = vec![0.0f32; n * g4];
    // The gradients of the (kept) state entering step t, carried back to step t - 1.
    let mut dh_next = vec![0.0f32; b * hd];
    let mut dc_next = vec![0.0f32; b * hd];
    let mut dh_prev = vec![0.0f32; b * hd];
    let w_hh_t = transpose(&host(&s.w_hh), hd, g4);
    let transposed = Recurrent::new(&w_hh_t, g4, hd, b);
    for t in (0..n / b).rev() {
        let rows = t * b..(t + 1) * b;
        // The cell state entering the step, before the reset (applied below as k * cp).
        let c_prev: &[f32] = if t == 0 {
            &s.c0
        } else {
            &cs[(rows.start - b) * hd..rows.start * hd]
        };
        let dp = &mut d_pre[rows.start * g4..rows.end * g4];
        dp.par_chunks_mut(g4)
            .zip(dc_next.par_chunks_mut(hd))
            .zip(dh_next.par_chunks(hd))
            .enumerate()
            .for_each(|(r, ((dp, dc_carry), dh_carry))| {
                let row = rows.start + r;
                let k = s.keep[row];
                let a = &gates[row * g4..(row + 1) * g4];
                let tc = &tanh_c[row * hd..(row + 1) * hd];
                let dh_o = &d_hs[row * hd..(row + 1) * hd];
                let dc_o = &d_cs[row * hd..(row + 1) * hd];
                let cp = &c_prev[r * hd..(r + 1) * hd];
                let (di, rest) = dp.split_at_mut(hd);
                let (df, rest) = rest.split_at_mut(hd);
                let (dg, do_) = rest.split_at_mut(hd);
                for j in 0..hd {
                    let (i, f, g, o) = (a[j], a[hd + j], a[2 * hd + j], a[3 * hd + j]);
                    let dh = dh_o[j] + dh_carry[j];
                    let dc = dc_o[j] + dc_carry[j] + dh * o * (1.0 - tc[j] * tc[j]);
                    let cpk = k * cp[j];
                    do_[j] = dh * tc[j] * o * (1.0 - o);
                    di[j] = dc * g * i * (1.0 - i);
                    dg[j] = dc * i * (1.0 - g * g);
                    df[j] = dc * cpk * f * (1.0 - f);
                    // Into the state before the reset: d c_{t-1} = keep * f * dc.
                    dc_carry[j] = k * f * dc;
                }
            });
        // d h~_{t-1} = dPre_t W_hh^T, then through the reset.
        transposed.product(dp, &mut dh_prev);
        for (r, k) in s.keep[rows].iter().enumerate() {
            for j in 0..hd {
                dh_next[r * hd + j] = k * dh_prev[r * hd + j];
            }
        }
    }
    // dW_hh = H~^T dPre, H~ the kept states entering each step.
    let w_hh = want_w_hh.then(|| {
        let mut h_in = vec![0.0f32; n * hd];
        for row in 0..n {
            let src = if row < b {
                &s.h0[row * hd..(row + 1) * hd]
            } else {
                &hs[(row - b) * hd..(row - b + 1) * hd]
            };
            let k = s.keep[row];
            for (d, v) in h_in[row * hd..(row + 1) * hd].iter_mut().zip(src) {
                *d = k * v;
            }
        }
        let mut dw = vec![0.0f32; hd * g4];
        matmul_into(&mut dw, &h_in, true, &d_pre, false, hd, n, g4);
        dw
    });
    Grads {
        xp: d_pre,
        w_hh,
        h0: dh_next,
        c0: dc_next,
    }
}

fn shapes(xp: &FlexTensor, h0: &FlexTensor) -> (usize, usize, usize) {
    let (xs, hs) = (xp.layout().shape(), h0.layout().shape());
    (xs[0], hs[0], hs[1])
}

impl LstmBackend for Flex {
    fn lstm_unroll(
        xp: FlexTensor,
        w_hh: FlexTensor,
        h0: FlexTensor,
        c0: FlexTensor,
        keep: FlexTensor,
    ) -> FlexTensor {
        let (n, b, hd) = shapes(&xp, &h0);
        let w = host(&w_hh);
        let (out, _, _) = forward_host(
            &host(&xp),
            &Recurrent::new(&w, hd, 4 * hd, b),
            &host(&h0),
            &host(&c0),
            &host(&keep),
            b,
            hd,
        );
        flex(out, [2 * n, hd])
    }

    fn matmul_known(x: FlexTensor, w: FlexTensor, y: FlexTensor) -> FlexTensor {
        debug_check_product(&x, &w, &y);
        y
    }

    fn lstm_unroll_known(
        xp: FlexTensor,
        w_hh: FlexTensor,
        h0: FlexTensor,
        c0: FlexTensor,
        keep: FlexTensor,
        gates: FlexTensor,
        states: FlexTensor,
        tanh_c: FlexTensor,
    ) -> FlexTensor {
        debug_check_unroll(&xp, &w_hh, &h0, &c0, &keep, &gates, &states, &tanh_c);
        states
    }
}

/// `[rows, cols]` of a 2-D flex tensor.
fn dims2(t: &FlexTensor) -> (usize, usize) {
    let s = t.layout().shape();
    assert_eq!(s.num_dims(), 2, "expected a 2-D tensor");
    (s[0], s[1])
}

/// The first element where `got` and `want` differ by more than the rounding of
/// differently ordered f32 sums (non-finite values match non-finite ones: weights that
/// went non-finite are the trainer's to report).
fn near(got: &[f32], want: &[f32]) -> Option<(usize, f32, f32)> {
    assert_eq!(got.len(), want.len(), "lengths differ");
    got.iter()
        .zip(want)
        .enumerate()
        .find(|(_, (g, w))| match (g.is_finite(), w.is_finite()) {
            (true, true) => (*g - *w).abs() > 1e-3 * (1.0 + w.abs()),
            (a, b) => a != b,
        })
        .map(|(i, (g, w))| (i, *g, *w))
}

/// In debug builds: panics unless `y` is `x @ w` (a known value that is not what it
/// stands for would give silently wrong gradients).
fn debug_check_product(x: &FlexTensor, w: &FlexTensor, y: &FlexTensor) {
    if !cfg!(debug_assertions) {
        return;
    }
    let ((m, k), (k2, n)) = (dims2(x), dims2(w));
    assert_eq!(k, k2, "x and w do not multiply");
    assert_eq!(dims2(y), (m, n), "the known product has the wrong shape");
    let mut want = vec![0.0f32; m * n];
    matmul_into(&mut want, &host(x), false, &host(w), false, m, k, n);
    if let Some((i, g, e)) = near(&host(y), &want) {
        panic!("the known product is not x @ w: element {i} is {g}, the product gives {e}");
    }
}

/// In debug builds: panics unless `gates`, `states` and `tanh_c` are what
/// [`LstmBackend::lstm_unroll`] computes from the inputs.
#[allow(clippy::too_many_arguments)]
fn debug_check_unroll(
    xp: &FlexTensor,
    w_hh: &FlexTensor,
    h0: &FlexTensor,
    c0: &FlexTensor,
    keep: &FlexTensor,
    gates: &FlexTensor,
    states: &FlexTensor,
    tanh_c: &FlexTensor,
) {
    if !cfg!(debug_assertions) {
        return;
    }
    let (_, b, hd) = shapes(xp, h0);
    let w = host(w_hh);
    let (out, g, tc) = forward_host(
        &host(xp),
        &Recurrent::new(&w, hd, 4 * hd, b),
        &host(h0),
        &host(c0),
        &host(keep),
        b,
        hd,
    );
    for (name, got, want) in [
        ("states", host(states), out),
        ("gates", host(gates), g),
        ("tanh of the cells", host(tanh_c), tc),
    ] {
        if let Some((i, gv, e)) = near(&got, &want) {
            panic!("the known LSTM {name} are not the unroll's: element {i} is {gv}, the unroll gives {e}");
        }
    }
}

/// What the backward of [`LstmBackend::matmul_known`] needs: `x` and `w`.
#[derive(Debug)]
struct MatmulKnownBackward;

impl Backward<Flex, 2> for MatmulKnownBackward {
    type State = (FlexTensor, FlexTensor);

    fn backward(self, ops: Ops<Self::State, 2>, grads: &mut Gradients, _: &mut Checkpointer) {
        let [n_x, n_w] = ops.parents;
        let g = grads.consume::<Flex>(&ops.node);
        let (x, w) = &ops.state;
        let ((m, k), (_, n)) = (dims2(x), dims2(w));
        let g = host(&g);
        if let Some(node) = n_x {
            // dx = g w^T
            let mut dx = vec![0.0f32; m * k];
            matmul_into(&mut dx, &g, false, &host(w), true, m, n, k);
            grads.register::<Flex>(node.id, flex(dx, [m, k]));
        }
        if let Some(node) = n_w {
            // dw = x^T g
            let mut dw = vec![0.0f32; k * n];
            matmul_into(&mut dw, &host(x), true, &g, false, k, m, n);
            grads.register::<Flex>(node.id, flex(dw, [k, n]));
        }
    }
}

#[derive(Debug)]
struct LstmUnrollBackward;

impl Backward<Flex, 4> for LstmUnrollBackward {
    type State = Saved;

    fn backward(self, ops: Ops<Saved, 4>, grads: &mut Gradients, _: &mut Checkpointer) {
        let [n_xp, n_w_hh, n_h0, n_c0] = ops.parents;
        let d_out = grads.consume::<Flex>(&ops.node);
        let s = &ops.state;
        let n = s.keep.len();
        let g = backward_host(s, &host(&d_out), n_w_hh.is_some());
        if let Some(node) = n_xp {
            grads.register::<Flex>(node.id, flex(g.xp, [n, 4 * s.hd]));
        }
        if let (Some(node), Some(dw)) = (n_w_hh, g.w_hh) {
            grads.register::<Flex>(node.id, flex(dw, [s.hd, 4 * s.hd]));
        }
        if let Some(node) = n_h0 {
            grads.register::<Flex>(node.id, flex(g.h0, [s.b, s.hd]));
        }
        if let Some(node) = n_c0 {
            grads.register::<Flex>(node.id, flex(g.c0, [s.b, s.hd]));
        }
    }
}

impl<C: CheckpointStrategy> LstmBackend for Autodiff<Flex, C> {
    fn lstm_unroll(
        xp: FloatTensor<Self>,
        w_hh: FloatTensor<Self>,
        h0: FloatTensor<Self>,
        c0: FloatTensor<Self>,
        keep: FloatTensor<Self>,
    ) -> FloatTensor<Self> {
        let (n, b, hd) = shapes(xp.primitive(), h0.primitive());
        let prep = LstmUnrollBackward
            .prepare::<C>([xp.node(), w_hh.node(), h0.node(), c0.node()])
            .compute_bound()
            .stateful();
        let (h0v, c0v) = (
            host(h0.primitive()).into_owned(),
            host(c0.primitive()).into_owned(),
        );
        let keepv = host(keep.primitive()).into_owned();
        let w = host(w_hh.primitive());
        let (out, gates, tanh_c) = forward_host(
            &host(xp.primitive()),
            &Recurrent::new(&w, hd, 4 * hd, b),
            &h0v,
            &c0v,
            &keepv,
            b,
            hd,
        );
        let out = flex(out, [2 * n, hd]);
        match prep {
            OpsKind::Tracked(prep) => {
                let saved = Saved {
                    w_hh: w_hh.primitive().clone(),
                    h0: Arc::new(h0v),
                    c0: Arc::new(c0v),
                    keep: Arc::new(keepv),
                    gates: flex(gates, [n, 4 * hd]),
                    out: out.clone(),
                    tanh_c: flex(tanh_c, [n, hd]),
                    b,
                    hd,
                };
                prep.finish(saved, out)
            }
            OpsKind::UnTracked(prep) => prep.finish(out),
        }
    }

    fn matmul_known(
        x: FloatTensor<Self>,
        w: FloatTensor<Self>,
        y: FloatTensor<Self>,
    ) -> FloatTensor<Self> {
        debug_check_product(x.primitive(), w.primitive(), y.primitive());
        let y = y.primitive().clone();
        match MatmulKnownBackward
            .prepare::<C>([x.node(), w.node()])
            .compute_bound()
            .stateful()
        {
            OpsKind::Tracked(prep) => {
                prep.finish((x.primitive().clone(), w.primitive().clone()), y)
            }
            OpsKind::UnTracked(prep) => prep.finish(y),
        }
    }

    fn lstm_unroll_known(
        xp: FloatTensor<Self>,
        w_hh: FloatTensor<Self>,
        h0: FloatTensor<Self>,
        c0: FloatTensor<Self>,
        keep: FloatTensor<Self>,
        gates: FloatTensor<Self>,
        states: FloatTensor<Self>,
        tanh_c: FloatTensor<Self>,
    ) -> FloatTensor<Self> {
        debug_check_unroll(
            xp.primitive(),
            w_hh.primitive(),
            h0.primitive(),
            c0.primitive(),
            keep.primitive(),
            gates.primitive(),
            states.primitive(),
            tanh_c.primitive(),
        );
        let (_, b, hd) = shapes(xp.primitive(), h0.primitive());
        let out = states.primitive().clone();
        match LstmUnrollBackward
            .prepare::<C>([xp.node(), w_hh.node(), h0.node(), c0.node()])
            .compute_bound()
            .stateful()
        {
            OpsKind::Tracked(prep) => {
                let saved = Saved {
                    w_hh: w_hh.primitive().clone(),
                    h0: Arc::new(host(h0.primitive()).into_owned()),
                    c0: Arc::new(host(c0.primitive()).into_owned()),
                    keep: Arc::new(host(keep.primitive()).into_owned()),
                    gates: gates.primitive().clone(),
                    out: out.clone(),
                    tanh_c: tanh_c.primitive().clone(),
                    b,
                    hd,
                };
                prep.finish(saved, out)
            }
            OpsKind::UnTracked(prep) => prep.finish(out),
        }
    }
}

#[cfg(test)]
mod tests;
