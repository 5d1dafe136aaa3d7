//! The paper's four ablations: the ids run names and run logs use, the names the paper
//! prints, and what each one switches on. Training (`garm-model`) and the report
//! (`garm-report`) share this one definition.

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
    /// Every ablation, in the paper's order.
    pub const ALL: [Ablation; 4] = [Self::Base, Self::Sc, Self::Bridge, Self::Ad];

    /// The id of run names and of the run log's `run` record (`base`, `sc`, `bridge`,
    /// `ad`).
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

    /// One line on what the ablation is (the `--ablation` help of `garm train`).
    pub fn description(self) -> &'static str {
        match self {
            Self::Base => "GarmNet: trunk + landmark detector + garment localizer, joint training",
            Self::Sc => "GarmNet (S.C.): base + the spatial one-landmark-per-class loss",
            Self::Bridge => {
                "GarmNet-B: base + the bridge from landmark probabilities to the localizer"
            }
            Self::Ad => "GarmNet-B (A.D.): bridge trained on the balanced, noise-augmented bundle",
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

    /// Whether the model has the bridge (GarmNet-B and GarmNet-B (A.D.)).
    pub fn has_bridge(self) -> bool {
        matches!(self, Self::Bridge | Self::Ad)
    }

    /// Whether the model trains with the spatial-constraint loss (GarmNet (S.C.)).
    pub fn has_spatial_constraint(self) -> bool {
        matches!(self, Self::Sc)
    }

    /// Whether the ablation trains on an augmented bundle (GarmNet-B (A.D.)).
    pub fn needs_augmented_data(self) -> bool {
        matches!(self, Self::Ad)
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
            assert_eq!(a.to_string(), a.id());
        }
        assert_eq!(Ablation::from_id("GarmNet"), None);
        assert_eq!(Ablation::from_id("Base"), None);
    }

    #[test]
    fn switches_follow_the_paper() {
        // The paper: the bridge in GarmNet-B and its A.D. variant, the spatial constraint
        // only in GarmNet (S.C.), augmented data only in A.D.
        let on = |f: fn(Ablation) -> bool| {
            Ablation::ALL
                .into_iter()
                .filter(|a| f(*a))
                .collect::<Vec<_>>()
        };
        assert_eq!(on(Ablation::has_bridge), [Ablation::Bridge, Ablation::Ad]);
        assert_eq!(on(Ablation::has_spatial_constraint), [Ablation::Sc]);
        assert_eq!(on(Ablation::needs_augmented_data), [Ablation::Ad]);
    }
}
