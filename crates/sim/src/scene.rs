//! A navigable scene: its state graph, its objects and which objects each state sees.
//! This is all a navigation task needs; it comes from a built-in [`Layout`] (rendered to
//! find visibility) or, in the data crate, from SAVN's offline files.

use std::collections::HashMap;

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::layout::{largest_connected_region, Layout};
use crate::render::{Camera, RenderScene, Renderer, DEFAULT_FOV};
use crate::state::{StateGraph, StateId};
use crate::types::{RoomType, SceneId, StateKey};

/// An object instance as a task sees it.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct SceneObject {
    /// AI2-THOR objectId (`Type|x|y|z`).
    pub object_id: String,
    /// The object's type ("Fridge"), the first field of its objectId.
    pub category: String,
}

/// How visibility is decided from the instance buffer.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct VisibilityConfig {
    /// Metres from the camera to the visible surface (AI2-THOR default 1.5, 1.0 in 2018).
    pub max_distance: f32,
    /// The instance buffer's resolution, fixed so visibility does not depend on image size.
    pub resolution: usize,
    /// Vertical field of view of the visibility camera in degrees ([`DEFAULT_FOV`], 100).
    pub fov: f32,
    /// Pixels of an instance that must be in view and within the distance.
    pub min_pixels: u32,
}

impl Default for VisibilityConfig {
    fn default() -> Self {
        VisibilityConfig {
            max_distance: 1.5,
            resolution: 128,
            fov: DEFAULT_FOV,
            min_pixels: 1,
        }
    }
}

/// For each state, the (0-based) indices of the objects visible in it, sorted.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct VisibilityMap {
    per_state: Vec<Vec<u32>>,
}

impl VisibilityMap {
    /// The map of these per-state object lists (each sorted and deduplicated).
    pub fn from_per_state(per_state: Vec<Vec<u32>>) -> Self {
        let mut per_state = per_state;
        for v in &mut per_state {
            v.sort_unstable();
            v.dedup();
        }
        VisibilityMap { per_state }
    }
    /// Indices (into the scene's objects) of the objects visible in state `s`, sorted.
    pub fn visible(&self, s: StateId) -> &[u32] {
        &self.per_state[s as usize]
    }
    /// Number of states covered.
    pub fn len(&self) -> usize {
        self.per_state.len()
    }
    /// Whether the map covers no states.
    pub fn is_empty(&self) -> bool {
        self.per_state.is_empty()
    }
}

/// A scene ready for navigation tasks.
#[derive(Debug, Clone)]
pub struct NavScene {
    /// The AI2-THOR scene (room type and FloorPlan number).
    pub id: SceneId,
    /// Name as given (built-in `FloorPlan26`, or a dataset folder such as `FloorPlan1_physics`).
    pub name: String,
    /// The reachable states and the transitions between them.
    pub graph: StateGraph,
    /// The object instances; `visibility` indexes into this list.
    pub objects: Vec<SceneObject>,
    /// Which objects each state sees.
    pub visibility: VisibilityMap,
}

impl NavScene {
    /// The scene's room type.
    pub fn room_type(&self) -> RoomType {
        self.id.room_type()
    }

    /// Build from a built-in layout: reachable positions are the largest connected region
    /// of free lattice points; visibility is rendered for every state.
    pub fn from_layout(layout: &Layout, vis: &VisibilityConfig) -> Self {
        let free = layout.free_positions();
        let reachable = largest_connected_region(&free);
        let graph = StateGraph::from_positions(&reachable);
        let rs = RenderScene::new(layout);
        let per_state: Vec<Vec<u32>> = graph
            .keys()
            .par_iter()
            .map_init(
                || (Renderer::new(vis.resolution, vis.resolution), Vec::new()),
                |(r, buf), key| {
                    let cam = Camera::at_state(*key, vis.fov);
                    r.visible_instances(&rs, &cam, vis.max_distance, buf);
                    buf.iter()
                        .filter(|(_, n)| *n >= vis.min_pixels)
                        .map(|(inst, _)| inst - 1)
                        .collect()
                },
            )
            .collect();
        let objects = layout
            .objects
            .iter()
            .map(|o| SceneObject {
                object_id: o.object_id(),
                category: o.category.clone(),
            })
            .collect();
        NavScene {
            id: layout.scene,
            name: layout.scene.name(),
            graph,
            objects,
            visibility: VisibilityMap::from_per_state(per_state),
        }
    }

    /// Whether any instance of `category` is visible in state `s`.
    pub fn sees_category(&self, s: StateId, category: &str) -> bool {
        self.visibility
            .visible(s)
            .iter()
            .any(|&o| self.objects[o as usize].category == category)
    }

    /// States from which some instance of the category is visible.
    pub fn states_seeing(&self, category: &str) -> Vec<StateId> {
        (0..self.graph.len() as StateId)
            .filter(|&s| self.sees_category(s, category))
            .collect()
    }

    /// Actions from every state to the nearest state that sees the category
    /// (`u32::MAX` where none is reachable). The optimal episode length L adds the Done.
    pub fn distances_to_category(&self, category: &str) -> Vec<u32> {
        self.graph.distances_to(&self.states_seeing(category))
    }

    /// Categories present in the scene, with instance counts.
    pub fn category_counts(&self) -> HashMap<&str, usize> {
        let mut m = HashMap::new();
        for o in &self.objects {
            *m.entry(o.category.as_str()).or_insert(0) += 1;
        }
        m
    }

    /// The id of the state with this key, if it is reachable.
    pub fn state_id(&self, key: &StateKey) -> Option<StateId> {
        self.graph.id(key)
    }
}
