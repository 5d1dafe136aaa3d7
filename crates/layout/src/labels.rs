//! What is written beside each landmark: nothing, its key or its full name.

/// What is written beside each point (`--labels none|short|full`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
pub enum Labels {
    /// Nothing: points only (the legend still maps colours to names).
    None,
    /// The landmark's short key (`LSO`: `garm_taxonomy::landmark_key`), explained in the
    /// legend.
    #[default]
    Short,
    /// The landmark's full name (`left-sleeve-outer`).
    Full,
}

impl Labels {
    /// The label of a landmark whose short key is `key` and name `name`; empty for
    /// [`Labels::None`].
    pub fn text<'a>(self, key: &'a str, name: &'a str) -> &'a str {
        match self {
            Labels::None => "",
            Labels::Short => key,
            Labels::Full => name,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_choice_writes_what_it_says() {
        assert_eq!(Labels::None.text("LSO", "left-sleeve-outer"), "");
        assert_eq!(Labels::Short.text("LSO", "left-sleeve-outer"), "LSO");
        assert_eq!(
            Labels::Full.text("LSO", "left-sleeve-outer"),
            "left-sleeve-outer"
        );
        assert_eq!(Labels::default(), Labels::Short);
    }
}
