//! Kitchens (FloorPlan1-30): fridge, counter runs with cabinets, an island, a dining
//! table, sink, stove and the counter-top appliances (microwave, toaster, coffee maker).

use rand::Rng;

use super::{pick, Builder, Item, SurfaceKind, BLACK, STEEL};
use crate::layout::{Material, Pattern};

impl Builder<'_> {
    pub(super) fn furnish_kitchen(&mut self) {
        let cabinet_mat = Material::new(
            pick(
                self.rng,
                &[
                    [0.95, 0.95, 0.93],
                    [0.55, 0.38, 0.22],
                    [0.3, 0.35, 0.42],
                    [0.75, 0.62, 0.45],
                    [0.45, 0.55, 0.5],
                ],
            ),
            Pattern::Panels,
        )
        .scaled(1.6);
        let top_mat = Material::new(
            pick(
                self.rng,
                &[
                    [0.2, 0.2, 0.22],
                    [0.85, 0.84, 0.8],
                    [0.55, 0.5, 0.45],
                    [0.35, 0.28, 0.25],
                ],
            ),
            Pattern::Marble,
        )
        .scaled(1.5);
        // Fridge first: it is the tallest thing and wants a wall.
        if self.maybe(0.95) {
            let w = self.range(0.7, 0.9);
            let h = self.range(1.7, 1.95);
            let body = Material::new(
                pick(
                    self.rng,
                    &[
                        [0.95, 0.95, 0.95],
                        STEEL,
                        [0.15, 0.15, 0.16],
                        [0.85, 0.9, 0.95],
                    ],
                ),
                Pattern::Metal,
            )
            .scaled(0.5);
            let handle = Material::new([0.5, 0.5, 0.52], Pattern::Metal);
            let split = h * 0.62;
            let fridge = Item::new("Fridge", w, 0.72)
                .boxed(0.0, w, 0.0, 0.7, 0.0, h, body)
                .boxed(0.02, w - 0.02, 0.7, 0.72, 0.02, split - 0.01, body)
                .boxed(0.02, w - 0.02, 0.7, 0.72, split + 0.01, h - 0.02, body)
                .boxed(
                    w - 0.1,
                    w - 0.07,
                    0.72,
                    0.75,
                    split - 0.45,
                    split - 0.1,
                    handle,
                )
                .boxed(
                    w - 0.1,
                    w - 0.07,
                    0.72,
                    0.75,
                    split + 0.1,
                    split + 0.4,
                    handle,
                );
            self.against_wall(&fridge, 60);
        }
        // Counter runs along one to three walls.
        let runs = self.rng.random_range(1..=3);
        let mut counter_frames = Vec::new();
        for _ in 0..runs {
            let w = self.range(1.2, 3.0);
            let item = Item::new("CounterTop", w, 0.62)
                .boxed(0.0, w, 0.0, 0.62, 0.86, 0.9, top_mat)
                .surface_at(0.03, w - 0.03, 0.05, 0.58, 0.9, SurfaceKind::Counter);
            let cabinet =
                Item::new("Cabinet", w, 0.58).boxed(0.0, w, 0.0, 0.58, 0.0, 0.86, cabinet_mat);
            // Place the cabinet body as the blocking item, then the top on it.
            if let Some(f) = self.against_wall(&cabinet, 40) {
                self.commit(item, f);
                counter_frames.push((f, w));
                if self.maybe(0.6) {
                    let upper = Item::new("Cabinet", w, 0.35)
                        .boxed(0.0, w, 0.0, 0.35, 1.45, 2.15, cabinet_mat)
                        .non_blocking();
                    let parts = Self::world_parts(&upper, &f);
                    if !self.overlaps_existing(&parts, 0.0) {
                        self.commit_parts(&upper, f, parts);
                    }
                }
            }
        }
        // An island in bigger kitchens.
        let fb = self.layout.footprint.bounds();
        if (fb.x1 - fb.x0) * (fb.z1 - fb.z0) > 15.0 && self.maybe(0.5) {
            let w = self.range(1.0, 1.8);
            let island = Item::new("CounterTop", w, 0.8)
                .boxed(0.05, w - 0.05, 0.05, 0.75, 0.0, 0.86, cabinet_mat)
                .boxed(0.0, w, 0.0, 0.8, 0.86, 0.9, top_mat)
                .surface_at(0.03, w - 0.03, 0.03, 0.77, 0.9, SurfaceKind::Counter);
            self.in_middle(&island, 40, 0.75);
        }
        // A dining table with chairs when there is room.
        if self.maybe(0.6) {
            let (w, d) = (self.range(0.9, 1.5), self.range(0.7, 0.95));
            let table = self.make_table("DiningTable", w, d, 0.76);
            if let Some(f) = self.in_middle(&table, 40, 0.6) {
                let n = self.rng.random_range(1..=4);
                self.chairs_around(f, w, d, n);
            }
        }
        if self.maybe(0.4) {
            self.add_shelf("ShelvingUnit");
        }
        // Sink and stove on the counter.
        let metal = Material::new(STEEL, Pattern::Metal);
        let sink = Item::new("Sink", 0.55, 0.42)
            .boxed(0.0, 0.55, 0.0, 0.42, 0.0, 0.012, metal)
            .boxed(
                0.05,
                0.5,
                0.05,
                0.37,
                0.012,
                0.014,
                Material::new([0.45, 0.46, 0.48], Pattern::Metal),
            )
            .cyl(0.275, 0.04, 0.02, 0.0, 0.3, metal)
            .non_blocking();
        self.on_surface(&sink, &[SurfaceKind::Counter], 30);
        let stove = Item::new("StoveBurner", 0.6, 0.52)
            .boxed(
                0.0,
                0.6,
                0.0,
                0.52,
                0.0,
                0.015,
                Material::new(BLACK, Pattern::Screen),
            )
            .cyl(
                0.15,
                0.14,
                0.09,
                0.015,
                0.03,
                Material::new([0.25, 0.25, 0.25], Pattern::Metal),
            )
            .cyl(
                0.45,
                0.14,
                0.09,
                0.015,
                0.03,
                Material::new([0.25, 0.25, 0.25], Pattern::Metal),
            )
            .cyl(
                0.15,
                0.38,
                0.07,
                0.015,
                0.03,
                Material::new([0.25, 0.25, 0.25], Pattern::Metal),
            )
            .cyl(
                0.45,
                0.38,
                0.07,
                0.015,
                0.03,
                Material::new([0.25, 0.25, 0.25], Pattern::Metal),
            )
            .non_blocking();
        self.on_surface(&stove, &[SurfaceKind::Counter], 30);
        // Appliances: each target appears in most kitchens.
        if self.maybe(0.9) {
            let body = Material::new(
                pick(
                    self.rng,
                    &[
                        [0.92, 0.92, 0.92],
                        [0.15, 0.15, 0.16],
                        STEEL,
                        [0.6, 0.1, 0.1],
                    ],
                ),
                Pattern::Metal,
            );
            let window = Material::new([0.08, 0.09, 0.1], Pattern::Screen);
            let panel = Material::new([0.3, 0.3, 0.32], Pattern::Plain);
            let (w, d, h) = (self.range(0.45, 0.55), 0.38, self.range(0.27, 0.33));
            let mw = Item::new("Microwave", w, d)
                .boxed(0.0, w, 0.0, d, 0.0, h, body)
                .boxed(0.03, w * 0.72, d, d + 0.01, 0.04, h - 0.04, window)
                .boxed(w * 0.76, w - 0.03, d, d + 0.01, 0.04, h - 0.04, panel)
                .non_blocking();
            if !self.on_surface(&mw, &[SurfaceKind::Counter], 30) {
                self.on_surface(&mw, &[SurfaceKind::Table], 20);
            }
        }
        if self.maybe(0.9) {
            let body = Material::new(
                pick(
                    self.rng,
                    &[
                        [0.8, 0.1, 0.1],
                        STEEL,
                        [0.95, 0.95, 0.9],
                        [0.2, 0.2, 0.22],
                        [0.3, 0.55, 0.75],
                    ],
                ),
                Pattern::Metal,
            );
            let toaster = Item::new("Toaster", 0.28, 0.18)
                .boxed(0.0, 0.28, 0.0, 0.18, 0.0, 0.2, body)
                .boxed(
                    0.05,
                    0.23,
                    0.04,
                    0.07,
                    0.2,
                    0.205,
                    Material::new(BLACK, Pattern::Plain),
                )
                .boxed(
                    0.05,
                    0.23,
                    0.11,
                    0.14,
                    0.2,
                    0.205,
                    Material::new(BLACK, Pattern::Plain),
                )
                .non_blocking();
            self.on_surface(&toaster, &[SurfaceKind::Counter, SurfaceKind::Table], 30);
        }
        if self.maybe(0.9) {
            let body = Material::new(
                pick(
                    self.rng,
                    &[[0.12, 0.12, 0.13], [0.9, 0.9, 0.9], [0.7, 0.2, 0.15]],
                ),
                Pattern::Plain,
            );
            let carafe = Material::new([0.25, 0.15, 0.08], Pattern::Glass);
            let cm = Item::new("CoffeeMaker", 0.22, 0.26)
                .boxed(0.0, 0.22, 0.0, 0.26, 0.0, 0.05, body)
                .boxed(0.0, 0.22, 0.0, 0.1, 0.05, 0.38, body)
                .boxed(0.0, 0.22, 0.0, 0.26, 0.32, 0.38, body)
                .cyl(0.11, 0.18, 0.07, 0.05, 0.2, carafe)
                .non_blocking();
            if !self.on_surface(&cm, &[SurfaceKind::Counter], 30) {
                self.on_surface(&cm, &[SurfaceKind::Table, SurfaceKind::Shelf], 30);
            }
        }
        self.add_garbage_cans(0.9, 0.2);
        self.add_box(0.8, &[SurfaceKind::Counter, SurfaceKind::Table]);
        let bowls = self.rng.random_range(1..=3);
        if self.maybe(0.9) {
            self.add_bowls(bowls, &[SurfaceKind::Counter, SurfaceKind::Table]);
        }
        self.add_small_clutter(
            &[
                "Mug", "Apple", "Plate", "Pot", "Pan", "Bread", "Kettle", "Cup",
            ],
            6,
            &[SurfaceKind::Counter, SurfaceKind::Table],
        );
        let nw = self.rng.random_range(0..=2);
        self.add_windows(nw);
        if self.maybe(0.3) {
            self.add_paintings(1);
        }
        let _ = counter_frames;
    }
}
