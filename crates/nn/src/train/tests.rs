//! Tests of `train`.

use super::*;

fn feats(rows: &[[f32; 2]]) -> Tensor<4> {
    let dev = Device::flex();
    let v: Vec<f32> = rows.iter().flatten().copied().collect();
    Tensor::<4>::from_data(TensorData::new(v, [rows.len(), 2, 1, 1]), &dev)
}

#[test]
fn place_loss_matches_hand_computed_values() {
    let dev = Device::flex();
    // Anchors e1, e2; positives the same: logits [[10, 0], [0, 10]] at temperature 0.1.
    let (l, top1) = place_loss(
        feats(&[[1.0, 0.0], [0.0, 1.0], [2.0, 0.0], [0.0, 3.0]]),
        2,
        0.1,
        vec![0.0; 4],
        &dev,
    );
    let want = (1.0f64 + (-10.0f64).exp()).ln();
    assert!((l.into_scalar::<f32>() as f64 - want).abs() < 1e-4);
    assert_eq!(top1, 1.0);
    // Positives swapped: each anchor's positive is the other one's view.
    let (l, top1) = place_loss(
        feats(&[[1.0, 0.0], [0.0, 1.0], [0.0, 1.0], [1.0, 0.0]]),
        2,
        0.1,
        vec![0.0; 4],
        &dev,
    );
    let want = 10.0 + (1.0f64 + (-10.0f64).exp()).ln();
    assert!((l.into_scalar::<f32>() as f64 - want).abs() < 1e-3);
    assert_eq!(top1, 0.0);
    // Masking the off-diagonal leaves nothing to confuse: loss ~0.
    let (l, _) = place_loss(
        feats(&[[1.0, 0.0], [0.0, 1.0], [0.0, 1.0], [1.0, 0.0]]),
        2,
        0.1,
        vec![0.0, -1e4, -1e4, 0.0],
        &dev,
    );
    assert!(l.into_scalar::<f32>().abs() < 1e-4);
}

#[test]
fn grouped_batches_cover_every_image_once_in_room_groups() {
    let ranges = vec![0..37, 37..50, 50..90];
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let batches = grouped_batches(&ranges, 16, 4, &mut rng);
    let mut all: Vec<usize> = batches.iter().flatten().copied().collect();
    all.sort();
    assert_eq!(all, (0..90).collect::<Vec<_>>());
    let room = |i: usize| ranges.iter().position(|r| r.contains(&i)).unwrap();
    for b in &batches {
        assert!(b.len() <= 16);
        // Consecutive runs of one group come from one room.
        let mut start = 0;
        while start < b.len() {
            let r = room(b[start]);
            let mut end = start + 1;
            while end < b.len() && end - start < 4 && room(b[end]) == r {
                end += 1;
            }
            assert!(b[start..end].iter().all(|&i| room(i) == r));
            start = end;
        }
    }
}

#[test]
fn false_negatives_are_neighbours_of_the_same_room() {
    let positions: Vec<navmem_sim::GridPos> =
        (0..3).map(|x| navmem_sim::GridPos::new(x, 0)).collect();
    let g = StateGraph::from_positions(&positions);
    let s0 = 0 as StateId;
    let near: StateId = g.successors(s0).map(|(_, t)| t).find(|&t| t != s0).unwrap();
    let far: StateId = (0..g.len() as StateId)
        .find(|&t| {
            t != s0
                && !g.successors(s0).any(|(_, u)| u == t)
                && !g.successors(t).any(|(_, u)| u == s0)
        })
        .unwrap();
    // Images 0, 1, 2 in room 0, image 3 in room 1 (same graph, another room).
    let scene_of = vec![0, 0, 0, 1];
    let state_of = vec![s0, far, far, s0];
    let pos_state_of = vec![s0, near, far, s0];
    let m = false_negative_mask(
        &[0, 1, 2, 3],
        &scene_of,
        &state_of,
        &pos_state_of,
        &[g.clone(), g],
    );
    // Anchor 0 vs positive 1 (one action from s0): masked; vs positive 2 (far): kept;
    // vs positive 3 (other room): kept; the diagonal is never masked.
    assert_eq!(m[1], -1e4);
    assert_eq!(m[2], 0.0);
    assert_eq!(m[3], 0.0);
    assert!((0..4).all(|i| m[i * 4 + i] == 0.0));
}
