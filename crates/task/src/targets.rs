//! What an agent is asked to find in each room type, and how long it may look: SAVN's
//! target categories and step limits. The world places objects; these rules pick which of
//! them are targets.

use navmem_sim::{NavScene, RoomType, StateId};

/// Target categories of the SAVN protocol for a room type.
pub fn targets(room_type: RoomType) -> &'static [&'static str] {
    match room_type {
        RoomType::Kitchen => &[
            "Toaster",
            "Microwave",
            "Fridge",
            "CoffeeMaker",
            "GarbageCan",
            "Box",
            "Bowl",
        ],
        RoomType::LivingRoom => &[
            "Pillow",
            "Laptop",
            "Television",
            "GarbageCan",
            "Box",
            "Bowl",
        ],
        RoomType::Bedroom => &["HousePlant", "Lamp", "Book", "AlarmClock"],
        RoomType::Bathroom => &["Sink", "ToiletPaper", "SoapBottle", "LightSwitch"],
    }
}

/// Step limit of an evaluation episode (SAVN: 100, 200 in living rooms).
pub fn eval_step_limit(room_type: RoomType) -> usize {
    match room_type {
        RoomType::LivingRoom => 200,
        _ => 100,
    }
}

/// The room type's target categories that are visible from at least one state of `scene`.
pub fn reachable_targets(scene: &NavScene) -> Vec<&'static str> {
    let mut seen = vec![false; scene.objects.len()];
    for s in 0..scene.graph.len() as StateId {
        for &o in scene.visibility.visible(s) {
            seen[o as usize] = true;
        }
    }
    targets(scene.room_type())
        .iter()
        .copied()
        .filter(|t| {
            scene
                .objects
                .iter()
                .zip(&seen)
                .any(|(o, &v)| v && o.category == *t)
        })
        .collect()
}
