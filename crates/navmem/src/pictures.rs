//! Pictures: first-person frames as images, bird's-eye maps with routes and the memory
//! graph drawn on them, captions, GIFs and learning-curve charts ([`plot`]), written
//! atomically as PNG.

pub use navmem_viz::{
    birdview, caption, draw_graph, frame_depth, frame_instance, frame_rgb, hstack, plot,
    positions_birdview, save_gif, save_png, BirdviewOverlay, GraphOverlay, MapTransform,
};
