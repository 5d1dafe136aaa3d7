//! Keypoint slots: the fixed keypoint layout an exported sample's landmarks are written
//! in, a landmark one garment shows more than once (the ends of CTU's fold lines) as
//! several slots, and the left-right `flip_idx`.

use garm_taxonomy::Taxonomy;

/// A sample's point in each slot of a layout, pixels (`None`: absent).
pub type SlotPoints = Vec<Option<[f32; 2]>>;

/// One keypoint slot.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Slot {
    /// The keypoint's name in the export (`left-sleeve-outer`, `fold_1-a`).
    pub name: String,
    /// The landmark class it holds (1-based into the taxonomy).
    pub landmark_id: usize,
    /// The landmark class's name (`fold_1`).
    pub class: String,
    /// For a class with several points per garment, which of them: 0 (`-a`), 1 (`-b`), ...
    pub end: Option<usize>,
}

/// A keypoint layout: the slots in order, and the taxonomy's twins for `flip_idx`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct KeypointLayout {
    /// The slots, in the order the keypoints are written.
    pub slots: Vec<Slot>,
    /// For each landmark id - 1, the id of its twin (itself without one).
    twins: Vec<usize>,
    /// For each landmark id - 1, its class name (for messages).
    class_names: Vec<String>,
}

impl KeypointLayout {
    /// Every landmark class in id order, one with `per_garment` k > 1 as k slots: the
    /// one layout YOLO-pose needs for all garment classes (29 keypoints for CTU's 27
    /// classes, whose two fold lines have two ends each).
    pub fn all(taxonomy: &Taxonomy) -> KeypointLayout {
        KeypointLayout::of(taxonomy, taxonomy.landmark_names())
    }

    /// The landmarks garment class `garment_id` lists, in its outline order, then those
    /// any garment can show (CTU's fold lines): a COCO category's keypoints.
    pub fn garment(taxonomy: &Taxonomy, garment_id: usize) -> KeypointLayout {
        let listed = taxonomy.garment_landmarks(garment_id);
        let names = listed.iter().map(String::as_str).chain(
            taxonomy
                .landmarks
                .iter()
                .filter(|l| l.every_garment && !listed.contains(&l.name))
                .map(|l| l.name.as_str()),
        );
        KeypointLayout::of(taxonomy, names.collect())
    }

    fn of(taxonomy: &Taxonomy, names: Vec<&str>) -> KeypointLayout {
        let mut slots = Vec::new();
        for name in names {
            let id = taxonomy
                .landmark_id(name)
                .expect("taxonomy names are landmarks");
            let per_garment = taxonomy.landmarks[id - 1].per_garment;
            for end in 0..per_garment {
                slots.push(Slot {
                    name: if per_garment == 1 {
                        name.to_string()
                    } else {
                        format!("{name}-{}", end_suffix(end))
                    },
                    landmark_id: id,
                    class: name.to_string(),
                    end: (per_garment > 1).then_some(end),
                });
            }
        }
        let twins = (1..=taxonomy.n_landmarks())
            .map(|id| taxonomy.mirrored_landmark_id(id))
            .collect();
        let class_names = taxonomy
            .landmark_names()
            .iter()
            .map(|n| n.to_string())
            .collect();
        KeypointLayout {
            slots,
            twins,
            class_names,
        }
    }

    /// The number of keypoints.
    pub fn len(&self) -> usize {
        self.slots.len()
    }

    /// Whether the layout has no keypoint.
    pub fn is_empty(&self) -> bool {
        self.slots.is_empty()
    }

    /// The keypoint names in order.
    pub fn names(&self) -> Vec<String> {
        self.slots.iter().map(|s| s.name.clone()).collect()
    }

    /// Ultralytics' `flip_idx`: for slot `i`, the slot its point moves to when the image
    /// is mirrored left-right. Left and right twins swap (the taxonomy's), and a class's
    /// several slots reverse (`-a` <-> `-b` of a fold line), since they are in x order
    /// and mirroring reverses it. A slot whose twin is not in the layout stays.
    pub fn flip_idx(&self) -> Vec<usize> {
        (0..self.slots.len())
            .map(|i| {
                let s = &self.slots[i];
                let twin = self.twins[s.landmark_id - 1];
                let k = self.slots.iter().filter(|o| o.landmark_id == twin).count();
                let end = s.end.map(|e| k - 1 - e);
                self.slots
                    .iter()
                    .position(|o| o.landmark_id == twin && o.end == end)
                    .unwrap_or(i)
            })
            .collect()
    }

    /// The points `(landmark_id, [x, y])` of one sample by slot (`None`: absent). The
    /// points of a class with several slots (a fold line's ends) go to `-a`, `-b`, ...
    /// by x, then y. Errors name the landmark when the
    /// layout has no slot for it or the sample has more of it than slots.
    pub fn assign(&self, points: &[(usize, [f32; 2])]) -> Result<SlotPoints, String> {
        let mut out = vec![None; self.slots.len()];
        let mut sorted: Vec<&(usize, [f32; 2])> = points.iter().collect();
        // By class, then x, then y: a fold line's left end meets its `-a` slot first.
        sorted.sort_by(|a, b| {
            a.0.cmp(&b.0)
                .then(a.1[0].total_cmp(&b.1[0]))
                .then(a.1[1].total_cmp(&b.1[1]))
        });
        for &&(id, xy) in &sorted {
            let mut of_class = (0..self.slots.len()).filter(|&i| self.slots[i].landmark_id == id);
            let Some(first) = of_class.next() else {
                let name = self.class_name(id);
                return Err(format!("landmark {name} has no keypoint in this layout"));
            };
            let name = &self.slots[first].class;
            match std::iter::once(first)
                .chain(of_class)
                .find(|&i| out[i].is_none())
            {
                Some(i) => out[i] = Some(xy),
                None => {
                    let n = points.iter().filter(|p| p.0 == id).count();
                    return Err(format!(
                        "{n} points of landmark {name}, more than its keypoint slots"
                    ));
                }
            }
        }
        Ok(out)
    }

    /// A landmark id's name for messages: its class's, or the bare id.
    fn class_name(&self, id: usize) -> String {
        id.checked_sub(1)
            .and_then(|i| self.class_names.get(i))
            .cloned()
            .unwrap_or_else(|| format!("id {id}"))
    }
}

/// The suffix of point `end` of a class's slots: `a`, `b`, ..., `z`, then `aa`, `ab`, ...
fn end_suffix(end: usize) -> String {
    let letter = |i: usize| char::from(b'a' + i as u8);
    if end < 26 {
        letter(end).to_string()
    } else {
        format!("{}{}", letter(end / 26 - 1), letter(end % 26))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use garm_taxonomy::landmark_id;

    fn ctu() -> Taxonomy {
        Taxonomy::ctu()
    }

    #[test]
    fn the_layout_of_all_classes_has_two_slots_per_fold_line() {
        // 27 landmark classes, two of them fold lines with two ends each: 25 + 4 = 29.
        let all = KeypointLayout::all(&ctu());
        assert_eq!(all.len(), 29);
        let names = all.names();
        assert_eq!(names[0], "left-leg-outer");
        assert_eq!(
            &names[25..],
            ["fold_1-a", "fold_1-b", "fold_2-a", "fold_2-b"]
        );
        // A T-shirt: its 12 outline landmarks, then the 4 fold ends.
        let tshirt = KeypointLayout::garment(&ctu(), garm_taxonomy::garment_id("tshirt").unwrap());
        assert_eq!(tshirt.len(), 16);
        assert_eq!(tshirt.names()[0], "bottom-left");
    }

    #[test]
    fn flip_idx_swaps_twins_and_fold_ends_and_is_an_involution() {
        let all = KeypointLayout::all(&ctu());
        let flip = all.flip_idx();
        let pos = |n: &str| all.names().iter().position(|m| m == n).unwrap();
        assert_eq!(flip[pos("left-leg-outer")], pos("right-leg-outer"));
        assert_eq!(flip[pos("top-left")], pos("top-right"));
        assert_eq!(flip[pos("crotch")], pos("crotch"));
        assert_eq!(flip[pos("hood-top")], pos("hood-top"));
        assert_eq!(flip[pos("fold_1-a")], pos("fold_1-b"));
        assert_eq!(flip[pos("fold_2-b")], pos("fold_2-a"));
        // Mirroring twice is the identity, and the map is a permutation.
        for (i, &j) in flip.iter().enumerate() {
            assert_eq!(flip[j], i, "{}", all.names()[i]);
        }
    }

    #[test]
    fn fold_ends_go_to_slots_by_x_and_extra_points_are_refused() {
        let towel = KeypointLayout::garment(&ctu(), garm_taxonomy::garment_id("towel").unwrap());
        let fold1 = landmark_id("fold_1").unwrap();
        let bl = landmark_id("bottom-left").unwrap();
        // The right end (x 90) is listed first; slot -a gets the left end (x 10).
        let slots = towel
            .assign(&[
                (fold1, [90.0, 5.0]),
                (bl, [1.0, 2.0]),
                (fold1, [10.0, 50.0]),
            ])
            .unwrap();
        let names = towel.names();
        let at = |n: &str| slots[names.iter().position(|m| m == n).unwrap()];
        assert_eq!(at("fold_1-a"), Some([10.0, 50.0]));
        assert_eq!(at("fold_1-b"), Some([90.0, 5.0]));
        assert_eq!(at("bottom-left"), Some([1.0, 2.0]));
        assert_eq!(at("top-left"), None);
        assert_eq!(at("fold_2-a"), None);
        let three = towel
            .assign(&[
                (fold1, [1.0, 0.0]),
                (fold1, [2.0, 0.0]),
                (fold1, [3.0, 0.0]),
            ])
            .unwrap_err();
        assert!(three.contains("3 points of landmark fold_1"), "{three}");
        let twice = towel
            .assign(&[(bl, [1.0, 0.0]), (bl, [2.0, 0.0])])
            .unwrap_err();
        assert!(
            twice.contains("2 points of landmark bottom-left"),
            "{twice}"
        );
        let crotch = landmark_id("crotch").unwrap();
        let foreign = towel.assign(&[(crotch, [1.0, 0.0])]).unwrap_err();
        assert!(foreign.contains("crotch has no keypoint"), "{foreign}");
    }

    /// A class with three points per garment gets `-a`, `-b`, `-c`, which mirroring
    /// reverses (a -> c, b -> b); twins of another taxonomy swap.
    #[test]
    fn several_points_per_garment_reverse_when_mirrored() {
        let mut t = Taxonomy::ctu();
        t.landmarks = vec![
            garm_taxonomy::LandmarkClass {
                twin: Some("r_hem".into()),
                ..garm_taxonomy::LandmarkClass::new("l_hem")
            },
            garm_taxonomy::LandmarkClass {
                twin: Some("l_hem".into()),
                ..garm_taxonomy::LandmarkClass::new("r_hem")
            },
            garm_taxonomy::LandmarkClass {
                per_garment: 3,
                every_garment: true,
                ..garm_taxonomy::LandmarkClass::new("button")
            },
        ];
        t.garments.truncate(1);
        t.garments[0].landmarks = vec!["r_hem".into(), "l_hem".into()];
        t.check().unwrap();
        let all = KeypointLayout::all(&t);
        assert_eq!(
            all.names(),
            ["l_hem", "r_hem", "button-a", "button-b", "button-c"]
        );
        assert_eq!(all.flip_idx(), [1, 0, 4, 3, 2]);
        // The garment's own order, then the every-garment class.
        let garment = KeypointLayout::garment(&t, 0);
        assert_eq!(
            garment.names(),
            ["r_hem", "l_hem", "button-a", "button-b", "button-c"]
        );
        assert_eq!(end_suffix(25), "z");
        assert_eq!(end_suffix(26), "aa");
        assert_eq!(end_suffix(53), "bb");
    }
}
