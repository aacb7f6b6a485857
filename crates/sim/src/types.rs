//! The vocabulary of the discrete AI2-THOR set-up: room types, actions and state keys.

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

/// Grid step of the discrete world in metres (AI2-THOR `gridSize`).
pub const GRID_STEP: f32 = 0.25;
/// Rotation step of RotateLeft / RotateRight in degrees.
pub const ROTATION_STEP: u16 = 45;
/// Largest |x| or |z| a state key may have, in metres.
pub const MAX_COORDINATE: f64 = 10_000.0;
/// Camera horizons (degrees below level) the agent can take.
pub const HORIZONS: [u8; 2] = [0, 30];

/// The four AI2-THOR room types.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub enum RoomType {
    /// Kitchens: FloorPlan1-30.
    Kitchen,
    /// Living rooms: FloorPlan201-230.
    LivingRoom,
    /// Bedrooms: FloorPlan301-330.
    Bedroom,
    /// Bathrooms: FloorPlan401-430.
    Bathroom,
}

impl RoomType {
    /// Every room type, in FloorPlan order.
    pub const ALL: [RoomType; 4] = [
        RoomType::Kitchen,
        RoomType::LivingRoom,
        RoomType::Bedroom,
        RoomType::Bathroom,
    ];

    /// First FloorPlan number of this type minus one (kitchens 1-30, living rooms 201-230, ...).
    pub fn floorplan_base(self) -> u32 {
        match self {
            RoomType::Kitchen => 0,
            RoomType::LivingRoom => 200,
            RoomType::Bedroom => 300,
            RoomType::Bathroom => 400,
        }
    }

    /// The room type of an AI2-THOR FloorPlan number (1-30, 201-230, 301-330, 401-430).
    pub fn of_floorplan(number: u32) -> Option<RoomType> {
        match number {
            1..=99 => Some(RoomType::Kitchen),
            201..=299 => Some(RoomType::LivingRoom),
            301..=399 => Some(RoomType::Bedroom),
            401..=499 => Some(RoomType::Bathroom),
            _ => None,
        }
    }

    /// The type's name as AI2-THOR writes it ("LivingRoom").
    pub fn name(self) -> &'static str {
        match self {
            RoomType::Kitchen => "Kitchen",
            RoomType::LivingRoom => "LivingRoom",
            RoomType::Bedroom => "Bedroom",
            RoomType::Bathroom => "Bathroom",
        }
    }
}

impl fmt::Display for RoomType {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for RoomType {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let norm: String = s
            .chars()
            .filter(|c| c.is_ascii_alphanumeric())
            .collect::<String>()
            .to_ascii_lowercase();
        match norm.as_str() {
            "kitchen" | "kitchens" => Ok(RoomType::Kitchen),
            "livingroom" | "livingrooms" | "living" => Ok(RoomType::LivingRoom),
            "bedroom" | "bedrooms" => Ok(RoomType::Bedroom),
            "bathroom" | "bathrooms" => Ok(RoomType::Bathroom),
            _ => Err(format!(
                "unknown room type {s:?} (expected kitchen, living_room, bedroom or bathroom)"
            )),
        }
    }
}

/// The six actions, in SAVN's order (the policy's output index).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Action {
    /// One grid step forward along the heading (diagonal headings move one step on both
    /// axes); fails when the cell is not reachable or a diagonal would cut a corner.
    MoveAhead = 0,
    /// Turn 45 degrees to the left.
    RotateLeft = 1,
    /// Turn 45 degrees to the right.
    RotateRight = 2,
    /// Tilt the camera up 30 degrees, back to level; fails when already level.
    LookUp = 3,
    /// Tilt the camera down 30 degrees below level; fails when already there.
    LookDown = 4,
    /// Declare the target found: ends a navigation episode, leaves the state unchanged.
    Done = 5,
}

impl Action {
    /// Every action, in SAVN's order (index = policy output).
    pub const ALL: [Action; 6] = [
        Action::MoveAhead,
        Action::RotateLeft,
        Action::RotateRight,
        Action::LookUp,
        Action::LookDown,
        Action::Done,
    ];
    /// The actions that change the state (all but Done).
    pub const MOVES: [Action; 5] = [
        Action::MoveAhead,
        Action::RotateLeft,
        Action::RotateRight,
        Action::LookUp,
        Action::LookDown,
    ];
    /// Number of actions.
    pub const COUNT: usize = 6;

    /// The action's index in SAVN's order (MoveAhead 0 ... Done 5).
    pub fn index(self) -> usize {
        self as usize
    }

    /// The action of index `i` in SAVN's order, if there is one.
    pub fn from_index(i: usize) -> Option<Action> {
        Action::ALL.get(i).copied()
    }

    /// The action's AI2-THOR name ("MoveAhead").
    pub fn name(self) -> &'static str {
        match self {
            Action::MoveAhead => "MoveAhead",
            Action::RotateLeft => "RotateLeft",
            Action::RotateRight => "RotateRight",
            Action::LookUp => "LookUp",
            Action::LookDown => "LookDown",
            Action::Done => "Done",
        }
    }
}

impl fmt::Display for Action {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Action {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Action::ALL
            .iter()
            .copied()
            .find(|a| a.name().eq_ignore_ascii_case(s))
            .ok_or_else(|| format!("unknown action {s:?}"))
    }
}

/// A position of the discrete grid, in grid steps (x = `ix * GRID_STEP` metres).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub struct GridPos {
    /// x in grid steps.
    pub ix: i32,
    /// z in grid steps.
    pub iz: i32,
}

impl GridPos {
    /// The position (`ix`, `iz`) in grid steps.
    pub fn new(ix: i32, iz: i32) -> Self {
        GridPos { ix, iz }
    }
    /// x in metres.
    pub fn x(self) -> f32 {
        self.ix as f32 * GRID_STEP
    }
    /// z in metres.
    pub fn z(self) -> f32 {
        self.iz as f32 * GRID_STEP
    }
    /// The grid position nearest to a point in metres.
    pub fn from_metres(x: f32, z: f32) -> Self {
        GridPos {
            ix: (x / GRID_STEP).round() as i32,
            iz: (z / GRID_STEP).round() as i32,
        }
    }
}

/// One discrete agent state: position, heading (degrees, 0 = +z, 90 = +x as in Unity)
/// and camera horizon (degrees below level).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct StateKey {
    /// Position on the grid.
    pub pos: GridPos,
    /// Heading in degrees, a multiple of 45 in 0..360; 0 = +z, 90 = +x.
    pub rotation: u16,
    /// Camera horizon in degrees below level: 0 or 30.
    pub horizon: u8,
}

impl StateKey {
    /// The state at `pos` with this heading and horizon (degrees; not checked).
    pub fn new(pos: GridPos, rotation: u16, horizon: u8) -> Self {
        StateKey {
            pos,
            rotation,
            horizon,
        }
    }

    /// Grid displacement of one MoveAhead at this heading: diagonals move (+-1, +-1).
    pub fn forward_step(self) -> (i32, i32) {
        match self.rotation {
            0 => (0, 1),
            45 => (1, 1),
            90 => (1, 0),
            135 => (1, -1),
            180 => (0, -1),
            225 => (-1, -1),
            270 => (-1, 0),
            315 => (-1, 1),
            r => unreachable!("rotation {r} is not a multiple of 45"),
        }
    }

    /// The state after `action` if nothing blocks it (moves are checked by the state graph).
    pub fn apply_unchecked(self, action: Action) -> StateKey {
        let mut s = self;
        match action {
            Action::MoveAhead => {
                let (dx, dz) = self.forward_step();
                s.pos = GridPos::new(self.pos.ix + dx, self.pos.iz + dz);
            }
            Action::RotateLeft => s.rotation = (self.rotation + 360 - ROTATION_STEP) % 360,
            Action::RotateRight => s.rotation = (self.rotation + ROTATION_STEP) % 360,
            Action::LookUp => s.horizon = self.horizon.saturating_sub(30),
            Action::LookDown => s.horizon = (self.horizon + 30).min(30),
            Action::Done => {}
        }
        s
    }
}

impl fmt::Display for StateKey {
    /// SAVN's key format: `"{x:.2f}|{z:.2f}|{rotation}|{horizon}"`.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{:.2}|{:.2}|{}|{}",
            self.pos.x(),
            self.pos.z(),
            self.rotation,
            self.horizon
        )
    }
}

/// Why a state-key string did not parse.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("bad state key {key:?}: {reason}")]
pub struct StateKeyError {
    /// The string that did not parse.
    pub key: String,
    /// What is wrong with it.
    pub reason: String,
}

impl FromStr for StateKey {
    type Err = StateKeyError;

    /// Accepts SAVN keys: 2-decimal metres, rotations in multiples of 45 (also written as
    /// `90.0`), horizons 0 or 30 (330 is read as -30 and refused).
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let err = |reason: &str| StateKeyError {
            key: s.to_string(),
            reason: reason.to_string(),
        };
        let parts: Vec<&str> = s.trim().split('|').collect();
        if parts.len() != 4 {
            return Err(err("expected 4 fields x|z|rotation|horizon"));
        }
        let num = |t: &str, what: &str| -> Result<f64, StateKeyError> {
            t.trim()
                .parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| err(&format!("{what} {t:?} is not a number")))
        };
        let x = num(parts[0], "x")?;
        let z = num(parts[1], "z")?;
        let rot = num(parts[2], "rotation")?;
        let hor = num(parts[3], "horizon")?;
        // Rooms are metres across: far-out coordinates are corrupt input, and refusing them
        // keeps grid arithmetic (i32 steps) far from overflow.
        if x.abs() > MAX_COORDINATE || z.abs() > MAX_COORDINATE {
            return Err(err(&format!(
                "position is more than {MAX_COORDINATE} m from the origin"
            )));
        }
        let on_grid =
            |v: f64| ((v / GRID_STEP as f64) - (v / GRID_STEP as f64).round()).abs() < 0.05;
        if !on_grid(x) || !on_grid(z) {
            return Err(err("position is not on the 0.25 m grid"));
        }
        let rot_i = rot.round() as i64;
        if (rot - rot_i as f64).abs() > 1e-3 || rot_i.rem_euclid(45) != 0 {
            return Err(err("rotation is not a multiple of 45 degrees"));
        }
        let hor_i = hor.round() as i64;
        if !(hor_i == 0 || hor_i == 30) || (hor - hor_i as f64).abs() > 1e-3 {
            return Err(err("horizon must be 0 or 30"));
        }
        Ok(StateKey {
            pos: GridPos::from_metres(x as f32, z as f32),
            rotation: rot_i.rem_euclid(360) as u16,
            horizon: hor_i as u8,
        })
    }
}

impl Serialize for StateKey {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(self)
    }
}

impl<'de> Deserialize<'de> for StateKey {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let s = String::deserialize(d)?;
        s.parse().map_err(serde::de::Error::custom)
    }
}

/// A room: an AI2-THOR floor plan `FloorPlanN` (also accepting SAVN's folder names,
/// `FloorPlanN_physics`), the 120 built-in rooms among them, or a generated training room
/// `Gen-Kitchen-00042` (see [`SceneId::generated`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct SceneId {
    // Field order is the sort order: floor plans first (by number), then generated rooms
    // by type and index.
    generated: bool,
    room_type: RoomType,
    index: u32,
}

/// The largest index of a generated room within its type (five digits in its name).
pub const MAX_GENERATED_INDEX: u32 = 99_999;

/// Where the generated rooms' seed keys begin: far above every FloorPlan number (at most
/// 499), so no generated room draws the random stream of a floor plan.
const GENERATED_SEED_BASE: u64 = 1_000_000;

impl SceneId {
    /// The scene `FloorPlan{number}`, if the number falls in a room type's range.
    pub fn new(number: u32) -> Option<Self> {
        let room_type = RoomType::of_floorplan(number)?;
        Some(SceneId {
            generated: false,
            room_type,
            index: number - room_type.floorplan_base(),
        })
    }
    /// Scene `index_in_type` (1-30) of a room type, e.g. `of(Bedroom, 1)` = FloorPlan301.
    pub fn of(room_type: RoomType, index_in_type: u32) -> Self {
        SceneId {
            generated: false,
            room_type,
            index: index_in_type,
        }
    }
    /// Generated training room `index` (1-[`MAX_GENERATED_INDEX`]) of a room type,
    /// `Gen-{Type}-{index:05}`: drawn by the same generator as the built-in rooms from a
    /// seed no floor plan uses, so it is none of them.
    pub fn generated(room_type: RoomType, index: u32) -> Option<Self> {
        (1..=MAX_GENERATED_INDEX)
            .contains(&index)
            .then_some(SceneId {
                generated: true,
                room_type,
                index,
            })
    }
    /// The scene's room type.
    pub fn room_type(self) -> RoomType {
        self.room_type
    }
    /// 1-30 within the room type for the built-in rooms; a generated room's index.
    pub fn index_in_type(self) -> u32 {
        self.index
    }
    /// Whether this is a generated training room (not an AI2-THOR floor plan).
    pub fn is_generated(self) -> bool {
        self.generated
    }
    /// The AI2-THOR FloorPlan number (None for a generated room).
    pub fn floorplan(self) -> Option<u32> {
        (!self.generated).then(|| self.room_type.floorplan_base() + self.index)
    }
    /// The key every random stream of this room is seeded from (its generation, its
    /// episodes, its exploration starts): the FloorPlan number, or for a generated room a
    /// number above [`GENERATED_SEED_BASE`] unique to its type and index.
    pub fn seed_key(self) -> u64 {
        match self.floorplan() {
            Some(n) => n as u64,
            None => {
                let ordinal = RoomType::ALL
                    .iter()
                    .position(|&t| t == self.room_type)
                    .expect("a room type") as u64;
                GENERATED_SEED_BASE + ordinal * (MAX_GENERATED_INDEX as u64 + 1) + self.index as u64
            }
        }
    }
    /// The scene's name: "FloorPlan{number}" (AI2-THOR's), or "Gen-{Type}-{index:05}".
    pub fn name(self) -> String {
        self.to_string()
    }
    /// All 120 built-in scenes, in type order.
    pub fn all() -> impl Iterator<Item = SceneId> {
        RoomType::ALL
            .into_iter()
            .flat_map(|t| (1..=30).map(move |i| SceneId::of(t, i)))
    }
}

impl fmt::Display for SceneId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.floorplan() {
            Some(n) => write!(f, "FloorPlan{n}"),
            None => write!(f, "Gen-{}-{:05}", self.room_type, self.index),
        }
    }
}

impl FromStr for SceneId {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let t = s.trim();
        let t = t.strip_suffix("_physics").unwrap_or(t);
        if let Some(rest) = t.strip_prefix("Gen-") {
            let bad = || {
                format!(
                    "bad generated room name {s:?} (expected Gen-<Type>-<index>, e.g. Gen-Kitchen-00042)"
                )
            };
            let (ty, index) = rest.split_once('-').ok_or_else(bad)?;
            let room_type: RoomType = ty.parse().map_err(|_| bad())?;
            if room_type.name() != ty || index.len() != 5 {
                return Err(bad());
            }
            let index: u32 = index.parse().map_err(|_| bad())?;
            return SceneId::generated(room_type, index).ok_or_else(bad);
        }
        let digits = t
            .strip_prefix("FloorPlan")
            .or_else(|| t.strip_prefix("floorplan"))
            .unwrap_or(t);
        let number: u32 = digits
            .parse()
            .map_err(|_| format!("bad scene name {s:?} (expected FloorPlanN, e.g. FloorPlan26, or a generated room Gen-Kitchen-00042)"))?;
        SceneId::new(number).ok_or_else(|| {
            format!("scene number {number} in {s:?} is not an AI2-THOR floor plan (1-30, 201-230, 301-330, 401-430)")
        })
    }
}

impl Serialize for SceneId {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(self)
    }
}

impl<'de> Deserialize<'de> for SceneId {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let s = String::deserialize(d)?;
        s.parse().map_err(serde::de::Error::custom)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn state_key_round_trips_through_savn_format() {
        let k = StateKey::new(GridPos::new(-5, 8), 135, 0);
        assert_eq!(k.to_string(), "-1.25|2.00|135|0");
        assert_eq!("-1.25|2.00|135|0".parse::<StateKey>().unwrap(), k);
        assert_eq!("-1.25|2.00|135.0|0.0".parse::<StateKey>().unwrap(), k);
    }

    #[test]
    fn bad_state_keys_are_refused_with_the_key() {
        for bad in [
            "1e308|0|0|0",
            "0|-1e12|0|0",
            "1|2|3",
            "a|0|0|0",
            "0.10|0|0|0",
            "0|0|10|0",
            "0|0|0|60",
            "0|0|0|nan",
        ] {
            let e = bad.parse::<StateKey>().unwrap_err();
            assert_eq!(e.key, bad);
        }
    }

    #[test]
    fn rotate_left_then_right_is_identity() {
        for r in (0..360).step_by(45) {
            let k = StateKey::new(GridPos::new(0, 0), r as u16, 0);
            assert_eq!(
                k.apply_unchecked(Action::RotateLeft)
                    .apply_unchecked(Action::RotateRight),
                k
            );
            assert_eq!(
                k.apply_unchecked(Action::RotateRight)
                    .apply_unchecked(Action::RotateLeft),
                k
            );
        }
    }

    #[test]
    fn scene_names_parse() {
        assert_eq!(
            "FloorPlan1_physics".parse::<SceneId>().unwrap().floorplan(),
            Some(1)
        );
        assert!("FloorPlan150".parse::<SceneId>().is_err());
        let g = SceneId::generated(RoomType::LivingRoom, 42).unwrap();
        assert_eq!(g.name(), "Gen-LivingRoom-00042");
        assert_eq!("Gen-LivingRoom-00042".parse::<SceneId>().unwrap(), g);
        assert_eq!(g.floorplan(), None);
        for bad in [
            "Gen-Kitchen-0",
            "Gen-Kitchen-00000",
            "Gen-kitchen-00001",
            "Gen-Attic-00001",
            "Gen-Kitchen",
        ] {
            assert!(bad.parse::<SceneId>().is_err(), "{bad}");
        }
    }
}
