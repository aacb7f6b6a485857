//! Rank-based ROC-AUC and nearest-neighbour helpers.

/// ROC-AUC of `scores` for binary `labels` (Mann-Whitney U with average ranks for ties);
/// `None` without both positives and negatives.
pub fn roc_auc(scores: &[f32], labels: &[bool]) -> Option<f64> {
    assert_eq!(scores.len(), labels.len());
    let n = scores.len();
    let pos = labels.iter().filter(|&&l| l).count();
    let neg = n - pos;
    if pos == 0 || neg == 0 {
        return None;
    }
    let mut idx: Vec<usize> = (0..n).collect();
    idx.sort_by(|&a, &b| scores[a].total_cmp(&scores[b]));
    let mut rank_sum_pos = 0.0f64;
    let mut i = 0;
    while i < n {
        let mut j = i;
        while j + 1 < n && scores[idx[j + 1]] == scores[idx[i]] {
            j += 1;
        }
        // Ranks i+1..=j+1 share their average.
        let avg = (i + j + 2) as f64 / 2.0;
        for &k in &idx[i..=j] {
            if labels[k] {
                rank_sum_pos += avg;
            }
        }
        i = j + 1;
    }
    let p = pos as f64;
    Some((rank_sum_pos - p * (p + 1.0) / 2.0) / (p * neg as f64))
}

/// Rows scaled to unit length (zero rows stay zero).
pub fn normalize_rows(x: &mut [f32], dim: usize) {
    for r in x.chunks_exact_mut(dim) {
        let n = r.iter().map(|v| v * v).sum::<f32>().sqrt();
        if n > 0.0 {
            r.iter_mut().for_each(|v| *v /= n);
        }
    }
}

/// Index of the row of `x` (unit rows) most similar to row `q`, excluding `q` itself.
pub fn nearest_other(x: &[f32], dim: usize, q: usize) -> usize {
    let qv = &x[q * dim..(q + 1) * dim];
    let mut best = (f32::NEG_INFINITY, usize::MAX);
    for (i, r) in x.chunks_exact(dim).enumerate() {
        if i == q {
            continue;
        }
        let s: f32 = r.iter().zip(qv).map(|(a, b)| a * b).sum();
        if s > best.0 {
            best = (s, i);
        }
    }
    best.1
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn auc_of_perfect_random_and_tied_scores() {
        assert_eq!(
            roc_auc(&[0.1, 0.2, 0.8, 0.9], &[false, false, true, true]),
            Some(1.0)
        );
        assert_eq!(
            roc_auc(&[0.9, 0.8, 0.2, 0.1], &[false, false, true, true]),
            Some(0.0)
        );
        assert_eq!(
            roc_auc(&[0.5, 0.5, 0.5, 0.5], &[false, true, false, true]),
            Some(0.5)
        );
        // One inversion out of 2x2 pairs.
        assert_eq!(
            roc_auc(&[0.1, 0.6, 0.5, 0.9], &[false, false, true, true]),
            Some(0.75)
        );
        assert_eq!(roc_auc(&[0.1, 0.2], &[true, true]), None);
    }

    #[test]
    fn nearest_neighbour_skips_the_query() {
        let mut x = vec![1.0, 0.0, 0.9, 0.1, 0.0, 1.0];
        normalize_rows(&mut x, 2);
        assert_eq!(nearest_other(&x, 2, 0), 1);
        assert_eq!(nearest_other(&x, 2, 2), 1);
    }
}
