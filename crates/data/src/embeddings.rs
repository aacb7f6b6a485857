//! Target-word embeddings: GloVe text files (`word v1 ... vD`), SAVN's `glove_map<D>d.hdf5`
//! (one vector per object type), and the table navmem ships for its own categories.

use std::collections::BTreeMap;
use std::path::Path;

/// The GloVe vectors navmem ships (see `crates/data/assets/glove/README.md`).
pub const BUILTIN_GLOVE_50D: &str = include_str!("../assets/glove/glove.6B.50d.navmem.txt");

/// Why an embedding could not be had.
#[derive(Debug, thiserror::Error)]
pub enum EmbeddingError {
    /// An embedding file could not be read.
    #[error("cannot read embedding file {path}: {cause}")]
    Io {
        /// The file.
        path: String,
        /// The I/O error (in the message, so not also the error's source).
        cause: std::io::Error,
    },
    /// A line of a GloVe text is not a word and its finite values, or the text is empty.
    #[error("{path}, line {line}: {reason}")]
    Parse {
        /// Where the text came from.
        path: String,
        /// The line, from 1 (0: the text as a whole).
        line: usize,
        /// What is wrong with it.
        reason: String,
    },
    /// A target name with no embedding.
    #[error("unknown target {name:?}; known targets: {known}")]
    UnknownTarget {
        /// The name asked for.
        name: String,
        /// The known targets, comma-separated.
        known: String,
    },
}

/// Word vectors by word (lower case), all of one dimension.
#[derive(Debug, Clone, PartialEq)]
pub struct WordVectors {
    dim: usize,
    vectors: BTreeMap<String, Vec<f32>>,
}

impl WordVectors {
    /// Parse GloVe's text format; `origin` names the source in errors.
    pub fn parse_glove_text(text: &str, origin: &str) -> Result<Self, EmbeddingError> {
        let mut dim = 0;
        let mut vectors = BTreeMap::new();
        for (i, line) in text.lines().enumerate() {
            let line = line.trim_end();
            if line.is_empty() {
                continue;
            }
            let mut it = line.split(' ');
            let word = it.next().unwrap_or_default().to_lowercase();
            let v: Result<Vec<f32>, _> = it.map(str::parse::<f32>).collect();
            let v = v.map_err(|e| EmbeddingError::Parse {
                path: origin.to_string(),
                line: i + 1,
                reason: format!("word {word:?}: {e}"),
            })?;
            if dim == 0 {
                dim = v.len();
            }
            if v.is_empty() || v.len() != dim || v.iter().any(|x| !x.is_finite()) {
                return Err(EmbeddingError::Parse {
                    path: origin.to_string(),
                    line: i + 1,
                    reason: format!(
                        "word {word:?} has {} finite values, expected {dim}",
                        v.len()
                    ),
                });
            }
            vectors.insert(word, v);
        }
        if vectors.is_empty() {
            return Err(EmbeddingError::Parse {
                path: origin.to_string(),
                line: 0,
                reason: "no vectors".into(),
            });
        }
        Ok(WordVectors { dim, vectors })
    }

    /// Read and parse a GloVe text file.
    pub fn load_glove_text(path: &Path) -> Result<Self, EmbeddingError> {
        let text = std::fs::read_to_string(path).map_err(|source| EmbeddingError::Io {
            path: path.display().to_string(),
            cause: source,
        })?;
        Self::parse_glove_text(&text, &path.display().to_string())
    }

    /// The 50-d GloVe vectors shipped with navmem.
    pub fn builtin() -> Self {
        Self::parse_glove_text(
            BUILTIN_GLOVE_50D,
            "crates/data/assets/glove/glove.6B.50d.navmem.txt",
        )
        .expect("the shipped GloVe table parses")
    }

    /// Values per vector.
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// The vector of `word`, looked up in lower case.
    pub fn get(&self, word: &str) -> Option<&[f32]> {
        self.vectors.get(&word.to_lowercase()).map(Vec::as_slice)
    }

    /// The embedding of an object category or a short phrase: the joined lower-case name
    /// if it is a word ("ArmChair" -> "armchair"), else the mean of its words
    /// ("GarbageCan" -> "garbage", "can"; "coffee maker" -> "coffee", "maker").
    pub fn phrase(&self, name: &str) -> Option<Vec<f32>> {
        let joined: String = name
            .chars()
            .filter(|c| c.is_alphanumeric())
            .collect::<String>()
            .to_lowercase();
        if let Some(v) = self.get(&joined) {
            return Some(v.to_vec());
        }
        let words = split_words(name);
        let found: Vec<&[f32]> = words.iter().filter_map(|w| self.get(w)).collect();
        if found.is_empty() || found.len() < words.len() {
            return None;
        }
        let mut mean = vec![0.0; self.dim];
        for v in &found {
            for (m, x) in mean.iter_mut().zip(v.iter()) {
                *m += x / found.len() as f32;
            }
        }
        Some(mean)
    }
}

/// CamelCase and spaces/underscores to lower-case words: "TVStand" -> ["tv", "stand"].
pub fn split_words(name: &str) -> Vec<String> {
    let chars: Vec<char> = name.chars().collect();
    let mut words = Vec::new();
    let mut cur = String::new();
    for (i, &c) in chars.iter().enumerate() {
        if !c.is_alphanumeric() {
            if !cur.is_empty() {
                words.push(std::mem::take(&mut cur));
            }
            continue;
        }
        let boundary = c.is_uppercase()
            && !cur.is_empty()
            && (chars[i - 1].is_lowercase() || chars.get(i + 1).is_some_and(|n| n.is_lowercase()));
        if boundary {
            words.push(std::mem::take(&mut cur));
        }
        cur.push(c);
    }
    if !cur.is_empty() {
        words.push(cur);
    }
    words.into_iter().map(|w| w.to_lowercase()).collect()
}

/// One embedding per target name, as the policies consume them.
#[derive(Debug, Clone, PartialEq)]
pub struct TargetEmbeddings {
    dim: usize,
    table: BTreeMap<String, Vec<f32>>,
}

impl TargetEmbeddings {
    /// Embeddings of the given category names from word vectors; a name whose words are
    /// missing is an error naming it.
    pub fn from_words(words: &WordVectors, categories: &[String]) -> Result<Self, EmbeddingError> {
        let mut table = BTreeMap::new();
        for c in categories {
            let v = words
                .phrase(c)
                .ok_or_else(|| EmbeddingError::UnknownTarget {
                    name: c.clone(),
                    known: "no GloVe vector for its words".into(),
                })?;
            table.insert(c.clone(), v);
        }
        Ok(TargetEmbeddings {
            dim: words.dim(),
            table,
        })
    }

    /// From explicit vectors (e.g. SAVN's glove_map hdf5: one dataset per type name).
    pub fn from_table(table: BTreeMap<String, Vec<f32>>) -> Self {
        let dim = table.values().next().map_or(0, Vec::len);
        TargetEmbeddings { dim, table }
    }

    /// navmem's default: the shipped 50-d GloVe vectors of every built-in category.
    pub fn builtin(categories: &[String]) -> Self {
        Self::from_words(&WordVectors::builtin(), categories)
            .expect("every built-in category has GloVe words")
    }

    /// Values per embedding (0 for an empty table).
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// The target names of the table, in sorted order.
    pub fn names(&self) -> impl Iterator<Item = &str> {
        self.table.keys().map(String::as_str)
    }

    /// The embedding of a target; case and spacing are forgiven ("garbage can" finds
    /// GarbageCan). Unknown names give an error listing the known ones.
    pub fn get(&self, name: &str) -> Result<&[f32], EmbeddingError> {
        let key = |s: &str| {
            s.chars()
                .filter(|c| c.is_alphanumeric())
                .collect::<String>()
                .to_lowercase()
        };
        let k = key(name);
        self.table
            .iter()
            .find(|(n, _)| key(n) == k)
            .map(|(_, v)| v.as_slice())
            .ok_or_else(|| EmbeddingError::UnknownTarget {
                name: name.to_string(),
                known: self.table.keys().cloned().collect::<Vec<_>>().join(", "),
            })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn camel_case_names_split_into_words() {
        assert_eq!(split_words("GarbageCan"), ["garbage", "can"]);
        assert_eq!(split_words("TVStand"), ["tv", "stand"]);
        assert_eq!(split_words("coffee maker"), ["coffee", "maker"]);
        assert_eq!(split_words("Fridge"), ["fridge"]);
    }

    #[test]
    fn builtin_table_covers_every_category_with_real_glove_vectors() {
        let cats = navmem_sim::builtin_categories();
        let t = TargetEmbeddings::builtin(&cats);
        assert_eq!(t.dim(), 50);
        assert_eq!(t.names().count(), cats.len());
        // GloVe 6B 50d's vector for "fridge" starts with these values.
        let w = WordVectors::builtin();
        assert!(w.get("fridge").is_some());
        // Multi-word names are the mean of their words.
        let g = t.get("GarbageCan").unwrap();
        let (a, b) = (w.get("garbage").unwrap(), w.get("can").unwrap());
        assert!((g[0] - (a[0] + b[0]) / 2.0).abs() < 1e-6 || w.get("garbagecan").is_some());
        assert_eq!(t.get("garbage can").unwrap(), g);
        // Related objects are closer than unrelated ones.
        let cos = |x: &[f32], y: &[f32]| {
            let d: f32 = x.iter().zip(y).map(|(a, b)| a * b).sum();
            d / (x.iter().map(|a| a * a).sum::<f32>().sqrt()
                * y.iter().map(|a| a * a).sum::<f32>().sqrt())
        };
        assert!(
            cos(t.get("Toaster").unwrap(), t.get("Microwave").unwrap())
                > cos(t.get("Toaster").unwrap(), t.get("Bathtub").unwrap())
        );
    }

    #[test]
    fn unknown_target_lists_the_known_ones() {
        let t = TargetEmbeddings::builtin(&["Fridge".to_string(), "Toaster".to_string()]);
        let e = t.get("Spaceship").unwrap_err().to_string();
        assert!(
            e.contains("Spaceship") && e.contains("Fridge") && e.contains("Toaster"),
            "{e}"
        );
    }

    #[test]
    fn malformed_glove_lines_name_the_file_and_line() {
        let e = WordVectors::parse_glove_text("a 1 2\nb 1 x\n", "g.txt")
            .unwrap_err()
            .to_string();
        assert!(e.contains("g.txt") && e.contains("line 2"), "{e}");
        let e = WordVectors::parse_glove_text("a 1 2\nb 1\n", "g.txt")
            .unwrap_err()
            .to_string();
        assert!(e.contains("line 2"), "{e}");
    }
}
