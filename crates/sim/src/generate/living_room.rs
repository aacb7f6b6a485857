//! Living rooms (FloorPlan201-230): sofa, TV on its stand facing it, coffee table,
//! armchairs, shelves, a dining table, side tables with lamps and a rug.

use rand::seq::IndexedRandom;
use rand::Rng;

use super::{jitter, pick, wall_frame, Builder, Item, SurfaceKind, BLACK, FABRICS, WOODS};
use crate::layout::{Material, Pattern};

impl Builder<'_> {
    pub(super) fn furnish_living_room(&mut self) {
        let fabric = Material::new(pick(self.rng, FABRICS), Pattern::Fabric).scaled(4.0);
        // Sofa against a wall or floating, facing into the room.
        let sw = self.range(1.7, 2.4);
        let sofa = Item::new("Sofa", sw, 0.9)
            .boxed(0.0, sw, 0.0, 0.9, 0.0, 0.42, fabric)
            .boxed(0.0, sw, 0.0, 0.22, 0.42, 0.85, fabric)
            .boxed(0.0, 0.2, 0.22, 0.9, 0.42, 0.62, fabric)
            .boxed(sw - 0.2, sw, 0.22, 0.9, 0.42, 0.62, fabric)
            .surface_at(0.25, sw - 0.25, 0.24, 0.5, 0.42, SurfaceKind::Seat);
        let sofa_frame = self
            .against_wall(&sofa, 60)
            .or_else(|| self.in_middle(&sofa, 40, 0.6));
        // The TV faces the sofa from the opposite side when possible.
        let tv_w = self.range(0.8, 1.3);
        let tv_h = tv_w * 0.58;
        let stand_w = tv_w + self.range(0.2, 0.6);
        let stand = Item::new("TVStand", stand_w, 0.45)
            .boxed(
                0.0,
                stand_w,
                0.0,
                0.45,
                0.0,
                0.5,
                Material::new(pick(self.rng, WOODS), Pattern::Wood).scaled(2.0),
            )
            .surface_at(0.05, stand_w - 0.05, 0.05, 0.4, 0.5, SurfaceKind::Low);
        let tv = Item::new("Television", tv_w, 0.1)
            .boxed(
                0.0,
                tv_w,
                0.0,
                0.06,
                0.1,
                0.1 + tv_h,
                Material::new(BLACK, Pattern::Plain),
            )
            .boxed(
                0.03,
                tv_w - 0.03,
                0.06,
                0.065,
                0.13,
                0.07 + tv_h,
                Material::new(jitter(self.rng, [0.1, 0.14, 0.2], 0.3), Pattern::Screen)
                    .glowing(0.25),
            )
            .boxed(
                tv_w * 0.4,
                tv_w * 0.6,
                0.0,
                0.1,
                0.0,
                0.1,
                Material::new(BLACK, Pattern::Plain),
            )
            .non_blocking();
        let tv_target = self.maybe(0.92);
        let mut stand_frame = None;
        if let Some(sf) = sofa_frame {
            // Try the wall that the sofa looks at.
            let look = sf.n;
            let centre = sf.point(sw * 0.5, 0.45);
            for _ in 0..40 {
                let Some(wall) = self
                    .walls
                    .iter()
                    .filter(|w| w.normal[0] * look[0] + w.normal[1] * look[1] < -0.5)
                    .copied()
                    .collect::<Vec<_>>()
                    .choose(self.rng)
                    .copied()
                else {
                    break;
                };
                if wall.length() < stand_w + 0.05 {
                    continue;
                }
                // Centre the stand opposite the sofa if it fits, else anywhere on that wall.
                let along = [wall.b[0] - wall.a[0], wall.b[1] - wall.a[1]];
                let len = wall.length();
                let proj =
                    ((centre[0] - wall.a[0]) * along[0] + (centre[1] - wall.a[1]) * along[1]) / len;
                let s = (proj - stand_w * 0.5 + self.range(-0.3, 0.3)).clamp(0.0, len - stand_w);
                let f = wall_frame(&wall, s, 0.0);
                if self.try_place(&stand, f, 0.02) {
                    stand_frame = Some(f);
                    break;
                }
            }
        }
        if stand_frame.is_none() {
            stand_frame = self.against_wall(&stand, 40);
        }
        if tv_target {
            if let Some(f) = stand_frame {
                let tf = f.sub(stand_w * 0.5, 0.2, tv_w, 0.1, 0.5);
                self.commit(tv, tf);
                if let Some(last) = self.surfaces.last_mut() {
                    last.taken.push(tf.rect(0.0, tv_w, 0.0, 0.1));
                }
            } else {
                self.on_wall(&tv, 1.0, 20);
            }
        }
        // Coffee table between sofa and TV.
        let (ctw, ctd) = (self.range(0.8, 1.3), self.range(0.45, 0.65));
        let ct = self.make_table("CoffeeTable", ctw, ctd, 0.42);
        let mut ct_placed = false;
        if let Some(sf) = sofa_frame {
            for dv in [1.35, 1.45, 1.6] {
                let f = sf.sub(sw * 0.5, dv, ctw, ctd, 0.0);
                if self.try_place(&ct, f, 0.02) {
                    ct_placed = true;
                    break;
                }
            }
        }
        if !ct_placed {
            self.in_middle(&ct, 30, 0.6);
        }
        // Armchairs.
        let n_arm = self.rng.random_range(0..=2);
        for _ in 0..n_arm {
            let fab = Material::new(pick(self.rng, FABRICS), Pattern::Fabric).scaled(4.0);
            let aw = self.range(0.75, 0.95);
            let arm = Item::new("ArmChair", aw, 0.85)
                .boxed(0.0, aw, 0.0, 0.85, 0.0, 0.42, fab)
                .boxed(0.0, aw, 0.0, 0.2, 0.42, 0.9, fab)
                .boxed(0.0, 0.15, 0.2, 0.85, 0.42, 0.62, fab)
                .boxed(aw - 0.15, aw, 0.2, 0.85, 0.42, 0.62, fab)
                .surface_at(0.17, aw - 0.17, 0.22, 0.5, 0.42, SurfaceKind::Seat);
            if self.against_wall(&arm, 30).is_none() {
                self.in_middle(&arm, 20, 0.6);
            }
        }
        let n_shelves = self.rng.random_range(1..=2);
        for _ in 0..n_shelves {
            self.add_shelf("Shelf");
        }
        if self.maybe(0.6) {
            let (w, d) = (self.range(0.9, 1.4), self.range(0.7, 0.9));
            let table = self.make_table("DiningTable", w, d, 0.76);
            if let Some(f) = self.in_middle(&table, 40, 0.7) {
                let n = self.rng.random_range(1..=4);
                self.chairs_around(f, w, d, n);
            }
        }
        // Side tables with lamps.
        let n_side = self.rng.random_range(1..=2);
        for _ in 0..n_side {
            let st = self.make_table("SideTable", 0.5, 0.45, 0.55);
            if self.against_wall(&st, 30).is_some() && self.maybe(0.7) {
                let lamp = self.make_lamp(false);
                self.on_surface(
                    &lamp.non_blocking_named("DeskLamp"),
                    &[SurfaceKind::Table],
                    10,
                );
            }
        }
        if self.maybe(0.5) {
            let fl = self.make_lamp(true);
            self.against_wall(&fl, 30);
        }
        // Targets.
        let n_pillows = if self.maybe(0.9) {
            self.rng.random_range(1..=4)
        } else {
            0
        };
        self.add_pillows(n_pillows, &[SurfaceKind::Seat]);
        if self.maybe(0.88) {
            let lap = self.make_laptop();
            self.on_surface(
                &lap,
                &[SurfaceKind::Table, SurfaceKind::Low, SurfaceKind::Seat],
                30,
            );
        }
        self.add_garbage_cans(0.85, 0.15);
        self.add_box(
            0.85,
            &[SurfaceKind::Table, SurfaceKind::Low, SurfaceKind::Shelf],
        );
        if self.maybe(0.88) {
            let n = self.rng.random_range(1..=2);
            self.add_bowls(
                n,
                &[SurfaceKind::Table, SurfaceKind::Low, SurfaceKind::Shelf],
            );
        }
        if self.maybe(0.6) {
            self.add_house_plant(true, &[]);
        }
        if self.maybe(0.5) {
            let rug = Item::new("Rug", self.range(1.5, 2.5), self.range(1.2, 1.8)).non_blocking();
            let m = Material::new(pick(self.rng, FABRICS), Pattern::Fabric).scaled(2.0);
            let rug = rug.slab(0.0, 0.006, m);
            self.in_middle(&rug, 20, 0.3);
        }
        self.add_small_clutter(
            &[
                "RemoteControl",
                "Vase",
                "Statue",
                "Newspaper",
                "KeyChain",
                "CreditCard",
                "Watch",
            ],
            6,
            &[
                SurfaceKind::Table,
                SurfaceKind::Low,
                SurfaceKind::Shelf,
                SurfaceKind::Seat,
            ],
        );
        let nw = self.rng.random_range(1..=3);
        self.add_windows(nw);
        let np = self.rng.random_range(0..=3);
        self.add_paintings(np);
    }
}
