//! Bedrooms (FloorPlan301-330): bed with nightstands, dresser, desk and chair, lamps,
//! books, an alarm clock and a mirror.

use rand::Rng;

use super::{
    jitter, pick, Builder, Frame, Item, LocalSurface, SurfaceKind, BRIGHT, FABRICS, WOODS,
};
use crate::layout::{Material, Pattern};

impl Builder<'_> {
    pub(super) fn furnish_bedroom(&mut self) {
        let wood = Material::new(pick(self.rng, WOODS), Pattern::Wood).scaled(2.0);
        let bw = self.range(1.2, 1.8);
        let bl = self.range(1.9, 2.1);
        let sheet =
            Material::new(jitter(self.rng, [0.95, 0.95, 0.93], 0.03), Pattern::Fabric).scaled(5.0);
        let blanket = Material::new(
            pick(self.rng, FABRICS).map(|c| (c * 1.2).min(1.0)),
            Pattern::Fabric,
        )
        .scaled(3.0);
        let bed = Item::new("Bed", bw, bl)
            .boxed(0.0, bw, 0.0, bl, 0.0, 0.3, wood)
            .boxed(0.0, bw, 0.0, 0.08, 0.0, self.range(0.9, 1.2), wood)
            .boxed(0.02, bw - 0.02, 0.08, bl - 0.02, 0.3, 0.52, sheet)
            .boxed(0.0, bw, bl * 0.35, bl, 0.52, 0.56, blanket)
            .surface_at(0.1, bw - 0.1, 0.1, 0.5, 0.52, SurfaceKind::Bed)
            .surface_at(0.1, bw - 0.1, bl * 0.4, bl - 0.1, 0.56, SurfaceKind::Bed);
        let bed_frame = self.against_wall(&bed, 80);
        // Nightstands beside the bed head.
        if let Some(bf) = bed_frame {
            for side in [-0.5, bw + 0.03] {
                if !self.maybe(0.8) {
                    continue;
                }
                let ns = Item::new("SideTable", 0.47, 0.42)
                    .boxed(0.0, 0.47, 0.0, 0.42, 0.0, 0.55, wood)
                    .surface(0.03, 0.55, SurfaceKind::Low);
                let f = bf.sub(side + 0.235, 0.21, 0.47, 0.42, 0.0);
                self.try_place(&ns, f, 0.0);
            }
        }
        if self.maybe(0.8) {
            let w = self.range(0.9, 1.5);
            let h = self.range(0.75, 1.0);
            let dresser = Item::new("Dresser", w, 0.5)
                .boxed(
                    0.0,
                    w,
                    0.0,
                    0.5,
                    0.0,
                    h,
                    Material::new(wood.color, Pattern::Panels).scaled(2.5),
                )
                .surface(0.04, h, SurfaceKind::Low);
            self.against_wall(&dresser, 40);
        }
        if self.maybe(0.6) {
            let w = self.range(1.0, 1.4);
            let desk = self.make_table("Desk", w, 0.6, 0.75);
            let desk = Item {
                surfaces: vec![LocalSurface {
                    u0: 0.04,
                    u1: w - 0.04,
                    v0: 0.04,
                    v1: 0.56,
                    y: 0.75,
                    kind: SurfaceKind::Desk,
                }],
                ..desk
            };
            if let Some(f) = self.against_wall(&desk, 40) {
                let chair = self.make_chair(wood);
                let cf = f.sub(w * 0.5, 0.9, chair.w, chair.d, 0.0);
                let cf = Frame {
                    origin: cf.point(chair.w, chair.d),
                    t: [-cf.t[0], -cf.t[1]],
                    n: [-cf.n[0], -cf.n[1]],
                    y: 0.0,
                };
                self.try_place(&chair, cf, 0.02);
            }
        }
        if self.maybe(0.5) {
            self.add_shelf("Shelf");
        }
        let surfaces_all = [
            SurfaceKind::Low,
            SurfaceKind::Desk,
            SurfaceKind::Shelf,
            SurfaceKind::Table,
        ];
        // Targets: HousePlant, Lamp, Book, AlarmClock.
        if self.maybe(0.88) {
            let floor = self.maybe(0.5);
            if !self.add_house_plant(
                floor,
                &[SurfaceKind::Low, SurfaceKind::Desk, SurfaceKind::Shelf],
            ) {
                self.add_house_plant(!floor, &[SurfaceKind::Low, SurfaceKind::Desk]);
            }
        }
        if self.maybe(0.92) {
            let n = self.rng.random_range(1..=2);
            for _ in 0..n {
                let lamp = self.make_lamp(false).non_blocking_named("Lamp");
                if !self.on_surface(&lamp, &[SurfaceKind::Low, SurfaceKind::Desk], 20) {
                    let fl = self.make_lamp(true).non_blocking_named("Lamp");
                    let fl = Item { blocks: true, ..fl };
                    self.against_wall(&fl, 30);
                }
            }
        }
        if self.maybe(0.9) {
            let n = self.rng.random_range(1..=5);
            self.add_books(
                n,
                &[
                    SurfaceKind::Low,
                    SurfaceKind::Desk,
                    SurfaceKind::Shelf,
                    SurfaceKind::Bed,
                ],
            );
        }
        if self.maybe(0.88) {
            let body = Material::new(pick(self.rng, BRIGHT), Pattern::Plain);
            let face = Material::new([0.9, 0.25, 0.15], Pattern::Screen).glowing(0.5);
            let clock = Item::new("AlarmClock", 0.15, 0.08)
                .boxed(0.0, 0.15, 0.0, 0.08, 0.0, 0.1, body)
                .boxed(0.02, 0.13, 0.08, 0.085, 0.02, 0.08, face)
                .non_blocking();
            self.on_surface(
                &clock,
                &[SurfaceKind::Low, SurfaceKind::Desk, SurfaceKind::Shelf],
                30,
            );
        }
        self.add_pillows(2, &[SurfaceKind::Bed]);
        if self.maybe(0.5) {
            let lap = self.make_laptop();
            self.on_surface(&lap, &[SurfaceKind::Desk, SurfaceKind::Bed], 20);
        }
        self.add_garbage_cans(0.5, 0.0);
        self.add_box(0.3, &surfaces_all);
        self.add_small_clutter(
            &[
                "CellPhone",
                "Pen",
                "Pencil",
                "KeyChain",
                "CreditCard",
                "Mug",
                "Watch",
                "Statue",
            ],
            5,
            &surfaces_all,
        );
        if self.maybe(0.5) {
            let mirror = Item::new("Mirror", 0.6, 0.03)
                .slab(
                    0.0,
                    0.9,
                    Material::new([0.75, 0.8, 0.82], Pattern::Glass).glowing(0.2),
                )
                .non_blocking();
            self.on_wall(&mirror, 1.0, 20);
        }
        let nw = self.rng.random_range(1..=2);
        self.add_windows(nw);
        let np = self.rng.random_range(0..=2);
        self.add_paintings(np);
    }

    fn add_books(&mut self, n: usize, on: &[SurfaceKind]) {
        for _ in 0..n {
            let cover = Material::new(pick(self.rng, BRIGHT), Pattern::Plain);
            let pages = Material::new([0.95, 0.93, 0.85], Pattern::Plain);
            let item = if self.maybe(0.5) {
                // Lying flat.
                let (w, d, h) = (
                    self.range(0.15, 0.24),
                    self.range(0.2, 0.3),
                    self.range(0.02, 0.05),
                );
                Item::new("Book", w, d).slab(0.0, h, cover).boxed(
                    0.01,
                    w,
                    0.01,
                    d - 0.01,
                    0.003,
                    h - 0.003,
                    pages,
                )
            } else {
                // Standing, spine out.
                let (w, d, h) = (
                    self.range(0.03, 0.06),
                    self.range(0.15, 0.22),
                    self.range(0.2, 0.3),
                );
                Item::new("Book", w, d).slab(0.0, h, cover)
            }
            .non_blocking();
            self.on_surface(&item, on, 30);
        }
    }
}
