//! S_f as the memory graph's [`Similarity`]: the trained place network over node
//! embeddings, in a few batched head passes.

use burn::tensor::activation::sigmoid;
use burn::tensor::{Device, Tensor, TensorData};
use navmem_memory::Similarity;
use navmem_nn::similarity::{PlaceNet, PLACE_EMBED};

/// S_f over node embeddings (computed once per node by [`PlaceNet::embed_all`]).
pub struct PlaceSimilarity {
    /// The trained place network (its embedding and pair head).
    pub net: PlaceNet,
    device: Device,
}

impl PlaceSimilarity {
    /// S_f with this trained place network.
    pub fn new(net: PlaceNet) -> Self {
        PlaceSimilarity {
            net,
            device: Device::flex(),
        }
    }
    /// Embeddings of flattened feature rows.
    pub fn embed(&self, feats: &[f32]) -> Vec<Vec<f32>> {
        self.net
            .embed_all(feats, &self.device)
            .chunks(PLACE_EMBED)
            .map(<[f32]>::to_vec)
            .collect()
    }
    /// The embedding of one view's feature row (a relocalisation query).
    pub fn embed_one(&self, feats: &[f32]) -> Vec<f32> {
        self.embed(feats).pop().expect("one row, one embedding")
    }
}

impl Similarity for PlaceSimilarity {
    fn score(&self, a: &[f32], b: &[f32]) -> f32 {
        self.net.score_one_to_many(a, b, &self.device)[0]
    }
    /// One batched head pass over all nodes.
    fn score_all(&self, query: &[f32], nodes: &[Vec<f32>]) -> Vec<f32> {
        if nodes.is_empty() {
            return Vec::new();
        }
        let n = nodes.len();
        let d = PLACE_EMBED;
        let flat: Vec<f32> = nodes.iter().flatten().copied().collect();
        let a = Tensor::<2>::from_data(TensorData::new(query.repeat(n), [n, d]), &self.device);
        let b = Tensor::<2>::from_data(TensorData::new(flat, [n, d]), &self.device);
        sigmoid(self.net.pair_logits(a, b))
            .into_data()
            .try_to_vec::<f32>()
            .expect("f32")
    }
    /// The graph's n^2 / 2 pairs in a few batched head passes (one pass per row costs
    /// ~0.5 ms of tensor set-up each, most of a graph's building).
    fn score_later(&self, nodes: &[Vec<f32>], gap: usize) -> Vec<f32> {
        const PAIRS: usize = 8192;
        let (n, d) = (nodes.len(), PLACE_EMBED);
        let pairs: Vec<(usize, usize)> = (0..n)
            .flat_map(|i| (i + gap..n).map(move |j| (i, j)))
            .collect();
        let mut out = Vec::with_capacity(pairs.len());
        for chunk in pairs.chunks(PAIRS) {
            let m = chunk.len();
            let (mut a, mut b) = (Vec::with_capacity(m * d), Vec::with_capacity(m * d));
            for &(i, j) in chunk {
                a.extend_from_slice(&nodes[i]);
                b.extend_from_slice(&nodes[j]);
            }
            let a = Tensor::<2>::from_data(TensorData::new(a, [m, d]), &self.device);
            let b = Tensor::<2>::from_data(TensorData::new(b, [m, d]), &self.device);
            out.extend(
                sigmoid(self.net.pair_logits(a, b))
                    .into_data()
                    .try_to_vec::<f32>()
                    .expect("f32"),
            );
        }
        out
    }
}
