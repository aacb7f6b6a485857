//! Adam / AMSGrad in one pass over each parameter.
//!
//! burn's `Adam` updates a parameter with about a dozen element-wise tensor operations
//! (two moment updates, the square, the running max, sqrt, divide, scale, subtract), each
//! a full pass over the 7.5M parameters of the SAVN network; on 2 cores that was ~85 ms of
//! a ~360 ms update (`examples/bench_train.rs`). This optimizer computes the same formula
//! in one loop over (parameter, gradient, m, v, v_max), split across rayon threads, on the
//! tensors' own buffers (burn flex hands a uniquely owned tensor's buffer over without a
//! copy). Its state is burn's `AdamState`, so optimizer records and resumed runs are the
//! same as with `burn::optim::Adam`; tensors that are not f32 take burn's Adam.

use burn::optim::{
    AdamConfig, AdamState, AdaptiveMomentumState, LearningRate, Optimizer as BurnOptimizer,
};
use burn::tensor::{DType, Device, Tensor, TensorData};
use rayon::prelude::*;

/// Elements per rayon task: large enough that scheduling costs nothing against the memory
/// traffic, small enough that the big tensors (the LSTM's 4x512x(64+512)) split evenly.
const CHUNK: usize = 1 << 15;

/// Adam with burn's formula and hyperparameters (bias correction folded into the step as
/// burn does), AMSGrad optional.
#[derive(Clone)]
pub struct FusedAdam {
    beta_1: f32,
    beta_2: f32,
    epsilon: f32,
    amsgrad: bool,
    /// For non-f32 parameters.
    fallback: burn::optim::Adam,
}

impl FusedAdam {
    /// Adam with these hyperparameters (AMSGrad when `amsgrad`).
    pub fn new(beta_1: f32, beta_2: f32, epsilon: f32, amsgrad: bool) -> Self {
        let fallback = AdamConfig::new()
            .with_beta_1(beta_1)
            .with_beta_2(beta_2)
            .with_epsilon(epsilon)
            .with_amsgrad(amsgrad)
            .build();
        FusedAdam {
            beta_1,
            beta_2,
            epsilon,
            amsgrad,
            fallback,
        }
    }
}

fn f32_data<const D: usize>(t: Tensor<D>) -> TensorData {
    t.into_data()
}

fn slice_mut(d: &mut TensorData) -> &mut [f32] {
    d.as_mut_slice::<f32>().expect("f32 checked by the caller")
}

impl BurnOptimizer for FusedAdam {
    type State<const D: usize> = AdamState<D>;

    fn step<const D: usize>(
        &self,
        lr: LearningRate,
        tensor: Tensor<D>,
        grad: Tensor<D>,
        state: Option<Self::State<D>>,
    ) -> (Tensor<D>, Option<Self::State<D>>) {
        let all_f32 = tensor.dtype() == DType::F32
            && grad.dtype() == DType::F32
            && state.as_ref().is_none_or(|s| {
                s.momentum.moment_1.dtype() == DType::F32
                    && s.momentum.moment_2.dtype() == DType::F32
                    && s.momentum
                        .max_moment_2
                        .as_ref()
                        .is_none_or(|t| t.dtype() == DType::F32)
            });
        if !all_f32 {
            return self.fallback.step(lr, tensor, grad, state);
        }
        let device: Device = tensor.device();
        let shape = tensor.shape();
        let n = shape.num_elements();
        let mut p = f32_data(tensor);
        let g = f32_data(grad);
        let zeros = || TensorData::zeros::<f32, _>(shape.clone());
        let (time, mut m, mut v, vmax) = match state {
            Some(s) => {
                let s = s.momentum;
                (
                    s.time,
                    f32_data(s.moment_1),
                    f32_data(s.moment_2),
                    s.max_moment_2.map(f32_data),
                )
            }
            None => (0, zeros(), zeros(), None),
        };
        // A missing running max starts at 0: max(0, v) = v, burn's first AMSGrad step.
        let mut vmax = if self.amsgrad {
            Some(vmax.unwrap_or_else(zeros))
        } else {
            None
        };

        let time = time + 1;
        let (b1, b2) = (self.beta_1, self.beta_2);
        let bias2_sqrt = (1.0 - b2.powi(time as i32)).sqrt();
        let factor = bias2_sqrt / (1.0 - b1.powi(time as i32));
        let eps = self.epsilon * bias2_sqrt;
        let lr = lr as f32;
        {
            let (ps, gs) = (slice_mut(&mut p), g.as_slice::<f32>().expect("f32"));
            let (ms, vs) = (slice_mut(&mut m), slice_mut(&mut v));
            debug_assert!(ps.len() == n && gs.len() == n && ms.len() == n && vs.len() == n);
            let kernel =
                |p: &mut [f32], g: &[f32], m: &mut [f32], v: &mut [f32], vm: &mut [f32]| {
                    for i in 0..p.len() {
                        let gi = g[i];
                        let mi = m[i] * b1 + gi * (1.0 - b1);
                        let vi = v[i] * b2 + gi * gi * (1.0 - b2);
                        m[i] = mi;
                        v[i] = vi;
                        let d = if vm.is_empty() {
                            vi
                        } else {
                            let x = vm[i].max(vi);
                            vm[i] = x;
                            x
                        };
                        p[i] -= mi * factor / (d.sqrt() + eps) * lr;
                    }
                };
            match vmax.as_mut() {
                Some(vm) => {
                    let vm = slice_mut(vm);
                    if n < CHUNK {
                        kernel(ps, gs, ms, vs, vm);
                    } else {
                        ps.par_chunks_mut(CHUNK)
                            .zip(gs.par_chunks(CHUNK))
                            .zip(ms.par_chunks_mut(CHUNK))
                            .zip(vs.par_chunks_mut(CHUNK))
                            .zip(vm.par_chunks_mut(CHUNK))
                            .for_each(|((((p, g), m), v), vm)| kernel(p, g, m, v, vm));
                    }
                }
                None => {
                    if n < CHUNK {
                        kernel(ps, gs, ms, vs, &mut []);
                    } else {
                        ps.par_chunks_mut(CHUNK)
                            .zip(gs.par_chunks(CHUNK))
                            .zip(ms.par_chunks_mut(CHUNK))
                            .zip(vs.par_chunks_mut(CHUNK))
                            .for_each(|(((p, g), m), v)| kernel(p, g, m, v, &mut []));
                    }
                }
            }
        }
        let t = |d: TensorData| Tensor::<D>::from_data(d, (&device, DType::F32));
        let mut momentum = AdaptiveMomentumState::new(time, t(m), t(v));
        momentum.max_moment_2 = vmax.map(t);
        (t(p), Some(AdamState::new(momentum)))
    }

    fn to_device<const D: usize>(state: Self::State<D>, device: &Device) -> Self::State<D> {
        <burn::optim::Adam as BurnOptimizer>::to_device(state, device)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::nn::{Linear, LinearConfig};
    use burn::optim::{GradientsParams, ModuleOptimizer};

    fn weights(l: &Linear) -> Vec<f32> {
        l.weight.val().into_data().try_to_vec::<f32>().unwrap()
    }

    /// The fused step and burn's Adam follow the same trajectory, with and without
    /// AMSGrad, over enough steps that the bias correction and the running max matter;
    /// the weight (75,000 values) takes the parallel path, the bias the serial one.
    #[test]
    fn matches_burns_adam_step_for_step() {
        let device = navmem_nn::Device::flex().autodiff();
        for amsgrad in [true, false] {
            let start = LinearConfig::new(300, 250).init(&device);
            let w0 = weights(&start);
            let (mut a, mut b) = (start.clone(), start);
            let mut burn_adam = AdamConfig::new()
                .with_beta_1(0.9)
                .with_beta_2(0.999)
                .with_epsilon(1e-3)
                .with_amsgrad(amsgrad)
                .init();
            let mut fused = ModuleOptimizer::from(FusedAdam::new(0.9, 0.999, 1e-3, amsgrad));
            for i in 0..25 {
                // Gradients whose sign and size change, so v's running max matters.
                let scale = if i % 5 == 0 {
                    3.0
                } else {
                    0.2 * (i as f32 - 12.0)
                };
                let x = Tensor::<2>::ones([4, 300], &device).mul_scalar(scale);
                let ga = GradientsParams::from_grads(a.forward(x.clone()).sum().backward(), &a);
                let gb = GradientsParams::from_grads(b.forward(x).sum().backward(), &b);
                a = burn_adam.step(1e-2, a, ga);
                b = fused.step(1e-2, b, gb);
            }
            let (wa, wb) = (weights(&a), weights(&b));
            let diff = |x: &[f32], y: &[f32]| {
                x.iter()
                    .zip(y)
                    .map(|(p, q)| (p - q).abs())
                    .fold(0.0f32, f32::max)
            };
            assert!(diff(&wa, &w0) > 0.01, "the weights moved");
            assert!(
                diff(&wa, &wb) < 1e-5,
                "amsgrad {amsgrad}: {}",
                diff(&wa, &wb)
            );
            let bias = |l: &Linear| {
                l.bias
                    .as_ref()
                    .unwrap()
                    .val()
                    .into_data()
                    .try_to_vec::<f32>()
                    .unwrap()
            };
            assert!(diff(&bias(&a), &bias(&b)) < 1e-5);
        }
    }
}
