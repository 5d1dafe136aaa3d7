//! Left/right twins read off landmark names: `left-sleeve` <-> `right-sleeve`,
//! `l_shoulder` <-> `r_shoulder`, `Wrist L` <-> `Wrist R`, as CTU, CVAT and Label Studio
//! users spell them.

/// The name's left/right twin among `names`: the name with its side word swapped, if
/// that name is in `names`; `None` for a name without a side (`crotch`) or whose
/// swapped spelling is not a class.
///
/// A side is a whole word of the name, words being split at `-`, `_`, ` ` and `.`:
/// `left`/`right` in any case, or the single letters `l`/`r` (`l_shoulder`,
/// `shoulder-R`). Only the first side word swaps, so `left-right-seam` has the twin
/// `right-right-seam`, not `right-left-seam`. Words inside words are not sides:
/// `bright-spot` and `lapel` have none.
pub fn twin_by_name<'a>(name: &str, names: &[&'a str]) -> Option<&'a str> {
    let swapped = swap_side(name)?;
    names.iter().copied().find(|n| *n == swapped)
}

/// The name with its first side word swapped (keeping its case), or `None` without one.
fn swap_side(name: &str) -> Option<String> {
    let mut start = 0;
    for (i, c) in name.char_indices().chain([(name.len(), '-')]) {
        if !matches!(c, '-' | '_' | ' ' | '.') {
            continue;
        }
        let word = &name[start..i];
        if let Some(other) = other_side(word) {
            return Some(format!("{}{other}{}", &name[..start], &name[i..]));
        }
        start = i + c.len_utf8();
    }
    None
}

/// The other side's word in the same case (`Left` -> `Right`, `r` -> `l`).
fn other_side(word: &str) -> Option<&'static str> {
    Some(match word {
        "left" => "right",
        "right" => "left",
        "Left" => "Right",
        "Right" => "Left",
        "LEFT" => "RIGHT",
        "RIGHT" => "LEFT",
        "l" => "r",
        "r" => "l",
        "L" => "R",
        "R" => "L",
        _ => return None,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn side_words_swap_in_every_spelling() {
        let names = [
            "left-sleeve",
            "right-sleeve",
            "l_shoulder",
            "r_shoulder",
            "Wrist L",
            "Wrist R",
            "top.Left",
            "top.Right",
            "crotch",
        ];
        assert_eq!(twin_by_name("left-sleeve", &names), Some("right-sleeve"));
        assert_eq!(twin_by_name("right-sleeve", &names), Some("left-sleeve"));
        assert_eq!(twin_by_name("l_shoulder", &names), Some("r_shoulder"));
        assert_eq!(twin_by_name("Wrist R", &names), Some("Wrist L"));
        assert_eq!(twin_by_name("top.Left", &names), Some("top.Right"));
        assert_eq!(twin_by_name("crotch", &names), None);
    }

    #[test]
    fn sides_are_whole_words_and_need_a_partner() {
        let names = [
            "bright-spot",
            "lapel",
            "left-pocket",
            "left-right-seam",
            "right-right-seam",
        ];
        // `bright` and `lapel` contain `right` and `l` but not as words.
        assert_eq!(twin_by_name("bright-spot", &names), None);
        assert_eq!(twin_by_name("lapel", &names), None);
        // A side word whose swapped name is not a class has no twin.
        assert_eq!(twin_by_name("left-pocket", &names), None);
        // Only the first side word swaps.
        assert_eq!(
            twin_by_name("left-right-seam", &names),
            Some("right-right-seam")
        );
    }
}
