//! Writes CTU annotation files (`cloAnnnnn.yaml`) the way the real dataset spells
//! them: the same keys, the same typos in landmark names and a key order that
//! varies between files.

use std::fmt::Write;

/// The spelling the CTU files use for a canonical landmark name: `rigth-leg-outer`,
/// `collar-rigth` and `sleave` for `sleeve`; every other name is written as is.
pub fn ctu_spelling(canonical: &str) -> String {
    match canonical {
        "right-leg-outer" => "rigth-leg-outer".to_string(),
        "collar-right" => "collar-rigth".to_string(),
        other => other.replace("sleeve", "sleave"),
    }
}

/// What goes into one annotation file.
#[derive(Debug, Clone, PartialEq)]
pub struct Annotation<'a> {
    /// Sample number (the `nnnnn` of the file names).
    pub number: u32,
    /// `front` or `back`.
    pub facing: &'a str,
    /// `flat`, `wrinkled` or `folded`.
    pub shape: &'a str,
    /// Garment class name as the dataset spells it (`bluse`, ...).
    pub garment: &'a str,
    /// Canonical landmark names and colour-image pixel positions, in polygon order.
    pub points: &'a [(&'a str, [f64; 2])],
    /// `type` before `shape` (the order of some real files) instead of after it.
    pub type_first: bool,
    /// Whether to write the (empty) `moves` list.
    pub with_moves: bool,
}

/// File names of sample `number`: annotation, colour image, depth image.
pub fn file_names(number: u32) -> (String, String, String) {
    (
        format!("cloA{number:05}.yaml"),
        format!("cloC{number:05}.png"),
        format!("cloD{number:05}.png"),
    )
}

/// Renders the YAML text. Coordinates are written with Rust's shortest
/// round-trip formatting of `f64` (`{:?}`, always with a decimal point), so parsing
/// them gives back exactly the drawn positions.
pub fn to_yaml(a: &Annotation<'_>) -> String {
    let (_, c, d) = file_names(a.number);
    let mut s = String::with_capacity(64 + a.points.len() * 64);
    let _ = writeln!(s, "path_c: {c}");
    let _ = writeln!(s, "path_d: {d}");
    let _ = writeln!(s, "facing: {}", a.facing);
    if a.type_first {
        let _ = writeln!(s, "type: {}", a.garment);
        let _ = writeln!(s, "shape: {}", a.shape);
    } else {
        let _ = writeln!(s, "shape: {}", a.shape);
        let _ = writeln!(s, "type: {}", a.garment);
    }
    s.push_str("node_names:\n");
    for (name, _) in a.points {
        let _ = writeln!(s, "- [{}]", ctu_spelling(name));
    }
    s.push_str("poly_c:\n");
    for (_, p) in a.points {
        let _ = writeln!(s, "- [{:?}, {:?}]", p[0], p[1]);
    }
    if a.with_moves {
        s.push_str("moves: []\n");
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spelling_reproduces_the_dataset_typos() {
        assert_eq!(ctu_spelling("right-leg-outer"), "rigth-leg-outer");
        assert_eq!(ctu_spelling("collar-right"), "collar-rigth");
        assert_eq!(ctu_spelling("left-sleeve-inner"), "left-sleave-inner");
        assert_eq!(ctu_spelling("right-sleeve-outer"), "right-sleave-outer");
        // Names the real files spell correctly stay correct.
        assert_eq!(ctu_spelling("right-leg-inner"), "right-leg-inner");
        assert_eq!(ctu_spelling("neckline-right"), "neckline-right");
        // Every written name normalises back to its canonical form.
        for name in garm_taxonomy::LANDMARK_NAMES {
            assert_eq!(
                garm_taxonomy::normalise_landmark_name(&ctu_spelling(name)),
                Some(name)
            );
        }
    }

    #[test]
    fn yaml_matches_the_layout_of_the_real_files() {
        let points = [
            ("fold_1", [520.25, 975.0]),
            ("right-leg-outer", [1.0 / 3.0, 2.0]),
        ];
        let a = Annotation {
            number: 2321,
            facing: "front",
            shape: "folded",
            garment: "pants",
            points: &points,
            type_first: true,
            with_moves: false,
        };
        let expected = "path_c: cloC02321.png\npath_d: cloD02321.png\nfacing: front\n\
                        type: pants\nshape: folded\nnode_names:\n- [fold_1]\n- [rigth-leg-outer]\n\
                        poly_c:\n- [520.25, 975.0]\n- [0.3333333333333333, 2.0]\n";
        assert_eq!(to_yaml(&a), expected);
        let b = Annotation {
            type_first: false,
            with_moves: true,
            ..a
        };
        let text = to_yaml(&b);
        assert!(text.contains("facing: front\nshape: folded\ntype: pants\n"));
        assert!(text.ends_with("moves: []\n"));
        // The text is valid YAML and the coordinates parse back exactly.
        let v: serde_norway::Value = serde_norway::from_str(&text).unwrap();
        let y = v["poly_c"][1][0].as_f64().unwrap();
        assert_eq!(y, 1.0 / 3.0);
    }
}
