//! Products for acting with pre-packed weights: batch-1 products with the weight matrix
//! kept in f16 ([`PackedF16`]), and products of a few rows in f32 ([`PackedF32`]).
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

/// Output columns per panel of [`PackedF32`] (two 8-lane registers).
pub const ROWS_PANEL: usize = 16;

/// Rows of `x` multiplied together against one panel (12 accumulators, two weight
/// registers and one broadcast: 15 of the 16 AVX2 registers).
const ROW_BLOCK: usize = 6;

/// The most rows [`PackedF32::matmul`] is used for: at 32 rows it already gains little
/// for SAVN's policy (`navmem bench acting`), and above that it is not measured.
pub const MAX_FEW_ROWS: usize = 32;

/// Whether `m` rows take the [`PackedF32`] product (2 to [`MAX_FEW_ROWS`]; one row takes
/// the batch-1 paths).
pub fn is_few_rows(m: usize) -> bool {
    (2..=MAX_FEW_ROWS).contains(&m)
}

/// A `[k, n]` f32 matrix (`x @ W` layout) packed in panels of [`ROWS_PANEL`] columns for
/// products of a few rows: the batched acting steps of a trainer's rollout.
///
/// Why: with 16 rows gemm multiplies the row-major weights in place, broadcasting six
/// columns' values of one row after the other, so it walks the 25.7 MB of the LSTM's
/// input weights with an 8 KB stride and waits on memory (docs/performance.md). A
/// panel here is one contiguous block that stays in L2 while every row block of `x` is
/// multiplied with it. Each output is one fused multiply-add chain over k in order, on
/// every path and at any thread count, so results do not depend on either.
pub struct PackedF32 {
    k: usize,
    n: usize,
    /// Panel p: rows 0..k of columns p * ROWS_PANEL.. (zero past n).
    data: Vec<f32>,
}

impl std::fmt::Debug for PackedF32 {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "PackedF32 [{} x {}]", self.k, self.n)
    }
}

impl PackedF32 {
    /// Pack row-major `w` of `k` rows and `n` columns (the panels in parallel), into the
    /// buffer of `old` (a previous packing) if given: a rollout packs 25 MB per update,
    /// and fresh pages cost a fault each on first touch.
    pub fn pack(w: &[f32], k: usize, n: usize, old: Option<PackedF32>) -> Self {
        use rayon::prelude::*;
        assert_eq!(w.len(), k * n, "weights are not k x n");
        // Panels in groups of eight per task: a task reads each source row's eight panels
        // as one 512-byte run, where a task per panel would walk all k rows (one page
        // each for the LSTM's weights) for 64 bytes of every row.
        const GROUP: usize = 8;
        let panels = n.div_ceil(ROWS_PANEL);
        let mut data = old.map(|o| o.data).unwrap_or_default();
        data.resize(panels * k * ROWS_PANEL, 0.0);
        let block = k * ROWS_PANEL;
        data.par_chunks_mut(GROUP * block)
            .enumerate()
            .for_each(|(group, panels)| {
                for r in 0..k {
                    let row = &w[r * n..(r + 1) * n];
                    for (g, panel) in panels.chunks_exact_mut(block).enumerate() {
                        let c0 = (group * GROUP + g) * ROWS_PANEL;
                        let width = ROWS_PANEL.min(n - c0);
                        let dst = &mut panel[r * ROWS_PANEL..(r + 1) * ROWS_PANEL];
                        dst[..width].copy_from_slice(&row[c0..c0 + width]);
                        dst[width..].fill(0.0);
                    }
                }
            });
        PackedF32 { k, n, data }
    }

    /// Rows k of the packed matrix (the input length).
    pub fn rows(&self) -> usize {
        self.k
    }

    /// Columns n of the packed matrix (the output length).
    pub fn cols(&self) -> usize {
        self.n
    }

    /// `x @ W` for `m` rows `x` (row-major `[m, k]`) into `y` (row-major `[m, n]`,
    /// overwritten); the panels are shared out over rayon's threads.
    pub fn matmul(&self, x: &[f32], m: usize, y: &mut [f32]) {
        use rayon::prelude::*;
        assert_eq!(x.len(), m * self.k, "input is not m x k");
        assert_eq!(y.len(), m * self.n, "output is not m x n");
        let (k, n) = (self.k, self.n);
        let block = k * ROWS_PANEL;
        // Each panel's [m, ROWS_PANEL] outputs, then copied into their columns of y.
        let mut out = vec![0f32; self.data.len() / k * m];
        out.par_chunks_mut(m * ROWS_PANEL)
            .zip(self.data.par_chunks(block))
            .for_each(|(o, panel)| {
                for r0 in (0..m).step_by(ROW_BLOCK) {
                    let rows = ROW_BLOCK.min(m - r0);
                    rows_product(
                        &x[r0 * k..(r0 + rows) * k],
                        k,
                        panel,
                        &mut o[r0 * ROWS_PANEL..(r0 + rows) * ROWS_PANEL],
                    );
                }
            });
        for (p, o) in out.chunks_exact(m * ROWS_PANEL).enumerate() {
            let c0 = p * ROWS_PANEL;
            let width = ROWS_PANEL.min(n - c0);
            for r in 0..m {
                y[r * n + c0..r * n + c0 + width]
                    .copy_from_slice(&o[r * ROWS_PANEL..r * ROWS_PANEL + width]);
            }
        }
    }
}

/// `out[r][j] = sum_kk x[r][kk] * panel[kk][j]` for the rows of `x` (at most
/// [`ROW_BLOCK`], each `k` long), one fused multiply-add per term in the order of kk.
fn rows_product(x: &[f32], k: usize, panel: &[f32], out: &mut [f32]) {
    let rows = x.len() / k;
    debug_assert!(rows <= ROW_BLOCK && out.len() == rows * ROWS_PANEL);
    #[cfg(target_arch = "x86_64")]
    if std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma") {
        // SAFETY: the features the functions enable were detected just above; the
        // slices' lengths are checked by the callers' asserts and the debug_assert.
        unsafe {
            match rows {
                1 => rows_product_avx2::<1>(x, k, panel, out),
                2 => rows_product_avx2::<2>(x, k, panel, out),
                3 => rows_product_avx2::<3>(x, k, panel, out),
                4 => rows_product_avx2::<4>(x, k, panel, out),
                5 => rows_product_avx2::<5>(x, k, panel, out),
                _ => rows_product_avx2::<6>(x, k, panel, out),
            }
        }
        return;
    }
    rows_product_portable(x, k, panel, out);
}

/// The same in plain Rust (`mul_add` rounds as the FMA instruction does).
fn rows_product_portable(x: &[f32], k: usize, panel: &[f32], out: &mut [f32]) {
    for (xr, o) in x.chunks_exact(k).zip(out.chunks_exact_mut(ROWS_PANEL)) {
        let mut acc = [0f32; ROWS_PANEL];
        for (kk, &xv) in xr.iter().enumerate() {
            let w = &panel[kk * ROWS_PANEL..(kk + 1) * ROWS_PANEL];
            for (a, &wv) in acc.iter_mut().zip(w) {
                *a = xv.mul_add(wv, *a);
            }
        }
        o.copy_from_slice(&acc);
    }
}

/// `R` rows against one panel: two 8-lane accumulators per row.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn rows_product_avx2<const R: usize>(x: &[f32], k: usize, panel: &[f32], out: &mut [f32]) {
    use std::arch::x86_64::*;
    debug_assert!(x.len() == R * k && panel.len() == k * ROWS_PANEL);
    let mut acc = [[_mm256_setzero_ps(); 2]; R];
    let (xp, wp) = (x.as_ptr(), panel.as_ptr());
    for kk in 0..k {
        let w0 = _mm256_loadu_ps(wp.add(kk * ROWS_PANEL));
        let w1 = _mm256_loadu_ps(wp.add(kk * ROWS_PANEL + 8));
        for (r, acc_r) in acc.iter_mut().enumerate() {
            let b = _mm256_set1_ps(*xp.add(r * k + kk));
            acc_r[0] = _mm256_fmadd_ps(b, w0, acc_r[0]);
            acc_r[1] = _mm256_fmadd_ps(b, w1, acc_r[1]);
        }
    }
    for (r, acc_r) in acc.iter().enumerate() {
        _mm256_storeu_ps(out.as_mut_ptr().add(r * ROWS_PANEL), acc_r[0]);
        _mm256_storeu_ps(out.as_mut_ptr().add(r * ROWS_PANEL + 8), acc_r[1]);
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

    #[test]
    fn few_row_products_are_one_fma_chain_per_output() {
        // n not a multiple of the panel (and, at 149, more panels than a packing group),
        // rows not a multiple of the row block.
        for n in [37, 149] {
            few_row_products_for(53, n);
        }
    }

    fn few_row_products_for(k: usize, n: usize) {
        let w: Vec<f32> = (0..k * n)
            .map(|i| ((i * 7919) % 263) as f32 / 263.0 - 0.5)
            .collect();
        let packed = PackedF32::pack(&w, k, n, None);
        // Packed into the buffer of another matrix's packing: the same.
        let other = PackedF32::pack(&vec![7.0; 5 * 300], 5, 300, None);
        assert_eq!(PackedF32::pack(&w, k, n, Some(other)).data, packed.data);
        for m in [1, 2, 6, 7, 16, 32] {
            let x: Vec<f32> = (0..m * k)
                .map(|i| ((i * 31) % 23) as f32 / 7.0 - 1.5)
                .collect();
            let mut y = vec![f32::NAN; m * n];
            packed.matmul(&x, m, &mut y);
            for r in 0..m {
                for c in 0..n {
                    let want = (0..k).fold(0f32, |a, kk| x[r * k + kk].mul_add(w[kk * n + c], a));
                    assert_eq!(
                        y[r * n + c].to_bits(),
                        want.to_bits(),
                        "m {m} row {r} col {c}"
                    );
                }
            }
        }
    }
}
