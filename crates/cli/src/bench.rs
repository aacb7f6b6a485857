//! `navmem bench sim`: rendering frames/s on one core, graph steps/s, scene build times.

use std::time::Instant;

use anyhow::Result;
use serde_json::json;

use navmem_sim::render::Outputs;
use navmem_sim::{
    generate, Action, Camera, NavScene, RenderScene, Renderer, SceneId, VisibilityConfig,
    DEFAULT_FOV,
};

pub fn sim(json_out: bool) -> Result<()> {
    // One scene of each type from the test split.
    let ids: Vec<SceneId> = [26, 226, 326, 426]
        .iter()
        .map(|&n| SceneId::new(n).expect("valid"))
        .collect();
    let t = Instant::now();
    let layouts: Vec<_> = ids.iter().map(|&id| generate(id)).collect();
    let gen_ms = t.elapsed().as_secs_f64() * 1e3 / ids.len() as f64;
    let vis = VisibilityConfig::default();
    // Scene build (state graph + visibility of every state) uses every core via rayon.
    let t = Instant::now();
    let scenes: Vec<NavScene> = layouts
        .iter()
        .map(|l| NavScene::from_layout(l, &vis))
        .collect();
    let build_ms = t.elapsed().as_secs_f64() * 1e3 / ids.len() as f64;
    let states: usize = scenes.iter().map(|s| s.graph.len()).sum();

    let mut results = Vec::new();
    for (w, h) in [(128usize, 128usize), (300, 300)] {
        for (label, what) in [("rgb+depth+instance", Outputs::ALL), ("rgb", Outputs::RGB)] {
            let mut frames = 0usize;
            let t = Instant::now();
            for (layout, scene) in layouts.iter().zip(&scenes) {
                let rs = RenderScene::new(layout);
                let mut r = Renderer::new(w, h);
                let mut f = navmem_sim::Frame::default();
                // Every 3rd state, all headings and horizons.
                for key in scene.graph.keys().iter().step_by(3) {
                    r.render_into(&rs, &Camera::at_state(*key, DEFAULT_FOV), what, &mut f);
                    frames += 1;
                }
            }
            let fps = frames as f64 / t.elapsed().as_secs_f64();
            results.push(json!({"size": format!("{w}x{h}"), "outputs": label, "frames": frames, "frames_per_s_one_core": fps}));
        }
    }
    // Stepping on the precomputed graph.
    let scene = &scenes[0];
    let n_steps = 20_000_000usize;
    let t = Instant::now();
    let mut s = 0u32;
    let mut x = 0x2545_f491_4f6c_dd1du64;
    let mut ok = 0usize;
    for _ in 0..n_steps {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        let st = scene.graph.step(s, Action::MOVES[(x % 5) as usize]);
        ok += st.success as usize;
        s = st.state;
    }
    let steps_per_s = n_steps as f64 / t.elapsed().as_secs_f64();
    std::hint::black_box(ok);
    let report = json!({
        "render": results,
        "graph_steps_per_s": steps_per_s,
        "scene_generate_ms": gen_ms,
        "scene_build_ms_all_cores": build_ms,
        "threads": rayon::current_num_threads(),
        "states_in_bench_scenes": states,
    });
    if json_out {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        println!("navmem bench sim (single-threaded rendering; scenes {ids:?})");
        for r in &results {
            println!(
                "  render {:>7} {:<20} {:>9.0} frames/s on one core",
                r["size"].as_str().unwrap_or(""),
                r["outputs"].as_str().unwrap_or(""),
                r["frames_per_s_one_core"].as_f64().unwrap_or(0.0)
            );
        }
        println!("  graph steps          {:>12.0} steps/s", steps_per_s);
        println!("  scene generation     {:>9.1} ms per scene", gen_ms);
        println!(
            "  scene build          {:>9.1} ms per scene (state graph + visibility, {} threads)",
            build_ms,
            rayon::current_num_threads()
        );
    }
    Ok(())
}
