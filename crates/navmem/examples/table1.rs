//! The library in a few lines (README.md shows this file): one shipped test episode
//! played by the pose-aware memory agent, then Table 1 of the baseline and random agents
//! on an even sample of 100 test episodes. `cargo run --release -p navmem --example
//! table1` from the checkout, or with `NAVMEM_HOME` naming a folder that holds the shipped
//! `weights/` and `episodes/`.

fn main() -> anyhow::Result<()> {
    let settings = navmem::Settings::new()?; // $NAVMEM_HOME, beside the binary, or the checkout
    let episodes = navmem::load_episodes(&settings, navmem::Split::Test, None)?;
    let episode = &episodes.episodes[753];
    let id: navmem::SceneId = episode.scene.parse().map_err(anyhow::Error::msg)?;
    let room = navmem::World::builtin().nav_scene(id);
    let (record, _agent) =
        navmem::play(&settings, &room, episode, navmem::AgentKind::PoseMemory, 0)?;
    println!(
        "success: {} after {} actions",
        record.success,
        record.path_length()
    );
    let mut evaluation = navmem::Evaluation::new(navmem::Split::Test, 1);
    evaluation.sample = Some(100);
    let agents = [navmem::AgentKind::Baseline, navmem::AgentKind::Random];
    print!(
        "{}",
        navmem::table1(&navmem::evaluate(&settings, &agents, &evaluation)?)
    );
    Ok(())
}
