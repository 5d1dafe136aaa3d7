//! One synthetic scene: a photo of one garment of the wardrobe (its template,
//! perturbed (wrinkled) or folded, posed on the image: rotation, mirror for
//! face-down garments, its own size, translation), with its fabric and this
//! photo's wrinkles. The annotation is read off the posed outline, so the YAML holds
//! exactly the points the renderer draws.

use rand::Rng;

use super::Shape;
use super::fold::{Layer, random_fold};
use super::geom::{Affine, Pt, bounds, self_intersects};
use super::look::Look;
use super::shapes::{Detail, Vertex, template};
use super::wardrobe::Garment;

/// A fabric layer posed in the image.
#[derive(Debug, Clone, PartialEq)]
pub struct PosedLayer {
    /// Outline in image pixels.
    pub poly_px: Vec<[f32; 2]>,
    /// Image pixels -> garment frame (texture and details).
    pub px_to_garment: Affine,
    /// Image pixels -> sheet frame (crease lines).
    pub px_to_sheet: Affine,
    /// Whether the layer shows the garment's other face.
    pub flipped: bool,
    /// Fold lines bounding the layer, in the sheet frame.
    pub creases: Vec<(Pt, Pt)>,
}

/// A garment posed on the floor, ready to render.
#[derive(Debug, Clone, PartialEq)]
pub struct Scene {
    /// Garment class id (0..9).
    pub garment_id: usize,
    /// Flat, wrinkled or folded.
    pub shape: Shape,
    /// Whether the garment lies face up (`facing: front`).
    pub front: bool,
    /// Annotation outline in image pixels (landmark vertices tagged).
    pub outline_px: Vec<Vertex>,
    /// Fabric layers, bottom first.
    pub layers: Vec<PosedLayer>,
    /// Details in the garment frame.
    pub details: Vec<Detail>,
    /// Fabric appearance.
    pub look: Look,
    /// Pixels per garment unit.
    pub px_per_unit: f64,
    /// Offset of the cast shadow in pixels.
    pub shadow_px: [f64; 2],
}

/// Smooth random displacement of every outline vertex (landmarks included).
fn perturb(outline: &[Vertex], amp: f64, rng: &mut impl Rng) -> Vec<Vertex> {
    if amp <= 0.0 {
        return outline.to_vec();
    }
    let terms: Vec<[f64; 5]> = (0..4)
        .map(|_| {
            let a = rng.random::<f64>() * std::f64::consts::TAU;
            let f = 0.7 + 1.5 * rng.random::<f64>();
            [
                a.cos() * f,
                a.sin() * f,
                rng.random::<f64>() * std::f64::consts::TAU,
                rng.random::<f64>() * std::f64::consts::TAU,
                amp * (0.5 + rng.random::<f64>()),
            ]
        })
        .collect();
    // Bound the gradient of the field (sum of amp * 2 pi |f|) so that corners stay
    // corners: no needles, no folded-over edges.
    let gradient: f64 = terms
        .iter()
        .map(|t| t[4] * std::f64::consts::TAU * t[0].hypot(t[1]))
        .sum();
    let limit = 0.35;
    let damp = if gradient > limit {
        limit / gradient
    } else {
        1.0
    };
    let terms: Vec<[f64; 5]> = terms
        .into_iter()
        .map(|mut t| {
            t[4] *= damp;
            t
        })
        .collect();
    outline
        .iter()
        .map(|v| {
            let mut d = [0.0, 0.0];
            for t in &terms {
                let s = std::f64::consts::TAU * (t[0] * v.p[0] + t[1] * v.p[1]);
                d[0] += t[4] * (s + t[2]).sin();
                d[1] += t[4] * (s + t[3]).cos();
            }
            Vertex {
                p: [v.p[0] + d[0], v.p[1] + d[1]],
                landmark: v.landmark,
            }
        })
        .collect()
}

fn u(rng: &mut impl Rng, lo: f64, hi: f64) -> f64 {
    lo + (hi - lo) * rng.random::<f64>()
}

/// Builds a random photo of `garment` in the given shape for a `width x height`
/// image; `rng` draws only what changes between photos.
pub fn build(
    garment: &Garment,
    shape: Shape,
    front: bool,
    width: u32,
    height: u32,
    rng: &mut impl Rng,
) -> Scene {
    let garment_id = garment.class_id;
    let (outline, layers, details) = loop {
        let t = template(garment_id, front, &garment.cut_key, rng);
        let mut amp = match shape {
            // A crumpled garment's edge strays a few centimetres (2-4.5 % of its
            // height) from its cut; one spread flat, half a per cent at most.
            Shape::Wrinkled => u(rng, 0.02, 0.045),
            _ => u(rng, 0.0, 0.005),
        };
        let mut outline = perturb(&t.outline, amp, rng);
        while self_intersects(&outline.iter().map(|v| v.p).collect::<Vec<_>>()) {
            amp *= 0.5;
            outline = if amp < 1e-3 {
                t.outline.clone()
            } else {
                perturb(&t.outline, amp, rng)
            };
        }
        let layers = vec![Layer::sheet(&outline)];
        if shape != Shape::Folded {
            break (outline, layers, t.details);
        }
        // Towels and skirts fold anywhere; other garments fold a limb, a corner
        // or an end, not across their whole width.
        let max_len = if matches!(garment_id, 6 | 7) {
            f64::INFINITY
        } else {
            0.55
        };
        let Some((o1, l1)) = random_fold(&outline, &layers, "fold_1", max_len, rng, 200) else {
            continue;
        };
        let Some((o2, l2)) = random_fold(&o1, &l1, "fold_2", max_len, rng, 300) else {
            continue;
        };
        break (o2, l2, t.details);
    };

    // Pose: random rotation (any angle, like the real photos), mirror when the
    // garment lies face down, then the garment's own size (a hair of jitter for
    // how it lies), made smaller only where it would not fit.
    let angle = rng.random::<f64>() * std::f64::consts::TAU;
    let (w, h) = (width as f64, height as f64);
    let margin = 0.03 * w.min(h);
    let unit = Affine::pose(angle, 1.0, !front, [0.0, 0.0]);
    let b = bounds(outline.iter().map(|v| unit.apply(v.p)));
    let fit = ((w - 2.0 * margin) / (b[2] - b[0])).min((h - 2.0 * margin) / (b[3] - b[1]));
    let own = (w.min(h) - 2.0 * margin) * garment.size_norm * u(rng, 0.98, 1.02);
    let scale = own.min(fit * 0.97);
    let tx = u(rng, margin - scale * b[0], w - margin - scale * b[2]);
    let ty = u(rng, margin - scale * b[1], h - margin - scale * b[3]);
    let pose = Affine::pose(angle, scale, !front, [tx, ty]);
    let inv = pose
        .inverse()
        .expect("a pose with a positive scale is invertible");

    let outline_px = outline
        .iter()
        .map(|v| Vertex {
            p: pose.apply(v.p),
            landmark: v.landmark,
        })
        .collect();
    let layers = layers
        .into_iter()
        .map(|l| PosedLayer {
            poly_px: l
                .poly
                .iter()
                .map(|p| {
                    let q = pose.apply(*p);
                    [q[0] as f32, q[1] as f32]
                })
                .collect(),
            px_to_garment: l.to_garment.compose(&inv),
            px_to_sheet: inv,
            flipped: l.flipped,
            creases: l.creases,
        })
        .collect();
    let look = Look::new(&garment.fabric, shape == Shape::Wrinkled, rng);
    let shadow_len = scale * u(rng, 0.006, 0.014);
    let shadow_dir = rng.random::<f64>() * std::f64::consts::TAU;
    Scene {
        garment_id,
        shape,
        front,
        outline_px,
        layers,
        details,
        look,
        px_per_unit: scale,
        shadow_px: [shadow_len * shadow_dir.cos(), shadow_len * shadow_dir.sin()],
    }
}

impl Scene {
    /// The CTU annotation: landmark names (canonical) and image-pixel positions in
    /// polygon order, starting at the class's first landmark, or at a fold point
    /// directly before it (as in the real folded files).
    pub fn annotation(&self) -> Vec<(&'static str, Pt)> {
        let mut pts: Vec<(&'static str, Pt)> = self
            .outline_px
            .iter()
            .filter_map(|v| v.landmark.map(|n| (n, v.p)))
            .collect();
        let first = garm_taxonomy::garment_landmarks(self.garment_id)[0];
        if let Some(k) = pts.iter().position(|(n, _)| *n == first) {
            pts.rotate_left(k);
        }
        if matches!(pts.last(), Some(("fold_1" | "fold_2", _))) {
            pts.rotate_right(1);
        }
        pts
    }
}

#[cfg(test)]
mod tests {
    use super::super::wardrobe::Wardrobe;
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn folded_scenes_have_two_pairs_of_fold_points_and_every_landmark() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let wardrobe = Wardrobe::new(11, 4);
        for g in 0..garm_taxonomy::N_GARMENTS {
            for _ in 0..5 {
                let k = rng.random_range(0..4);
                let s = build(
                    wardrobe.garment(g, k),
                    Shape::Folded,
                    true,
                    320,
                    256,
                    &mut rng,
                );
                let ann = s.annotation();
                let count = |n: &str| ann.iter().filter(|(m, _)| *m == n).count();
                assert_eq!(count("fold_1"), 2, "garment {g}");
                assert_eq!(count("fold_2"), 2, "garment {g}");
                for name in garm_taxonomy::garment_landmarks(g) {
                    assert_eq!(count(name), 1, "garment {g} landmark {name}");
                }
                assert!(s.layers.len() >= 3, "two folds give at least three layers");
            }
        }
    }

    #[test]
    fn scenes_fit_inside_the_image() {
        let mut rng = ChaCha8Rng::seed_from_u64(12);
        let wardrobe = Wardrobe::new(12, 2);
        for g in 0..garm_taxonomy::N_GARMENTS {
            for shape in [Shape::Flat, Shape::Wrinkled, Shape::Folded] {
                let k = rng.random_range(0..2);
                let s = build(
                    wardrobe.garment(g, k),
                    shape,
                    rng.random(),
                    200,
                    150,
                    &mut rng,
                );
                for v in &s.outline_px {
                    assert!(v.p[0] > 0.0 && v.p[0] < 200.0 && v.p[1] > 0.0 && v.p[1] < 150.0);
                }
            }
        }
    }

    #[test]
    fn annotation_starts_like_the_real_files() {
        let mut rng = ChaCha8Rng::seed_from_u64(13);
        let s = build(
            Wardrobe::new(13, 1).garment(0, 0),
            Shape::Flat,
            true,
            320,
            256,
            &mut rng,
        );
        let names: Vec<&str> = s.annotation().iter().map(|(n, _)| *n).collect();
        assert_eq!(names, garm_taxonomy::garment_landmarks(0));
    }
}
