//! How a run's episodes are ordered and split (DESIGN.md §2.2, §4): [`Order`] fixes the greedy
//! cover's tie-breaking however the work was divided, [`Shard`] is one deterministic slice of
//! the episodes for `playsafe certify --shard I/N`. A leaf of certify's DAG: the survey records
//! the slice it took, the partial certificates ([`crate::shard`]) merge the slices.

use serde::{Deserialize, Serialize};

/// Where an episode sits in the input: the index of its file in the list certified and its
/// position in that file (0-based, in file order). Candidates are ordered by it, which fixes
/// the greedy cover's tie-breaking (DESIGN.md §2.2) however the work was split.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
pub struct Order {
    /// Index of the file in the list certified.
    pub file: usize,
    /// Position of the episode in its file.
    pub position: usize,
}

/// A deterministic slice of the episodes, `I/N`: the episodes whose global index `g` (counted
/// over all files in order) has `g mod N = I`. Round-robin, so shards get equal shares of
/// every file without knowing the episode counts in advance.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    /// `I`, `0 ≤ I < N`.
    pub index: usize,
    /// `N ≥ 1`.
    pub count: usize,
}

impl Shard {
    /// Whether the episode with global index `g` belongs to this shard.
    pub fn takes(&self, g: usize) -> bool {
        g % self.count == self.index
    }
}

impl std::fmt::Display for Shard {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

impl std::str::FromStr for Shard {
    type Err = String;
    /// `"I/N"` with `0 ≤ I < N` (e.g. a Slurm array task `$SLURM_ARRAY_TASK_ID/N`).
    fn from_str(s: &str) -> Result<Self, String> {
        let bad = || format!("shard {s:?}: expected I/N with 0 ≤ I < N, e.g. 0/4");
        let (i, n) = s.split_once('/').ok_or_else(bad)?;
        let index: usize = i.trim().parse().map_err(|_| bad())?;
        let count: usize = n.trim().parse().map_err(|_| bad())?;
        if count == 0 || index >= count {
            return Err(bad());
        }
        Ok(Shard { index, count })
    }
}
