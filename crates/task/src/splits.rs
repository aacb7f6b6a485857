//! Which rooms are for training, validation and testing.

use std::fmt;
use std::str::FromStr;

use navmem_sim::types::MAX_GENERATED_INDEX;
use navmem_sim::{RoomType, SceneId};
use serde::{Deserialize, Serialize};

/// Which split a scene belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Split {
    /// Training scenes.
    Train,
    /// Validation scenes.
    Val,
    /// Test scenes.
    Test,
}

impl Split {
    /// The split's name in lower case ("train", "val", "test").
    pub fn name(self) -> &'static str {
        match self {
            Split::Train => "train",
            Split::Val => "val",
            Split::Test => "test",
        }
    }
}

impl fmt::Display for Split {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Split {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.to_ascii_lowercase().as_str() {
            "train" => Ok(Split::Train),
            "val" | "valid" | "validation" => Ok(Split::Val),
            "test" => Ok(Split::Test),
            _ => Err(format!("unknown split {s:?} (expected train, val or test)")),
        }
    }
}

/// How scene numbers 1-30 of each type are divided into splits.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SplitScheme {
    /// The paper's: 1-20 train, 21-25 val, 26-30 test.
    #[default]
    Paper,
    /// SAVN's: 1-20 train, odd 21-29 val, even 22-30 test.
    Savn,
}

impl SplitScheme {
    /// The split of a scene (a generated room is always a training room).
    pub fn split_of(self, scene: SceneId) -> Split {
        if scene.is_generated() {
            return Split::Train;
        }
        match (self, scene.index_in_type()) {
            (_, 0..=20) => Split::Train,
            (SplitScheme::Paper, 21..=25) => Split::Val,
            (SplitScheme::Paper, _) => Split::Test,
            (SplitScheme::Savn, i) if i % 2 == 1 => Split::Val,
            (SplitScheme::Savn, _) => Split::Test,
        }
    }

    /// The built-in scenes of `split`, in type order.
    pub fn scenes(self, split: Split) -> Vec<SceneId> {
        SceneId::all()
            .filter(|&s| self.split_of(s) == split)
            .collect()
    }
}

impl FromStr for SplitScheme {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.to_ascii_lowercase().as_str() {
            "paper" => Ok(SplitScheme::Paper),
            "savn" => Ok(SplitScheme::Savn),
            _ => Err(format!(
                "unknown split scheme {s:?} (expected paper or savn)"
            )),
        }
    }
}

/// The largest generated training set: [`MAX_GENERATED_INDEX`] rooms of each type.
pub const MAX_TRAINING_ROOMS: usize = 4 * MAX_GENERATED_INDEX as usize;

/// A training set of `n` generated rooms (`Gen-Kitchen-00001`, ...) in the built-in
/// training split's proportions: a quarter of each room type, the first types in
/// [`RoomType::ALL`] taking one more where `n` is not a multiple of four. The same `n`
/// always gives the same rooms, and a larger set holds every room of a smaller one, so
/// their feature caches are shared. The validation and test rooms stay the named ones.
pub fn generated_training_rooms(n: usize) -> Result<Vec<SceneId>, String> {
    if !(RoomType::ALL.len()..=MAX_TRAINING_ROOMS).contains(&n) {
        return Err(format!(
            "{n} generated training rooms: expected 4 to {MAX_TRAINING_ROOMS} (at least one of each room type)"
        ));
    }
    let types = RoomType::ALL.len();
    Ok(RoomType::ALL
        .into_iter()
        .enumerate()
        .flat_map(|(k, t)| {
            let count = n / types + usize::from(k < n % types);
            (1..=count as u32).map(move |i| SceneId::generated(t, i).expect("index in range"))
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn splits_follow_the_paper_and_savn() {
        let s = |n: u32, sch: SplitScheme| sch.split_of(SceneId::new(n).unwrap());
        assert_eq!(s(20, SplitScheme::Paper), Split::Train);
        assert_eq!(s(221, SplitScheme::Paper), Split::Val);
        assert_eq!(s(326, SplitScheme::Paper), Split::Test);
        assert_eq!(s(421, SplitScheme::Savn), Split::Val);
        assert_eq!(s(422, SplitScheme::Savn), Split::Test);

        assert_eq!(SplitScheme::Paper.scenes(Split::Train).len(), 80);
        assert_eq!(SplitScheme::Paper.scenes(Split::Val).len(), 20);
        assert_eq!(SplitScheme::Paper.scenes(Split::Test).len(), 20);
        assert_eq!(
            SplitScheme::Paper.split_of(SceneId::new(26).unwrap()),
            Split::Test
        );
        assert_eq!(
            SplitScheme::Savn.split_of(SceneId::new(226).unwrap()),
            Split::Test
        );
        assert_eq!(
            SplitScheme::Savn.split_of(SceneId::new(227).unwrap()),
            Split::Val
        );
    }
}
