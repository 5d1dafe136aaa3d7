//! Keypoint slots: the fixed keypoint layout an exported sample's landmarks are written
//! in, the ends of each fold line as two slots, and the left-right `flip_idx`.

use garm_taxonomy::{LANDMARK_NAMES, garment_landmarks, landmark_id, mirrored_landmark_id};

/// The landmark classes a CTU garment can show more than once: the two ends of a fold
/// line. Each gets two slots, `NAME-a` (the end with the smaller x, then smaller y) and
/// `NAME-b`.
const FOLD_LINES: [&str; 2] = ["fold_1", "fold_2"];

/// A sample's point in each slot of a layout, pixels (`None`: absent).
pub type SlotPoints = Vec<Option<[f32; 2]>>;

/// One keypoint slot.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Slot {
    /// The keypoint's name in the export (`left-sleeve-outer`, `fold_1-a`).
    pub name: String,
    /// The landmark class it holds (1..=27).
    pub landmark_id: usize,
    /// For a fold line's slots, which end: 0 (`-a`) or 1 (`-b`).
    pub end: Option<usize>,
}

/// A keypoint layout: the slots in order.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct KeypointLayout {
    /// The slots, in the order the keypoints are written.
    pub slots: Vec<Slot>,
}

impl KeypointLayout {
    /// Every landmark class in id order, each fold line as two slots: 29 keypoints, the
    /// one layout YOLO-pose needs for all garment classes.
    pub fn all() -> KeypointLayout {
        KeypointLayout::of(LANDMARK_NAMES.iter().copied())
    }

    /// The landmarks of garment class `garment_id` in the dataset's polygon order, then
    /// both fold lines' ends (any garment can be folded): a COCO category's keypoints.
    pub fn garment(garment_id: usize) -> KeypointLayout {
        KeypointLayout::of(
            garment_landmarks(garment_id)
                .iter()
                .copied()
                .chain(FOLD_LINES),
        )
    }

    fn of<'a>(names: impl Iterator<Item = &'a str>) -> KeypointLayout {
        let mut slots = Vec::new();
        for name in names {
            let id = landmark_id(name).expect("taxonomy names are landmarks");
            if FOLD_LINES.contains(&name) {
                for (end, suffix) in ["a", "b"].iter().enumerate() {
                    slots.push(Slot {
                        name: format!("{name}-{suffix}"),
                        landmark_id: id,
                        end: Some(end),
                    });
                }
            } else {
                slots.push(Slot {
                    name: name.to_string(),
                    landmark_id: id,
                    end: None,
                });
            }
        }
        KeypointLayout { slots }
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
    /// is mirrored left-right. Left and right twins swap (`garm_taxonomy::
    /// mirrored_landmark_id`), and so do a fold line's two ends, since mirroring reverses
    /// the order of their x. A slot whose twin is not in the layout stays.
    pub fn flip_idx(&self) -> Vec<usize> {
        (0..self.slots.len())
            .map(|i| {
                let s = &self.slots[i];
                let twin = mirrored_landmark_id(s.landmark_id);
                let end = s.end.map(|e| 1 - e);
                self.slots
                    .iter()
                    .position(|o| o.landmark_id == twin && o.end == end)
                    .unwrap_or(i)
            })
            .collect()
    }

    /// The points `(landmark_id, [x, y])` of one sample by slot (`None`: absent). A fold
    /// line's ends go to `-a` and `-b` by x, then y. Errors name the landmark when the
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
            let name = garm_taxonomy::landmark_name(id).unwrap_or("?");
            let mut of_class = (0..self.slots.len()).filter(|&i| self.slots[i].landmark_id == id);
            let Some(first) = of_class.next() else {
                return Err(format!("landmark {name} has no keypoint in this layout"));
            };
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
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_layout_of_all_classes_has_two_slots_per_fold_line() {
        // 27 landmark classes, two of them fold lines with two ends each: 25 + 4 = 29.
        let all = KeypointLayout::all();
        assert_eq!(all.len(), 29);
        let names = all.names();
        assert_eq!(names[0], "left-leg-outer");
        assert_eq!(
            &names[25..],
            ["fold_1-a", "fold_1-b", "fold_2-a", "fold_2-b"]
        );
        // A T-shirt: its 12 outline landmarks, then the 4 fold ends.
        let tshirt = KeypointLayout::garment(garm_taxonomy::garment_id("tshirt").unwrap());
        assert_eq!(tshirt.len(), 16);
        assert_eq!(tshirt.names()[0], "bottom-left");
    }

    #[test]
    fn flip_idx_swaps_twins_and_fold_ends_and_is_an_involution() {
        let all = KeypointLayout::all();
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
        let towel = KeypointLayout::garment(garm_taxonomy::garment_id("towel").unwrap());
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
}
