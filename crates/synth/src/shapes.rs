//! Per-garment silhouette templates: a dense outline through the class's landmarks
//! (in the CTU polygon order) plus front/back details (pockets, plackets, collars,
//! hood opening, bands) that make the class and its orientation recognisable.
//!
//! Two generators feed a template: the garment's *cut* (sizes, proportions,
//! details such as prints, buttons and pleats: the same in every photo of one
//! physical garment, see [`super::wardrobe`]) and the *pose* of one photo (how
//! the sleeves, legs, hood and strings happen to lie).
//!
//! Garment frame: x to the right, y down, the garment lying face up and upright,
//! about one unit tall, centred on the origin. Facing the camera with its front, the
//! wearer's left is at +x, which makes the CTU polygon order turn clockwise on screen
//! (positive [`signed_area`]), as in the real annotations.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::geom::{Pt, dist, lerp, self_intersects, signed_area};

/// One outline vertex; `landmark` is the canonical landmark name when the vertex is
/// an annotated landmark (`fold_1`/`fold_2` included), `None` for shape-only vertices.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Vertex {
    /// Position in the frame of the polygon holding the vertex.
    pub p: Pt,
    /// Canonical landmark name, if the vertex is annotated.
    pub landmark: Option<&'static str>,
}

/// Which side of the garment a detail is sewn on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Side {
    /// Visible when the garment lies face up.
    Front,
    /// Visible when the garment lies face down.
    Back,
}

/// The region a detail covers, in garment coordinates.
#[derive(Debug, Clone, PartialEq)]
pub enum DetailShape {
    /// A filled disc.
    Disc {
        /// Centre.
        c: Pt,
        /// Radius.
        r: f64,
    },
    /// A thick segment (seams, stitches, strings).
    Segment {
        /// First end.
        a: Pt,
        /// Second end.
        b: Pt,
        /// Half of the line width.
        half_width: f64,
    },
    /// A simple polygon (even-odd rule).
    Polygon(Vec<Pt>),
}

/// What a detail does to the fabric colour under it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Paint {
    /// Multiplies the fabric colour.
    Shade(f32),
    /// Replaces it by the garment's secondary colour (buttons, bands, thread).
    Secondary,
    /// Replaces it by the garment's stitch colour.
    Stitch,
}

/// A garment detail: a region, how it is painted and on which side it is sewn.
#[derive(Debug, Clone, PartialEq)]
pub struct Detail {
    /// Covered region.
    pub shape: DetailShape,
    /// Paint applied inside.
    pub paint: Paint,
    /// Side of the garment.
    pub side: Side,
}

impl Detail {
    /// Bounds `[min_x, min_y, max_x, max_y]` of the region.
    pub fn bounds(&self) -> [f64; 4] {
        match &self.shape {
            DetailShape::Disc { c, r } => [c[0] - r, c[1] - r, c[0] + r, c[1] + r],
            DetailShape::Segment { a, b, half_width } => [
                a[0].min(b[0]) - half_width,
                a[1].min(b[1]) - half_width,
                a[0].max(b[0]) + half_width,
                a[1].max(b[1]) + half_width,
            ],
            DetailShape::Polygon(poly) => super::geom::bounds(poly.iter().copied()),
        }
    }

    /// Whether garment point `g` lies inside the region.
    pub fn contains(&self, g: Pt) -> bool {
        match &self.shape {
            DetailShape::Disc { c, r } => dist(g, *c) <= *r,
            DetailShape::Segment { a, b, half_width } => {
                super::geom::dist_to_segment(g, *a, *b) <= *half_width
            }
            DetailShape::Polygon(poly) => point_in_polygon(g, poly),
        }
    }
}

/// Even-odd point-in-polygon test.
pub fn point_in_polygon(p: Pt, poly: &[Pt]) -> bool {
    let mut inside = false;
    let n = poly.len();
    let mut j = n - 1;
    for i in 0..n {
        let (a, b) = (poly[i], poly[j]);
        if (a[1] > p[1]) != (b[1] > p[1]) {
            let x = a[0] + (p[1] - a[1]) / (b[1] - a[1]) * (b[0] - a[0]);
            if p[0] < x {
                inside = !inside;
            }
        }
        j = i;
    }
    inside
}

/// A garment template in the garment frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Template {
    /// Dense outline in CTU polygon order (landmark vertices tagged).
    pub outline: Vec<Vertex>,
    /// Details drawn on the fabric.
    pub details: Vec<Detail>,
}

/// Spacing of the shape-only vertices inserted along the outline (garment units).
const STEP: f64 = 0.012;

/// Builds a dense outline from landmark corners and the lines/curves between them.
struct Outline {
    v: Vec<Vertex>,
}

impl Outline {
    fn start(name: &'static str, p: Pt) -> Outline {
        Outline {
            v: vec![Vertex {
                p,
                landmark: Some(name),
            }],
        }
    }

    fn last(&self) -> Pt {
        self.v[self.v.len() - 1].p
    }

    /// Straight edge to `p`, subdivided.
    fn line(&mut self, p: Pt, name: Option<&'static str>) -> &mut Self {
        let a = self.last();
        let n = (dist(a, p) / STEP).ceil().max(1.0) as usize;
        for k in 1..n {
            self.v.push(Vertex {
                p: lerp(a, p, k as f64 / n as f64),
                landmark: None,
            });
        }
        self.v.push(Vertex { p, landmark: name });
        self
    }

    /// Quadratic Bezier edge to `p` with control point `c`, subdivided.
    fn curve(&mut self, c: Pt, p: Pt, name: Option<&'static str>) -> &mut Self {
        let a = self.last();
        let n = ((dist(a, c) + dist(c, p)) / STEP).ceil().max(2.0) as usize;
        for k in 1..n {
            let t = k as f64 / n as f64;
            let q = lerp(lerp(a, c, t), lerp(c, p, t), t);
            self.v.push(Vertex {
                p: q,
                landmark: None,
            });
        }
        self.v.push(Vertex { p, landmark: name });
        self
    }

    /// Closes the outline with a straight edge back to the first vertex.
    fn close(mut self) -> Vec<Vertex> {
        let first = self.v[0].p;
        let a = self.last();
        let n = (dist(a, first) / STEP).ceil().max(1.0) as usize;
        for k in 1..n {
            self.v.push(Vertex {
                p: lerp(a, first, k as f64 / n as f64),
                landmark: None,
            });
        }
        self.v
    }
}

/// A draw from the uniform distribution on `[lo, hi)`.
fn uniform(rng: &mut impl Rng, lo: f64, hi: f64) -> f64 {
    lo + (hi - lo) * rng.random::<f64>()
}

fn mirror(p: Pt) -> Pt {
    [-p[0], p[1]]
}

fn seg(a: Pt, b: Pt, half_width: f64, paint: Paint, side: Side) -> Detail {
    Detail {
        shape: DetailShape::Segment { a, b, half_width },
        paint,
        side,
    }
}

fn poly(points: Vec<Pt>, paint: Paint, side: Side) -> Detail {
    Detail {
        shape: DetailShape::Polygon(points),
        paint,
        side,
    }
}

fn disc(c: Pt, r: f64, paint: Paint, side: Side) -> Detail {
    Detail {
        shape: DetailShape::Disc { c, r },
        paint,
        side,
    }
}

/// Pose attempts before [`template`] falls back to the cut's checked pose.
const POSE_ATTEMPTS: usize = 32;

/// Builds the template of garment class `garment_id` (0..9): proportions and
/// details from the cut generator seeded by `cut_key` (restarted on every
/// attempt, so they never change), the pose from `pose`. `front` is whether the
/// garment lies face up (it selects the front or back neckline depth).
///
/// Retries the pose until the outline is simple (it nearly always is); after
/// `POSE_ATTEMPTS` (32) failures it uses the pose seeded by `cut_key` itself, which
/// [`cut_is_drawable`] has checked when the garment was made.
pub fn template(
    garment_id: usize,
    front: bool,
    cut_key: &[u8; 32],
    pose: &mut impl Rng,
) -> Template {
    for _ in 0..POSE_ATTEMPTS {
        if let Some(t) = try_template(garment_id, front, cut_key, pose) {
            return t;
        }
    }
    try_template(garment_id, front, cut_key, &mut fallback_pose(cut_key))
        .expect("the wardrobe only keeps cuts whose fallback pose is drawable")
}

/// Whether the cut's fallback pose gives a simple outline both face up and face
/// down (the wardrobe redraws cuts until it does).
pub fn cut_is_drawable(garment_id: usize, cut_key: &[u8; 32]) -> bool {
    [true, false].into_iter().all(|front| {
        try_template(garment_id, front, cut_key, &mut fallback_pose(cut_key)).is_some()
    })
}

fn fallback_pose(cut_key: &[u8; 32]) -> ChaCha8Rng {
    let mut key = *cut_key;
    key.iter_mut().for_each(|b| *b ^= 0x5a);
    ChaCha8Rng::from_seed(key)
}

fn try_template(
    garment_id: usize,
    front: bool,
    cut_key: &[u8; 32],
    pose: &mut impl Rng,
) -> Option<Template> {
    let c = &mut ChaCha8Rng::from_seed(*cut_key);
    let t = match garment_id {
        0 => pants(c, pose),
        1 => top(c, pose, TopKind::Polo, false, front),
        2 => top(c, pose, TopKind::Hoody, true, front),
        3 => top(c, pose, TopKind::Tshirt, false, front),
        4 => top(c, pose, TopKind::Tshirt, true, front),
        5 => top(c, pose, TopKind::Polo, true, front),
        6 => towel(c),
        7 => skirt(c),
        _ => bluse(c, front),
    };
    let pts: Vec<Pt> = t.outline.iter().map(|v| v.p).collect();
    (!self_intersects(&pts) && signed_area(&pts) > 0.0).then_some(t)
}

#[derive(Clone, Copy, PartialEq, Eq)]
enum TopKind {
    Tshirt,
    Polo,
    Hoody,
}

/// Sleeve cuff corners `(inner, outer)` for a sleeve between `armpit` and `shoulder`
/// pointing outwards (towards -x) and down by `angle` radians.
fn sleeve(armpit: Pt, shoulder: Pt, angle: f64, length: f64, half_cuff: f64) -> (Pt, Pt, Pt) {
    let m = lerp(armpit, shoulder, 0.5);
    let d = [-angle.cos(), angle.sin()];
    let e = [angle.sin(), angle.cos()]; // towards the armpit side
    let c = [m[0] + length * d[0], m[1] + length * d[1]];
    let inner = [c[0] + half_cuff * e[0], c[1] + half_cuff * e[1]];
    let outer = [c[0] - half_cuff * e[0], c[1] - half_cuff * e[1]];
    (inner, outer, d)
}

fn top(
    rng: &mut impl Rng,
    pose: &mut impl Rng,
    kind: TopKind,
    long: bool,
    front: bool,
) -> Template {
    let shoulder_y = -0.38;
    let hem_y = 0.4;
    let armpit_half_width = uniform(rng, 0.25, 0.31);
    let hem_half_width = armpit_half_width * uniform(rng, 0.92, 1.0);
    let shoulder_half_width = armpit_half_width * uniform(rng, 0.86, 1.0);
    let neck_half_width = match kind {
        TopKind::Tshirt => uniform(rng, 0.08, 0.11),
        TopKind::Polo => uniform(rng, 0.09, 0.12),
        TopKind::Hoody => uniform(rng, 0.09, 0.11),
    };
    let armpit_y = shoulder_y + uniform(rng, 0.19, 0.25);
    let armpit = [-armpit_half_width, armpit_y];
    let shoulder = [-shoulder_half_width, shoulder_y + uniform(rng, 0.03, 0.05)];
    let span = dist(armpit, shoulder);
    // Sleeve length and cuff width belong to the cut; each sleeve has its own
    // pose (angle, and a little shortening where it lies bunched up).
    let (length, cuff) = if long {
        (
            uniform(rng, 0.5, 0.64),
            span * 0.5 * uniform(rng, 0.45, 0.6),
        )
    } else {
        (
            uniform(rng, 0.15, 0.24),
            span * 0.5 * uniform(rng, 0.75, 0.95),
        )
    };
    let max_angle = if long { 0.95 } else { 0.9 };
    let mut sleeve_pose = || {
        (
            uniform(pose, 0.2, max_angle),
            length * uniform(pose, 0.93, 1.0),
            cuff * uniform(pose, 0.95, 1.05),
        )
    };
    let (angle_r, length_r, cuff_r) = sleeve_pose();
    let (angle_l, length_l, cuff_l) = sleeve_pose();
    let (r_in, r_out, r_dir) = sleeve(armpit, shoulder, angle_r, length_r, cuff_r);
    let (l_in_m, l_out_m, l_dir_m) = sleeve(armpit, shoulder, angle_l, length_l, cuff_l);
    let (l_in, l_out) = (mirror(l_in_m), mirror(l_out_m));
    let l_dir = mirror(l_dir_m);
    let neck_r = [-neck_half_width, shoulder_y];
    let front_neck_depth = uniform(rng, 0.05, 0.09);
    let back_neck_depth = uniform(rng, 0.015, 0.03);
    let neck_depth = if front {
        front_neck_depth
    } else {
        back_neck_depth
    };

    let mut o = Outline::start("bottom-left", [hem_half_width, hem_y]);
    o.line([-hem_half_width, hem_y], Some("bottom-right"))
        .line(armpit, Some("right-armpit"))
        .line(r_in, Some("right-sleeve-inner"))
        .line(r_out, Some("right-sleeve-outer"))
        .line(shoulder, Some("right-shoulder"));
    let mut details = Vec::new();
    match kind {
        TopKind::Tshirt => {
            o.line(neck_r, Some("neckline-right")).curve(
                [0.0, shoulder_y + 2.0 * neck_depth],
                mirror(neck_r),
                Some("neckline-left"),
            );
            // A ribbed neck band following the neckline curve.
            let ctrl = [0.0, shoulder_y + 2.0 * neck_depth];
            let n = 16;
            let mut band = Vec::with_capacity(2 * n + 2);
            for k in 0..=n {
                let t = k as f64 / n as f64;
                band.push(lerp(
                    lerp(neck_r, ctrl, t),
                    lerp(ctrl, mirror(neck_r), t),
                    t,
                ));
            }
            for k in (0..=n).rev() {
                let p = band[k];
                band.push([p[0] * 0.9, p[1] + 0.022]);
            }
            details.push(poly(band, Paint::Shade(0.86), Side::Front));
            if rng.random::<f64>() < 0.5 {
                // A printed motif on the chest.
                let c = [uniform(rng, -0.08, 0.08), uniform(rng, -0.15, 0.05)];
                let r = uniform(rng, 0.05, 0.1);
                details.push(disc(c, r, Paint::Secondary, Side::Front));
            }
        }
        TopKind::Polo => {
            let collar_height = uniform(rng, 0.04, 0.07);
            let collar_r = [
                -neck_half_width * uniform(rng, 0.8, 0.95),
                shoulder_y - collar_height,
            ];
            o.line(neck_r, Some("neckline-right"))
                .line(collar_r, Some("collar-right"))
                .curve(
                    [0.0, shoulder_y - collar_height - 0.015],
                    mirror(collar_r),
                    Some("collar-left"),
                )
                .line(mirror(neck_r), Some("neckline-left"));
            // Collar flaps, placket and buttons on the front.
            let tip = [0.0, shoulder_y + uniform(rng, 0.1, 0.14)];
            let flap_r = vec![
                neck_r,
                [-neck_half_width * 0.2, shoulder_y],
                [-0.012, tip[1]],
                [-neck_half_width * 0.9, shoulder_y + 0.09],
            ];
            let flap_l: Vec<Pt> = flap_r.iter().map(|p| mirror(*p)).collect();
            details.push(poly(flap_r, Paint::Shade(1.12), Side::Front));
            details.push(poly(flap_l, Paint::Shade(1.12), Side::Front));
            let bottom = tip[1] + uniform(rng, 0.08, 0.12);
            details.push(poly(
                vec![
                    [-0.025, tip[1]],
                    [0.025, tip[1]],
                    [0.025, bottom],
                    [-0.025, bottom],
                ],
                Paint::Shade(0.9),
                Side::Front,
            ));
            for k in 0..3 {
                let y = tip[1] + 0.02 + (bottom - tip[1] - 0.03) * k as f64 / 2.0;
                details.push(disc([0.0, y], 0.009, Paint::Secondary, Side::Front));
            }
            details.push(poly(
                vec![neck_r, collar_r, mirror(collar_r), mirror(neck_r)],
                Paint::Shade(1.08),
                Side::Back,
            ));
        }
        TopKind::Hoody => {
            let hood_half_width = neck_half_width * uniform(rng, 1.25, 1.6);
            let hood_height = uniform(rng, 0.17, 0.25);
            let top = [uniform(pose, -0.03, 0.03), shoulder_y - hood_height];
            let hood_r = [-hood_half_width, shoulder_y + 0.005];
            o.line(hood_r, Some("hood-right"))
                .curve(
                    [-hood_half_width * 1.05, shoulder_y - hood_height * 1.05],
                    top,
                    Some("hood-top"),
                )
                .curve(
                    [hood_half_width * 1.05, shoulder_y - hood_height * 1.05],
                    mirror(hood_r),
                    Some("hood-left"),
                );
            // Face opening (the lining shows), strings and a kangaroo pocket.
            let open = vec![
                [-hood_half_width * 0.75, shoulder_y + 0.01],
                [-hood_half_width * 0.55, shoulder_y - hood_height * 0.55],
                [top[0] * 0.5, shoulder_y - hood_height * 0.7],
                [hood_half_width * 0.55, shoulder_y - hood_height * 0.55],
                [hood_half_width * 0.75, shoulder_y + 0.01],
                [0.0, shoulder_y + 0.07],
            ];
            details.push(poly(open, Paint::Shade(0.62), Side::Front));
            for sx in [-1.0, 1.0] {
                let a = [sx * 0.035, shoulder_y + 0.05];
                let b = [
                    sx * uniform(pose, 0.03, 0.06),
                    shoulder_y + uniform(pose, 0.17, 0.25),
                ];
                details.push(seg(a, b, 0.006, Paint::Secondary, Side::Front));
            }
            let pocket_top_y = uniform(rng, 0.1, 0.17);
            details.push(poly(
                vec![
                    [-hem_half_width * 0.62, hem_y - 0.06],
                    [hem_half_width * 0.62, hem_y - 0.06],
                    [hem_half_width * 0.45, pocket_top_y],
                    [-hem_half_width * 0.45, pocket_top_y],
                ],
                Paint::Shade(0.88),
                Side::Front,
            ));
            // Hem band, both sides.
            for side in [Side::Front, Side::Back] {
                details.push(poly(
                    vec![
                        [-hem_half_width, hem_y - 0.05],
                        [hem_half_width, hem_y - 0.05],
                        [hem_half_width, hem_y],
                        [-hem_half_width, hem_y],
                    ],
                    Paint::Shade(0.85),
                    side,
                ));
            }
        }
    }
    o.line(mirror(shoulder), Some("left-shoulder"))
        .line(l_out, Some("left-sleeve-outer"))
        .line(l_in, Some("left-sleeve-inner"))
        .line(mirror(armpit), Some("left-armpit"));
    // Ribbed cuffs on long sleeves.
    if long {
        for (inner, outer, d) in [(r_in, r_out, r_dir), (l_in, l_out, l_dir)] {
            let back = 0.05;
            let ib = [inner[0] - back * d[0], inner[1] - back * d[1]];
            let ob = [outer[0] - back * d[0], outer[1] - back * d[1]];
            for side in [Side::Front, Side::Back] {
                details.push(poly(vec![ib, inner, outer, ob], Paint::Shade(0.84), side));
            }
        }
    }
    // Neck label on the back.
    details.push(poly(
        vec![
            [-0.03, shoulder_y + 0.01],
            [0.03, shoulder_y + 0.01],
            [0.03, shoulder_y + 0.05],
            [-0.03, shoulder_y + 0.05],
        ],
        Paint::Secondary,
        Side::Back,
    ));
    Template {
        outline: o.close(),
        details,
    }
}

fn pants(rng: &mut impl Rng, pose: &mut impl Rng) -> Template {
    let waist_y = -0.5;
    let waist_width = uniform(rng, 0.19, 0.24);
    let crotch_y = waist_y + uniform(rng, 0.27, 0.34);
    let hem = uniform(rng, 0.065, 0.09);
    // The inseam of trousers is 1.7-2.3 times their flat waist width (a 40 cm waist
    // over a 68-92 cm inseam: sizing tables from short chinos to long skinny jeans).
    let leg = 2.0 * waist_width * uniform(rng, 1.7, 2.3);
    let leg_end = |beta: f64| -> (Pt, Pt) {
        let o = [waist_width * 0.5, crotch_y];
        let c = [o[0] + leg * beta.sin(), o[1] + leg * beta.cos()];
        let n = [beta.cos(), -beta.sin()];
        let outer = [c[0] + hem * n[0], c[1] + hem * n[1]];
        let inner = [c[0] - hem * n[0], c[1] - hem * n[1]];
        (outer, inner)
    };
    // Legs spread a little at least, so the crotch is a visible corner.
    let (left_outer, left_inner) = leg_end(uniform(pose, 0.1, 0.45));
    let (right_outer_m, right_inner_m) = leg_end(uniform(pose, 0.1, 0.45));
    let (right_outer, right_inner) = (mirror(right_outer_m), mirror(right_inner_m));
    let hip = waist_width + uniform(rng, 0.005, 0.025);
    let mut o = Outline::start("left-leg-outer", left_outer);
    o.line(left_inner, Some("left-leg-inner"))
        .line([0.0, crotch_y], Some("crotch"))
        .line(right_inner, Some("right-leg-inner"))
        .line(right_outer, Some("right-leg-outer"))
        .line([-hip, waist_y + 0.15], None)
        .line([-waist_width, waist_y], Some("top-right"))
        .line([waist_width, waist_y], Some("top-left"))
        .line([hip, waist_y + 0.15], None);
    let mut details = Vec::new();
    for side in [Side::Front, Side::Back] {
        details.push(poly(
            vec![
                [-waist_width, waist_y],
                [waist_width, waist_y],
                [waist_width, waist_y + 0.04],
                [-waist_width, waist_y + 0.04],
            ],
            Paint::Shade(0.88),
            side,
        ));
    }
    // Fly, front pockets, a button.
    details.push(seg(
        [0.02, waist_y + 0.04],
        [0.03, crotch_y - 0.05],
        0.003,
        Paint::Stitch,
        Side::Front,
    ));
    details.push(seg(
        [0.03, crotch_y - 0.05],
        [0.0, crotch_y - 0.02],
        0.003,
        Paint::Stitch,
        Side::Front,
    ));
    for sx in [-1.0, 1.0] {
        details.push(seg(
            [sx * (waist_width - 0.09), waist_y + 0.04],
            [sx * waist_width, waist_y + 0.11],
            0.003,
            Paint::Stitch,
            Side::Front,
        ));
        // Back pockets.
        let c = [sx * waist_width * 0.5, waist_y + 0.15];
        details.push(poly(
            vec![
                [c[0] - 0.055, c[1] - 0.05],
                [c[0] + 0.055, c[1] - 0.05],
                [c[0] + 0.05, c[1] + 0.05],
                [c[0], c[1] + 0.07],
                [c[0] - 0.05, c[1] + 0.05],
            ],
            Paint::Shade(0.85),
            Side::Back,
        ));
    }
    details.push(disc(
        [0.0, waist_y + 0.02],
        0.012,
        Paint::Secondary,
        Side::Front,
    ));
    // Hems on both legs, both sides.
    for (outer, inner) in [(left_outer, left_inner), (right_outer, right_inner)] {
        let up = [0.0, -0.035];
        let mut q = vec![inner, outer];
        q.push([outer[0] + up[0], outer[1] + up[1]]);
        q.push([inner[0] + up[0], inner[1] + up[1]]);
        for side in [Side::Front, Side::Back] {
            details.push(poly(q.clone(), Paint::Shade(0.9), side));
        }
    }
    Template {
        outline: o.close(),
        details,
    }
}

fn towel(rng: &mut impl Rng) -> Template {
    let half_width = uniform(rng, 0.28, 0.5);
    let half_height = 0.5;
    let mut o = Outline::start("bottom-left", [half_width, half_height]);
    o.line([-half_width, half_height], Some("bottom-right"))
        .line([-half_width, -half_height], Some("top-right"))
        .line([half_width, -half_height], Some("top-left"));
    let band_lo = half_height - uniform(rng, 0.07, 0.1);
    let band_hi = band_lo - uniform(rng, 0.04, 0.08);
    let mut details = Vec::new();
    for side in [Side::Front, Side::Back] {
        // A woven band near the bottom edge only, and half_width tag at the top-left corner.
        details.push(poly(
            vec![
                [-half_width, band_hi],
                [half_width, band_hi],
                [half_width, band_lo],
                [-half_width, band_lo],
            ],
            Paint::Secondary,
            side,
        ));
        details.push(poly(
            vec![
                [-half_width, half_height - 0.025],
                [half_width, half_height - 0.025],
                [half_width, half_height],
                [-half_width, half_height],
            ],
            Paint::Shade(0.85),
            side,
        ));
        details.push(poly(
            vec![
                [-half_width, -half_height],
                [half_width, -half_height],
                [half_width, -half_height + 0.025],
                [-half_width, -half_height + 0.025],
            ],
            Paint::Shade(0.85),
            side,
        ));
    }
    details.push(poly(
        vec![
            [half_width - 0.09, -half_height + 0.03],
            [half_width - 0.03, -half_height + 0.03],
            [half_width - 0.03, -half_height + 0.1],
            [half_width - 0.09, -half_height + 0.1],
        ],
        Paint::Stitch,
        Side::Front,
    ));
    Template {
        outline: o.close(),
        details,
    }
}

fn skirt(rng: &mut impl Rng) -> Template {
    let hem_y = 0.5;
    let waist_half_width = uniform(rng, 0.2, 0.28);
    let hem_half_width = waist_half_width * uniform(rng, 1.4, 2.1);
    let mut o = Outline::start("bottom-left", [hem_half_width, hem_y]);
    o.curve(
        [0.0, hem_y + uniform(rng, 0.03, 0.09)],
        [-hem_half_width, hem_y],
        Some("bottom-right"),
    )
    .line([-waist_half_width, -hem_y], Some("top-right"))
    .curve(
        [0.0, -hem_y - 0.02],
        [waist_half_width, -hem_y],
        Some("top-left"),
    );
    let mut details = Vec::new();
    for side in [Side::Front, Side::Back] {
        details.push(poly(
            vec![
                [-waist_half_width, -hem_y],
                [waist_half_width, -hem_y],
                [waist_half_width * 1.01, -hem_y + 0.07],
                [-waist_half_width * 1.01, -hem_y + 0.07],
            ],
            Paint::Shade(0.82),
            side,
        ));
    }
    if rng.random::<f64>() < 0.6 {
        let pleats = rng.random_range(4..9);
        for k in 1..pleats {
            let t = k as f64 / pleats as f64 * 2.0 - 1.0;
            details.push(seg(
                [t * waist_half_width, -hem_y + 0.07],
                [t * hem_half_width * 0.97, hem_y],
                0.005,
                Paint::Shade(0.8),
                Side::Front,
            ));
        }
    }
    details.push(seg(
        [0.0, -hem_y + 0.07],
        [0.0, -hem_y + 0.25],
        0.004,
        Paint::Stitch,
        Side::Back,
    ));
    Template {
        outline: o.close(),
        details,
    }
}

fn bluse(rng: &mut impl Rng, front: bool) -> Template {
    let shoulder_y = -0.36;
    let hem_y = 0.36;
    let armpit_half_width = uniform(rng, 0.26, 0.32);
    let hem_half_width = armpit_half_width * uniform(rng, 0.92, 1.02);
    let shoulder_half_width = armpit_half_width * uniform(rng, 0.68, 0.82);
    let neck_half_width = uniform(rng, 0.08, 0.11);
    let collar_height = uniform(rng, 0.035, 0.06);
    let armpit_y = shoulder_y + uniform(rng, 0.2, 0.26);
    let armpit = [-armpit_half_width, armpit_y];
    let shoulder = [-shoulder_half_width, shoulder_y + uniform(rng, 0.02, 0.04)];
    let neck_r = [-neck_half_width, shoulder_y];
    let collar_r = [
        -neck_half_width * uniform(rng, 0.75, 0.9),
        shoulder_y - collar_height,
    ];
    let mid = [0.0, hem_y + uniform(rng, 0.05, 0.09)];
    let hole = [
        -(shoulder_half_width + (armpit_half_width - shoulder_half_width) * 0.15),
        armpit_y - 0.04,
    ];
    let mut o = Outline::start("bottom-left", [hem_half_width, hem_y]);
    o.line(mid, Some("bottom-middle"))
        .line([-hem_half_width, hem_y], Some("bottom-right"))
        .line(armpit, Some("right-armpit"))
        .curve(hole, shoulder, Some("right-shoulder"))
        .line(neck_r, Some("neckline-right"))
        .line(collar_r, Some("collar-right"))
        .curve(
            [0.0, shoulder_y - collar_height - 0.012],
            mirror(collar_r),
            Some("collar-left"),
        )
        .line(mirror(neck_r), Some("neckline-left"))
        .line(mirror(shoulder), Some("left-shoulder"))
        .curve(mirror(hole), mirror(armpit), Some("left-armpit"));
    let mut details = Vec::new();
    let tip = [0.0, shoulder_y + uniform(rng, 0.09, 0.13)];
    let flap_r = vec![
        neck_r,
        [-neck_half_width * 0.2, shoulder_y],
        [-0.01, tip[1]],
        [-neck_half_width * 1.0, shoulder_y + 0.08],
    ];
    let flap_l: Vec<Pt> = flap_r.iter().map(|p| mirror(*p)).collect();
    details.push(poly(flap_r, Paint::Shade(1.12), Side::Front));
    details.push(poly(flap_l, Paint::Shade(1.12), Side::Front));
    details.push(seg(tip, mid, 0.004, Paint::Shade(0.82), Side::Front));
    let n_buttons = rng.random_range(4..7);
    for k in 0..n_buttons {
        let t = (k as f64 + 0.5) / n_buttons as f64;
        let p = lerp(tip, mid, t * 0.92);
        details.push(disc([0.015, p[1]], 0.009, Paint::Secondary, Side::Front));
    }
    details.push(poly(
        vec![neck_r, collar_r, mirror(collar_r), mirror(neck_r)],
        Paint::Shade(1.08),
        Side::Back,
    ));
    details.push(seg(
        [0.0, shoulder_y + 0.02],
        [
            0.0,
            if front {
                shoulder_y + 0.02
            } else {
                shoulder_y + 0.12
            },
        ],
        0.004,
        Paint::Shade(0.85),
        Side::Back,
    ));
    Template {
        outline: o.close(),
        details,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn templates_list_the_taxonomy_landmarks_in_polygon_order() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        for g in 0..garm_taxonomy::N_GARMENTS {
            for front in [true, false] {
                for _ in 0..20 {
                    let cut: [u8; 32] = rng.random();
                    let t = template(g, front, &cut, &mut rng);
                    let names: Vec<&str> = t.outline.iter().filter_map(|v| v.landmark).collect();
                    assert_eq!(names, garm_taxonomy::garment_landmarks(g), "garment {g}");
                    let pts: Vec<Pt> = t.outline.iter().map(|v| v.p).collect();
                    assert!(signed_area(&pts) > 0.0, "garment {g} turns the wrong way");
                    assert!(!self_intersects(&pts), "garment {g} self-intersects");
                }
            }
        }
    }

    #[test]
    fn point_in_polygon_follows_even_odd() {
        let sq = [[0.0, 0.0], [2.0, 0.0], [2.0, 2.0], [0.0, 2.0]];
        assert!(point_in_polygon([1.0, 1.0], &sq));
        assert!(!point_in_polygon([3.0, 1.0], &sq));
        assert!(!point_in_polygon([1.0, -0.5], &sq));
    }
}
