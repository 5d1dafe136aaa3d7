//! Folding a garment along a line: the part beyond the line is reflected onto the
//! rest and drawn on top, and the annotation gains the two ends of the fold line
//! (`fold_1` or `fold_2`), as in the CTU `Folded` group.
//!
//! Two views of the garment are updated together: the annotation outline (the CTU
//! polygon, which becomes self-overlapping after a fold, exactly like the real
//! annotations) and the stack of fabric layers that is rendered bottom to top.

use rand::Rng;

use super::geom::{Affine, Pt, clip_half_plane, crossing, dist, side, signed_area};
use super::shapes::Vertex;

/// One piece of fabric: a polygon in the sheet frame (the garment frame before
/// posing, after folding) and what is printed on it.
#[derive(Debug, Clone, PartialEq)]
pub struct Layer {
    /// Outline of the piece in the sheet frame.
    pub poly: Vec<Pt>,
    /// Map from the sheet frame to the garment frame (where texture and details live).
    pub to_garment: Affine,
    /// Whether the piece shows its other face (it was folded an odd number of times).
    pub flipped: bool,
    /// Fold lines `(point, unit normal)` bounding this piece, in the sheet frame; the
    /// fabric next to them is shaded as a rounded fold.
    pub creases: Vec<(Pt, Pt)>,
}

impl Layer {
    /// The unfolded garment as a single layer.
    pub fn sheet(outline: &[Vertex]) -> Layer {
        Layer {
            poly: outline.iter().map(|v| v.p).collect(),
            to_garment: Affine::IDENTITY,
            flipped: false,
            creases: Vec::new(),
        }
    }
}

/// A fold line: points with `side(p, p0, n) > 0` are folded over.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FoldLine {
    /// A point on the line.
    pub p0: Pt,
    /// Unit normal pointing to the part that is folded over.
    pub n: Pt,
}

/// Why a candidate fold line was rejected.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Reject {
    /// The line does not cut the outline in exactly two places.
    Crossings,
    /// The folded part would contain an earlier fold point.
    FoldPoint,
    /// The folded part is too small or too large.
    Area,
    /// A fold end lies too close to a landmark or to the other end.
    Crowded,
    /// The fold line across the fabric is longer than allowed.
    Long,
}

/// Acceptance limits of a fold.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FoldLimits {
    /// Allowed share of the fabric area that is folded over.
    pub area: (f64, f64),
    /// Longest allowed fold segment (garment units).
    pub max_len: f64,
}

/// Folds the outline and the layers along `line`; `name` tags the two new vertices.
pub fn fold(
    outline: &[Vertex],
    layers: &[Layer],
    line: FoldLine,
    name: &'static str,
    limits: FoldLimits,
) -> Result<(Vec<Vertex>, Vec<Layer>), Reject> {
    let n = outline.len();
    let far: Vec<bool> = outline
        .iter()
        .map(|v| side(v.p, line.p0, line.n) > 0.0)
        .collect();
    let changes: Vec<usize> = (0..n).filter(|&i| far[i] != far[(i + 1) % n]).collect();
    if changes.len() != 2 {
        return Err(Reject::Crossings);
    }
    // `i`: last near vertex before the far run; `j`: last vertex of the far run.
    let (i, j) = if far[(changes[0] + 1) % n] {
        (changes[0], changes[1])
    } else {
        (changes[1], changes[0])
    };
    let refl = Affine::reflection(line.p0, line.n);
    let x1 = crossing(outline[i].p, outline[(i + 1) % n].p, line.p0, line.n);
    let x2 = crossing(outline[j].p, outline[(j + 1) % n].p, line.p0, line.n);
    if dist(x1, x2) < 0.06 {
        return Err(Reject::Crowded);
    }
    if dist(x1, x2) > limits.max_len {
        return Err(Reject::Long);
    }
    for v in outline.iter().filter(|v| v.landmark.is_some()) {
        if dist(v.p, x1) < 0.03 || dist(v.p, x2) < 0.03 {
            return Err(Reject::Crowded);
        }
    }
    let mut out = Vec::with_capacity(n + 2);
    let mut k = (j + 1) % n;
    loop {
        out.push(outline[k]);
        if k == i {
            break;
        }
        k = (k + 1) % n;
    }
    out.push(Vertex {
        p: x1,
        landmark: Some(name),
    });
    let mut k = (i + 1) % n;
    loop {
        let v = outline[k];
        if matches!(v.landmark, Some("fold_1") | Some("fold_2")) {
            return Err(Reject::FoldPoint);
        }
        out.push(Vertex {
            p: refl.apply(v.p),
            landmark: v.landmark,
        });
        if k == j {
            break;
        }
        k = (k + 1) % n;
    }
    out.push(Vertex {
        p: x2,
        landmark: Some(name),
    });

    // Fabric: near parts stay in order, far parts flip over onto the top of the
    // stack in reverse order (the lowest far piece ends up highest).
    let total: f64 = layers.iter().map(|l| signed_area(&l.poly).abs()).sum();
    let mut near_layers = Vec::with_capacity(layers.len() * 2);
    let mut far_layers = Vec::new();
    let mut far_area = 0.0;
    let eps = total * 1e-6;
    let lin = Affine([refl.0[0], refl.0[1], 0.0, refl.0[3], refl.0[4], 0.0]);
    for layer in layers {
        let near_poly = clip_half_plane(&layer.poly, line.p0, line.n, 1.0);
        let far_poly = clip_half_plane(&layer.poly, line.p0, line.n, -1.0);
        let a_far = signed_area(&far_poly).abs();
        if signed_area(&near_poly).abs() > eps {
            near_layers.push(Layer {
                poly: near_poly,
                ..layer.clone()
            });
        }
        if a_far > eps {
            far_area += a_far;
            let mut creases: Vec<(Pt, Pt)> = layer
                .creases
                .iter()
                .map(|(q, m)| (refl.apply(*q), lin.apply(*m)))
                .collect();
            creases.push((line.p0, line.n));
            far_layers.push(Layer {
                poly: far_poly.iter().map(|p| refl.apply(*p)).collect(),
                to_garment: layer.to_garment.compose(&refl),
                flipped: !layer.flipped,
                creases,
            });
        }
    }
    let frac = far_area / total;
    if frac < limits.area.0 || frac > limits.area.1 {
        return Err(Reject::Area);
    }
    far_layers.reverse();
    near_layers.extend(far_layers);
    Ok((out, near_layers))
}

/// Tries random fold lines (up to `tries`) that fold over the end of the garment in a
/// random direction and returns the first that passes [`fold`]'s checks.
pub fn random_fold(
    outline: &[Vertex],
    layers: &[Layer],
    name: &'static str,
    max_len: f64,
    rng: &mut impl Rng,
    tries: usize,
) -> Option<(Vec<Vertex>, Vec<Layer>)> {
    let limits = FoldLimits {
        area: (0.06, 0.35),
        max_len,
    };
    for _ in 0..tries {
        let phi = rng.random::<f64>() * std::f64::consts::TAU;
        let n = [phi.cos(), phi.sin()];
        let (lo, hi) = outline
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
                let s = v.p[0] * n[0] + v.p[1] * n[1];
                (lo.min(s), hi.max(s))
            });
        let c = lo + (hi - lo) * (0.5 + 0.4 * rng.random::<f64>());
        let line = FoldLine {
            p0: [n[0] * c, n[1] * c],
            n,
        };
        if let Ok(r) = fold(outline, layers, line, name, limits) {
            return Some(r);
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    const ANY: FoldLimits = FoldLimits {
        area: (0.0, 1.0),
        max_len: f64::INFINITY,
    };

    fn square() -> Vec<Vertex> {
        // 2 x 2 square, landmarks at the corners, shape-only midpoints between them.
        let pts = [
            ([1.0, 1.0], Some("bottom-left")),
            ([0.0, 1.0], None),
            ([-1.0, 1.0], Some("bottom-right")),
            ([-1.0, 0.0], None),
            ([-1.0, -1.0], Some("top-right")),
            ([0.0, -1.0], None),
            ([1.0, -1.0], Some("top-left")),
            ([1.0, 0.0], None),
        ];
        pts.iter()
            .map(|&(p, landmark)| Vertex { p, landmark })
            .collect()
    }

    #[test]
    fn folding_the_right_half_reflects_its_corners_and_adds_two_fold_points() {
        let outline = square();
        let layers = vec![Layer::sheet(&outline)];
        // Fold along x = 0.5 (normal +x): the strip 0.5 < x <= 1 goes over onto
        // 0 <= x < 0.5, so bottom-left (1, 1) -> (0, 1) and top-left (1, -1) -> (0, -1).
        let line = FoldLine {
            p0: [0.5, 0.0],
            n: [1.0, 0.0],
        };
        let (out, layers) = fold(&outline, &layers, line, "fold_1", ANY).unwrap();
        let names: Vec<&str> = out.iter().filter_map(|v| v.landmark).collect();
        assert_eq!(
            names,
            [
                "bottom-right",
                "top-right",
                "fold_1",
                "top-left",
                "bottom-left",
                "fold_1"
            ]
        );
        let at = |name: &str| out.iter().find(|v| v.landmark == Some(name)).unwrap().p;
        assert!(dist(at("bottom-left"), [0.0, 1.0]) < 1e-12);
        assert!(dist(at("top-left"), [0.0, -1.0]) < 1e-12);
        let folds: Vec<Pt> = out
            .iter()
            .filter(|v| v.landmark == Some("fold_1"))
            .map(|v| v.p)
            .collect();
        assert!(dist(folds[0], [0.5, -1.0]) < 1e-12 && dist(folds[1], [0.5, 1.0]) < 1e-12);
        // Two layers: the 1.5 x 2 base (area 3) and the 0.5 x 2 flap (area 1), flipped.
        assert_eq!(layers.len(), 2);
        assert!((signed_area(&layers[0].poly).abs() - 3.0).abs() < 1e-12);
        assert!((signed_area(&layers[1].poly).abs() - 1.0).abs() < 1e-12);
        assert!(!layers[0].flipped && layers[1].flipped);
        // The flap's texture frame maps its points back where they came from.
        assert!(dist(layers[1].to_garment.apply([0.25, 0.0]), [0.75, 0.0]) < 1e-12);
    }

    #[test]
    fn a_line_missing_the_garment_is_rejected() {
        let outline = square();
        let layers = vec![Layer::sheet(&outline)];
        let line = FoldLine {
            p0: [3.0, 0.0],
            n: [1.0, 0.0],
        };
        assert_eq!(
            fold(&outline, &layers, line, "fold_1", ANY).unwrap_err(),
            Reject::Crossings
        );
    }
}
