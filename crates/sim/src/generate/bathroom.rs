//! Bathrooms (FloorPlan401-430): bathtub, toilet, vanity or pedestal sink with a mirror,
//! toilet paper, soap, towel holder, bath mat and plunger.

use rand::Rng;

use super::{pick, Builder, Item, SurfaceKind, BRIGHT, CERAMIC, FABRICS, STEEL};
use crate::layout::{Material, Pattern};

impl Builder<'_> {
    pub(super) fn furnish_bathroom(&mut self) {
        let ceramic = Material::new(CERAMIC, Pattern::Plain);
        // Bathtub along a wall in most bathrooms.
        if self.maybe(0.7) {
            let l = self.range(1.4, 1.7);
            let tub = Item::new("Bathtub", l, 0.75)
                .boxed(0.0, l, 0.0, 0.75, 0.0, 0.55, ceramic)
                .boxed(
                    0.08,
                    l - 0.08,
                    0.08,
                    0.67,
                    0.55,
                    0.56,
                    Material::new([0.8, 0.85, 0.9], Pattern::Glass),
                )
                .surface_at(0.02, l - 0.02, 0.0, 0.07, 0.56, SurfaceKind::Tank);
            self.against_wall(&tub, 60);
        }
        // Toilet.
        let toilet = Item::new("Toilet", 0.42, 0.7)
            .boxed(0.04, 0.38, 0.18, 0.7, 0.0, 0.4, ceramic)
            .boxed(0.0, 0.42, 0.0, 0.2, 0.0, 0.8, ceramic)
            .boxed(
                0.03,
                0.39,
                0.2,
                0.68,
                0.4,
                0.43,
                Material::new([0.97, 0.97, 0.97], Pattern::Plain),
            )
            .surface_at(0.03, 0.39, 0.02, 0.18, 0.8, SurfaceKind::Tank);
        let toilet_frame = self.against_wall(&toilet, 60);
        // Sink: a vanity cabinet with a basin, or a pedestal.
        let vw = self.range(0.55, 1.0);
        let vanity_mat = Material::new(
            pick(
                self.rng,
                &[[0.95, 0.95, 0.93], [0.5, 0.33, 0.2], [0.3, 0.32, 0.35]],
            ),
            Pattern::Panels,
        )
        .scaled(1.6);
        let vanity = Item::new("Cabinet", vw, 0.5)
            .boxed(0.0, vw, 0.0, 0.5, 0.0, 0.8, vanity_mat)
            .boxed(
                0.0,
                vw,
                0.0,
                0.52,
                0.8,
                0.84,
                Material::new(
                    pick(self.rng, &[[0.9, 0.9, 0.88], [0.25, 0.25, 0.27]]),
                    Pattern::Marble,
                ),
            )
            .surface_at(0.03, vw - 0.03, 0.03, 0.12, 0.84, SurfaceKind::Counter)
            .surface_at(
                0.03,
                (vw * 0.5 - 0.24).max(0.03),
                0.12,
                0.49,
                0.84,
                SurfaceKind::Counter,
            )
            .surface_at(
                (vw * 0.5 + 0.24).min(vw - 0.03),
                vw - 0.03,
                0.12,
                0.49,
                0.84,
                SurfaceKind::Counter,
            );
        let vf = self.against_wall(&vanity, 60);
        if let Some(f) = vf {
            if self.maybe(0.95) {
                let sink = Item::new("Sink", 0.44, 0.36)
                    .boxed(0.0, 0.44, 0.0, 0.36, 0.0, 0.03, ceramic)
                    .boxed(
                        0.05,
                        0.39,
                        0.05,
                        0.31,
                        0.03,
                        0.032,
                        Material::new([0.75, 0.78, 0.82], Pattern::Plain),
                    )
                    .cyl(
                        0.22,
                        0.03,
                        0.015,
                        0.03,
                        0.2,
                        Material::new(STEEL, Pattern::Metal),
                    )
                    .non_blocking();
                let sf = f.sub(vw * 0.5, 0.31, 0.44, 0.36, 0.84);
                self.commit(sink, sf);
            }
            if self.maybe(0.8) {
                let mirror = Item::new("Mirror", (vw - 0.1).max(0.45), 0.03)
                    .slab(
                        0.0,
                        0.7,
                        Material::new([0.75, 0.8, 0.82], Pattern::Glass).glowing(0.2),
                    )
                    .non_blocking();
                let mf = f.sub(vw * 0.5, 0.015, mirror.w, 0.03, 1.15);
                let parts = Self::world_parts(&mirror, &mf);
                if !self.overlaps_existing(&parts, 0.0) {
                    self.commit_parts(&mirror, mf, parts);
                }
            }
        } else if self.maybe(0.9) {
            let pedestal = Item::new("Sink", 0.5, 0.42)
                .cyl(0.25, 0.15, 0.08, 0.0, 0.78, ceramic)
                .boxed(0.0, 0.5, 0.0, 0.42, 0.78, 0.86, ceramic)
                .boxed(
                    0.05,
                    0.45,
                    0.08,
                    0.38,
                    0.86,
                    0.862,
                    Material::new([0.75, 0.78, 0.82], Pattern::Plain),
                )
                .surface_at(0.02, 0.48, 0.01, 0.07, 0.86, SurfaceKind::Counter);
            self.against_wall(&pedestal, 40);
        }
        // Toilet paper: on a wall holder beside the toilet, on the tank, or on the floor.
        if self.maybe(0.9) {
            let paper = Material::new([0.98, 0.98, 0.96], Pattern::Fabric).scaled(8.0);
            let roll = Item::new("ToiletPaper", 0.12, 0.12)
                .cyl(0.06, 0.06, 0.06, 0.0, 0.11, paper)
                .non_blocking();
            let mut done = false;
            if let Some(tf) = toilet_frame {
                if self.maybe(0.6) {
                    let side = if self.maybe(0.5) { -0.22 } else { 0.64 };
                    let hf = tf.sub(side, 0.1, 0.12, 0.12, 0.65);
                    let parts = Self::world_parts(&roll, &hf);
                    if !self.overlaps_existing(&parts, 0.01)
                        && self
                            .layout
                            .footprint
                            .contains(hf.point(0.06, 0.06)[0], hf.point(0.06, 0.06)[1])
                    {
                        self.commit_parts(&roll, hf, parts);
                        done = true;
                    }
                }
            }
            if !done && !self.on_surface(&roll, &[SurfaceKind::Tank, SurfaceKind::Counter], 20) {
                self.against_wall(
                    &Item {
                        blocks: true,
                        ..roll
                    },
                    30,
                );
            }
        }
        if self.maybe(0.9) {
            let n = self.rng.random_range(1..=2);
            for _ in 0..n {
                let bottle = Material::new(pick(self.rng, BRIGHT), Pattern::Plain);
                let soap = Item::new("SoapBottle", 0.08, 0.08)
                    .cyl(0.04, 0.04, 0.035, 0.0, 0.15, bottle)
                    .cyl(
                        0.04,
                        0.04,
                        0.012,
                        0.15,
                        0.2,
                        Material::new([0.95, 0.95, 0.95], Pattern::Plain),
                    )
                    .non_blocking();
                self.on_surface(&soap, &[SurfaceKind::Counter, SurfaceKind::Tank], 30);
            }
        }
        if self.maybe(0.7) {
            let towel = Material::new(
                pick(self.rng, FABRICS).map(|c| (c * 1.4).min(1.0)),
                Pattern::Fabric,
            )
            .scaled(6.0);
            let holder = Item::new("TowelHolder", 0.5, 0.08)
                .boxed(
                    0.0,
                    0.5,
                    0.0,
                    0.08,
                    0.45,
                    0.47,
                    Material::new(STEEL, Pattern::Metal),
                )
                .boxed(0.05, 0.45, 0.03, 0.06, 0.0, 0.45, towel)
                .non_blocking();
            self.on_wall(&holder, 1.0, 20);
        }
        if self.maybe(0.5) {
            let mat = Material::new([0.15, 0.45, 0.7], Pattern::Fabric).scaled(5.0);
            let rug = Item::new("BathMat", 0.7, 0.45)
                .slab(0.0, 0.008, mat)
                .non_blocking();
            self.in_middle(&rug, 20, 0.1);
        }
        if self.maybe(0.4) {
            let plunger = Item::new("Plunger", 0.12, 0.12)
                .cyl(
                    0.06,
                    0.06,
                    0.06,
                    0.0,
                    0.07,
                    Material::new([0.6, 0.1, 0.1], Pattern::Plain),
                )
                .cyl(
                    0.06,
                    0.06,
                    0.012,
                    0.07,
                    0.45,
                    Material::new([0.5, 0.35, 0.2], Pattern::Wood),
                );
            self.against_wall(&plunger, 20);
        }
        self.add_garbage_cans(0.7, 0.0);
        self.add_small_clutter(
            &[
                "SprayBottle",
                "Candle",
                "TissueBox",
                "Cloth",
                "HandTowel",
                "ScrubBrush",
            ],
            4,
            &[SurfaceKind::Counter, SurfaceKind::Tank],
        );
        if self.maybe(0.4) {
            self.add_windows(1);
        }
    }
}
