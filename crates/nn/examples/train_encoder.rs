//! Train the compact encoder without the CLI:
//! `cargo run --release -p navmem-nn --example train_encoder -- [images] [epochs] [out] [val_rooms]`
//! (the same as `navmem train encoder --images N --epochs E --out F`).

fn main() {
    let a: Vec<String> = std::env::args().skip(1).collect();
    let mut cfg = navmem_nn::TrainConfig::default();
    if let Some(v) = a.first() {
        cfg.images = v.parse().expect("images");
    }
    if let Some(v) = a.get(1) {
        cfg.epochs = v.parse().expect("epochs");
    }
    if let Some(v) = a.get(2) {
        cfg.out = v.into();
    }
    if let Some(v) = a.get(3) {
        cfg.max_val_scenes = Some(v.parse().expect("val rooms"));
    }
    let r = navmem_nn::train_encoder(&cfg).unwrap_or_else(|e| {
        eprintln!("error: {e}");
        std::process::exit(1)
    });
    let mut v = serde_json::to_value(&r).unwrap();
    v.as_object_mut().unwrap().remove("per_category_auc");
    println!("{}", serde_json::to_string_pretty(&v).unwrap());
}
