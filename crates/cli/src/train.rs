//! `navmem train ...`: training commands (wiring only; the work is in navmem-nn).

use std::path::PathBuf;

use anyhow::Result;
use clap::Subcommand;

#[derive(Subcommand)]
pub enum TrainWhat {
    /// Train the compact default image encoder on rendered images of the training rooms
    /// (visible-object categories + coarse depth), validate it on the val rooms, and write
    /// f16 safetensors weights plus a JSON report beside them.
    Encoder {
        /// Training images (random states spread evenly over the 80 training rooms).
        #[arg(long, default_value_t = navmem_nn::TrainConfig::default().images)]
        images: usize,
        #[arg(long, default_value_t = navmem_nn::TrainConfig::default().epochs)]
        epochs: usize,
        /// Weights file (default: the shipped weights/encoder_default.safetensors).
        #[arg(long)]
        out: Option<PathBuf>,
        #[arg(long, default_value_t = navmem_nn::TrainConfig::default().seed)]
        seed: u64,
        /// Print the full report as JSON.
        #[arg(long)]
        json: bool,
    },
}

pub fn run(what: TrainWhat) -> Result<()> {
    match what {
        TrainWhat::Encoder {
            images,
            epochs,
            out,
            seed,
            json,
        } => {
            let mut cfg = navmem_nn::TrainConfig {
                images,
                epochs,
                seed,
                progress: !json,
                ..Default::default()
            };
            if let Some(out) = out {
                cfg.out = out;
            }
            let r = navmem_nn::train_encoder(&cfg)?;
            if json {
                println!("{}", serde_json::to_string_pretty(&r)?);
                return Ok(());
            }
            let q = &r.retrieval;
            println!(
                "encoder {}x{}x{} ({} parameters, {} bytes per state in f16), {} images of {} training rooms, {} epochs",
                r.output_shape[0], r.output_shape[1], r.output_shape[2], r.parameters,
                r.bytes_per_state_f16, r.train_images, r.train_scenes, cfg.epochs
            );
            println!(
                "time: data {:.0} s, training {:.0} s, validation {:.0} s; encode {:.0} images/s on one thread",
                r.seconds_data, r.seconds_train, r.seconds_validate, r.encode_images_per_s_1thread
            );
            println!(
                "val ({} rooms, {} states): visibility mean AUC {:.3} over {} categories; depth MAE {:.3} m (per-cell mean baseline {:.3} m)",
                r.val_scenes, r.val_states, r.mean_auc, r.auc_categories, r.depth_mae_m, r.depth_mae_baseline_m
            );
            println!(
                "place retrieval ({} queries), nearest other state within 1 / 2 actions: trained {:.1}% / {:.1}%, random CNN {:.1}% / {:.1}%, pixels {:.1}% / {:.1}%, chance {:.1}% / {:.1}%",
                q.queries,
                100.0 * q.trained_within1, 100.0 * q.trained_within2,
                100.0 * q.random_cnn_within1, 100.0 * q.random_cnn_within2,
                100.0 * q.pixels_within1, 100.0 * q.pixels_within2,
                100.0 * q.chance_within1, 100.0 * q.chance_within2
            );
            println!(
                "weights: {} ({} bytes); report: {}",
                r.weights_file.display(),
                r.weights_bytes,
                r.weights_file.with_extension("json").display()
            );
            Ok(())
        }
    }
}
