//! # navmem-sim
//!
//! A fast, deterministic simulator of the *discrete* AI2-THOR set-up used by SAVN and the
//! map-memory navigation paper: 120 built-in rooms (kitchens FloorPlan1-30, living rooms
//! 201-230, bedrooms 301-330, bathrooms 401-430), a 0.25 m grid with 8 headings and two
//! camera horizons, first-person RGB / depth / instance rendering, object visibility and
//! shortest paths. No task rules (targets, splits, rewards and episodes are `navmem-task`'s), no
//! deep-learning dependency.
//!
//! ```
//! use navmem_sim::{generate, Action, NavScene, SceneId, VisibilityConfig};
//!
//! let layout = generate(SceneId::new(26).unwrap());          // a test kitchen
//! let scene = NavScene::from_layout(&layout, &VisibilityConfig::default());
//! let object = &scene.objects[0].category;                   // e.g. "Microwave"
//! let dist = scene.distances_to_category(object);             // BFS, actions to see it
//! let step = scene.graph.step(0, Action::RotateRight);
//! assert!(step.success);
//! assert_eq!(dist.len(), scene.graph.len());
//! ```
//!
//! Layers inside the crate, each used only by the ones after it:
//! [`types`] (state keys, actions, scene names) → [`layout`] (room geometry) →
//! [`generate`](mod@generate) (the built-in rooms) → [`state`] (state graph, BFS) → [`render`]
//! (rasteriser) → [`scene`] (visibility, the task-facing [`NavScene`]).

#![warn(missing_docs)]

pub mod generate;
pub mod layout;
pub mod render;
pub mod scene;
pub mod state;
pub mod types;

pub use generate::{builtin_categories, generate};
pub use layout::Layout;
pub use render::{Camera, Frame, Outputs, RenderScene, Renderer, DEFAULT_FOV};
pub use scene::{NavScene, SceneObject, VisibilityConfig, VisibilityMap};
pub use state::{StateGraph, StateId, Step};
pub use types::{Action, GridPos, RoomType, SceneId, StateKey};
