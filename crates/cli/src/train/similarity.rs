//! `navmem train similarity` and `navmem train object-similarity`: S_f and S_o.

use super::*;

pub(super) fn train_similarity(
    settings: &Settings,
    a: SimilarityArgs,
    true_distance: bool,
) -> Result<()> {
    use navmem::train::similarity::{train_place, LabelRule};
    let mut cfg = a.config(navmem::train::similarity::SimilarityConfig::default().steps);
    if true_distance {
        cfg.rule = LabelRule::TrueDistance;
    }
    let out = a.out.clone().unwrap_or_else(|| settings.checkpoint("sf"));
    let (train, val) = a.banks(settings)?;
    // S_f learns on the features it will score: the --place-encoder's where given.
    let (train, val) = (
        navmem::train::PlaceFeatures(&train),
        navmem::train::PlaceFeatures(&val),
    );
    let r = train_place(&train, &val, &cfg, &out)?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&r)?);
    } else {
        println!(
            "S_f ({} parameters, {:?} labels, {} training pairs, {:.0} s) on the val rooms, {} pairs: ROC-AUC {:.3}, precision {:.3}, recall {:.3} at 0.5; AUC against true distance < 2: {:.3}",
            r.parameters, r.rule, r.train_pairs, r.seconds, r.val_pairs, r.auc, r.precision, r.recall, r.auc_true_distance
        );
        println!(
            "place retrieval ({} queries): best-scoring other state within 1 step {:.1}%, within 2 {:.1}%; weights {}",
            r.retrieval_queries,
            100.0 * r.retrieval_within1,
            100.0 * r.retrieval_within2,
            r.weights_file
        );
    }
    Ok(())
}

pub(super) fn train_object_similarity(
    settings: &Settings,
    a: SimilarityArgs,
    width: usize,
) -> Result<()> {
    if width < 2 {
        bail!("--width {width}: S_o's per-position MLP needs a width of at least 2");
    }
    let mut cfg = a.config(navmem::train::similarity::OBJECT_STEPS);
    cfg.object_width = width;
    let out = a.out.clone().unwrap_or_else(|| settings.checkpoint("so"));
    let (train, val) = a.banks(settings)?;
    let emb = navmem::agents::builtin_embeddings();
    let words: std::collections::BTreeMap<String, Vec<f32>> = emb
        .names()
        .map(|n| (n.to_string(), emb.get(n).expect("listed").to_vec()))
        .collect();
    let r = navmem::train::similarity::train_object(&train, &val, &words, &cfg, &out)?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&r)?);
    } else {
        println!(
            "S_o ({} parameters, {:.0} s) on the val rooms, {} state x target pairs: ROC-AUC {:.3}, mean per-category AUC {:.3}; the top-scoring state sees the target in {:.1}% of (room, target) cases; weights {}",
            r.parameters, r.seconds, r.val_pairs, r.auc, r.mean_category_auc, 100.0 * r.top1_sees_target, r.weights_file
        );
        for (k, v) in &r.per_category_auc {
            println!("  {k}: AUC {v:.3}");
        }
    }
    Ok(())
}
