//! The four ablations of the paper: ids as written in the run logs, names as the paper prints
//! them, and the colour each one has in every plot.

use std::fmt;

/// One of the paper's four experiments, in the order of the paper's appendix table.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Ablation {
    /// `base`: GarmNet.
    Base,
    /// `sc`: GarmNet (S.C.), the base model with the spatial constraint loss.
    Sc,
    /// `bridge`: GarmNet-B, the landmark class map fed into the garment localizer.
    Bridge,
    /// `ad`: GarmNet-B (A.D.), GarmNet-B trained on the balanced, augmented data.
    Ad,
}

impl Ablation {
    /// Every ablation, in the paper's appendix column order.
    pub const ALL: [Ablation; 4] = [Self::Base, Self::Sc, Self::Bridge, Self::Ad];

    /// The id of the `run` metadata record (`base`, `sc`, `bridge`, `ad`).
    pub fn id(self) -> &'static str {
        match self {
            Self::Base => "base",
            Self::Sc => "sc",
            Self::Bridge => "bridge",
            Self::Ad => "ad",
        }
    }

    /// The model name as the paper prints it.
    pub fn paper_name(self) -> &'static str {
        match self {
            Self::Base => "GarmNet",
            Self::Sc => "GarmNet (S.C.)",
            Self::Bridge => "GarmNet-B",
            Self::Ad => "GarmNet-B (A.D.)",
        }
    }

    /// Parses a run-log id.
    pub fn from_id(id: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|a| a.id() == id)
    }

    /// Index in [`Self::ALL`].
    pub fn index(self) -> usize {
        self as usize
    }

    /// The plot colour (red, green, blue), from the colour-blind-safe Okabe-Ito palette.
    pub fn rgb(self) -> (u8, u8, u8) {
        match self {
            Self::Base => (0, 114, 178),
            Self::Sc => (230, 159, 0),
            Self::Bridge => (0, 158, 115),
            Self::Ad => (204, 121, 167),
        }
    }
}

impl fmt::Display for Ablation {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.id())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ids_round_trip_and_unknown_ids_are_none() {
        for a in Ablation::ALL {
            assert_eq!(Ablation::from_id(a.id()), Some(a));
            assert_eq!(Ablation::ALL[a.index()], a);
        }
        assert_eq!(Ablation::from_id("GarmNet"), None);
        assert_eq!(Ablation::from_id("Base"), None);
    }
}
