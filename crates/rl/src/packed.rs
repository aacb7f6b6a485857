//! Batch-1 products for acting, with the weight matrix kept in f16.
//!
//! Why: one acting step of the SAVN policy multiplies one row by the LSTM's input and
//! recurrent weights (3136 x 2048 and 512 x 2048: 30 MB in f32, far above a
//! desktop CPU's last-level cache), so it streams every weight from memory once and memory bandwidth, not
//! arithmetic, sets its time. Kept in f16 the same weights are half the bytes. The
//! checkpoints are stored in f16 (weights/), so for them the f16 copy is exact and only
//! the order of the f32 sums changes; for f32 weights (a policy in training) it rounds
//! each weight to f16 (relative error below 2^-11), which is why only frozen policies
//! (the evaluated agents) use it.
//!
//! Layout: the output columns in panels of [`PANEL`]; a panel stores its columns of rows
//! 0..k one row after the other, so one panel's product reads one contiguous block.

use half::f16;

/// Output columns per panel (four 8-lane registers).
pub const PANEL: usize = 32;

/// A `[k, n]` matrix (`x @ W` layout) in f16, packed for one-row products.
pub struct PackedF16 {
    k: usize,
    n: usize,
    /// Panel p: rows 0..k of columns p * PANEL.. (zero past n), f16 bits.
    data: Vec<u16>,
}

impl std::fmt::Debug for PackedF16 {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "PackedF16 [{} x {}]", self.k, self.n)
    }
}

impl PackedF16 {
    /// Pack row-major `w` of `k` rows and `n` columns.
    pub fn pack(w: &[f32], k: usize, n: usize) -> Self {
        assert_eq!(w.len(), k * n, "weights are not k x n");
        let panels = n.div_ceil(PANEL);
        let mut data = vec![0u16; panels * k * PANEL];
        for p in 0..panels {
            let cols = (p * PANEL)..((p + 1) * PANEL).min(n);
            for r in 0..k {
                let dst = &mut data[(p * k + r) * PANEL..];
                for (j, c) in cols.clone().enumerate() {
                    dst[j] = f16::from_f32(w[r * n + c]).to_bits();
                }
            }
        }
        PackedF16 { k, n, data }
    }

    /// Rows k of the packed matrix (the input length).
    pub fn rows(&self) -> usize {
        self.k
    }
    /// Columns n of the packed matrix (the output length).
    pub fn cols(&self) -> usize {
        self.n
    }

    /// `x @ W` for one row `x` of length k, into `y` of length n (overwritten). The panels
    /// are split in two halves on two rayon threads; each output is summed the same way
    /// at any thread count, so results do not depend on it.
    pub fn gemv(&self, x: &[f32], y: &mut [f32]) {
        assert_eq!(x.len(), self.k, "input length");
        assert_eq!(y.len(), self.n, "output length");
        let panels = self.n.div_ceil(PANEL);
        let mid = panels / 2;
        let (ya, yb) = y.split_at_mut((mid * PANEL).min(self.n));
        rayon::join(|| self.panels(x, 0, ya), || self.panels(x, mid, yb));
    }

    /// Outputs of the panels from `first` on, into `y` (its length says how many).
    fn panels(&self, x: &[f32], first: usize, y: &mut [f32]) {
        let block = self.k * PANEL;
        for (i, out) in y.chunks_mut(PANEL).enumerate() {
            let p = first + i;
            let mut acc = [0f32; PANEL];
            panel_product(x, &self.data[p * block..(p + 1) * block], &mut acc);
            out.copy_from_slice(&acc[..out.len()]);
        }
    }
}

/// `acc[j] = sum_r x[r] * panel[r][j]`.
fn panel_product(x: &[f32], panel: &[u16], acc: &mut [f32; PANEL]) {
    #[cfg(target_arch = "x86_64")]
    if std::is_x86_feature_detected!("avx2")
        && std::is_x86_feature_detected!("fma")
        && std::is_x86_feature_detected!("f16c")
    {
        // SAFETY: the features the function enables were detected just above.
        unsafe { panel_product_avx2(x, panel, acc) };
        return;
    }
    for (r, &xv) in x.iter().enumerate() {
        let row = &panel[r * PANEL..(r + 1) * PANEL];
        for (a, &w) in acc.iter_mut().zip(row) {
            *a = xv.mul_add(f16::from_bits(w).to_f32(), *a);
        }
    }
}

/// The same with F16C conversions and FMAs, four 8-lane accumulators (one cache line of
/// weights per row).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma,f16c")]
unsafe fn panel_product_avx2(x: &[f32], panel: &[u16], acc: &mut [f32; PANEL]) {
    use std::arch::x86_64::*;
    debug_assert_eq!(panel.len(), x.len() * PANEL);
    let mut a = [_mm256_setzero_ps(); 4];
    let p = panel.as_ptr();
    for (r, &xv) in x.iter().enumerate() {
        let xv = _mm256_set1_ps(xv);
        let row = p.add(r * PANEL);
        for (q, acc_q) in a.iter_mut().enumerate() {
            let w = _mm256_cvtph_ps(_mm_loadu_si128(row.add(8 * q) as *const __m128i));
            *acc_q = _mm256_fmadd_ps(xv, w, *acc_q);
        }
    }
    for (q, acc_q) in a.iter().enumerate() {
        _mm256_storeu_ps(acc.as_mut_ptr().add(8 * q), *acc_q);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_packed_product_equals_the_f32_one_of_the_rounded_weights() {
        // n not a multiple of the panel, k odd: padding and a short last panel.
        let (k, n) = (37, 70);
        let w: Vec<f32> = (0..k * n)
            .map(|i| ((i * 7919) % 263) as f32 / 263.0 - 0.5)
            .collect();
        let x: Vec<f32> = (0..k).map(|i| (i % 11) as f32 - 5.0).collect();
        let packed = PackedF16::pack(&w, k, n);
        let mut y = vec![f32::NAN; n];
        packed.gemv(&x, &mut y);
        for (c, &got) in y.iter().enumerate() {
            let want: f32 = (0..k)
                .map(|r| x[r] * f16::from_f32(w[r * n + c]).to_f32())
                .sum();
            assert!(
                (got - want).abs() <= 1e-4 * want.abs().max(1.0),
                "{c}: {got} vs {want}"
            );
        }
    }

    #[test]
    fn f16_weights_are_kept_exactly() {
        let w: Vec<f32> = [0.5f32, -1.25, 3.0e-3, 7.0]
            .iter()
            .map(|&v| f16::from_f32(v).to_f32())
            .collect();
        let packed = PackedF16::pack(&w, 2, 2);
        let mut y = vec![0.0; 2];
        packed.gemv(&[1.0, 0.0], &mut y);
        assert_eq!(y, vec![w[0], w[1]]);
        packed.gemv(&[0.0, 1.0], &mut y);
        assert_eq!(y, vec![w[2], w[3]]);
    }
}
