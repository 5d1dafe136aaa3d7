//! Anti-aliased polygon coverage: a scanline rasteriser with a few sub-scanlines
//! per pixel row and exact horizontal coverage, non-zero winding rule.
//!
//! Coordinates are continuous pixel coordinates: pixel `(i, j)` covers
//! `[i, i+1) x [j, j+1)`.

/// Sub-scanlines per pixel row.
const SUB: usize = 4;

#[derive(Clone, Copy)]
struct Edge {
    y0: f32,
    y1: f32,
    x0: f32,
    slope: f32,
    dir: i32,
}

/// Calls `row(y, x0, coverage)` for every pixel row the polygon touches inside a
/// `width` x `height` image; `coverage[k]` (in `0..=1`) belongs to pixel `x0 + k`.
pub fn coverage_rows(
    poly: &[[f32; 2]],
    width: usize,
    height: usize,
    mut row: impl FnMut(usize, usize, &[f32]),
) {
    if poly.len() < 3 || width == 0 || height == 0 {
        return;
    }
    let mut edges: Vec<Edge> = Vec::with_capacity(poly.len());
    let (mut min_x, mut max_x, mut min_y, mut max_y) = (
        f32::INFINITY,
        f32::NEG_INFINITY,
        f32::INFINITY,
        f32::NEG_INFINITY,
    );
    for i in 0..poly.len() {
        let a = poly[i];
        let b = poly[(i + 1) % poly.len()];
        min_x = min_x.min(a[0]);
        max_x = max_x.max(a[0]);
        min_y = min_y.min(a[1]);
        max_y = max_y.max(a[1]);
        if a[1] == b[1] {
            continue;
        }
        let (top, bot, dir) = if a[1] < b[1] { (a, b, 1) } else { (b, a, -1) };
        edges.push(Edge {
            y0: top[1],
            y1: bot[1],
            x0: top[0],
            slope: (bot[0] - top[0]) / (bot[1] - top[1]),
            dir,
        });
    }
    if !(min_x < width as f32 && max_x > 0.0 && min_y < height as f32 && max_y > 0.0) {
        return;
    }
    edges.sort_by(|a, b| a.y0.total_cmp(&b.y0));
    let px0 = min_x.max(0.0).floor() as usize;
    let px1 = (max_x.ceil() as usize).min(width);
    let py0 = min_y.max(0.0).floor() as usize;
    let py1 = (max_y.ceil() as usize).min(height);
    let span_w = px1 - px0;
    let mut cov = vec![0.0f32; span_w + 1];
    let mut active: Vec<Edge> = Vec::new();
    let mut next = 0;
    let mut xs: Vec<(f32, i32)> = Vec::new();
    let w = 1.0 / SUB as f32;
    for y in py0..py1 {
        cov.iter_mut().for_each(|c| *c = 0.0);
        let mut lo = usize::MAX;
        let mut hi = 0usize;
        for s in 0..SUB {
            let ys = y as f32 + (s as f32 + 0.5) * w;
            while next < edges.len() && edges[next].y0 <= ys {
                active.push(edges[next]);
                next += 1;
            }
            active.retain(|e| e.y1 > ys);
            xs.clear();
            for e in &active {
                if e.y0 <= ys {
                    xs.push((e.x0 + (ys - e.y0) * e.slope, e.dir));
                }
            }
            xs.sort_by(|a, b| a.0.total_cmp(&b.0));
            let mut winding = 0;
            let mut start = 0.0f32;
            for &(x, d) in &xs {
                let was = winding != 0;
                winding += d;
                let is = winding != 0;
                if !was && is {
                    start = x;
                } else if was && !is {
                    let a = (start - px0 as f32).max(0.0);
                    let b = (x - px0 as f32).min(span_w as f32);
                    if b > a {
                        add_span(&mut cov, a, b, w);
                        lo = lo.min(a as usize);
                        hi = hi.max((b.ceil() as usize).min(span_w));
                    }
                }
            }
        }
        if lo < hi {
            for c in &mut cov[lo..hi] {
                *c = c.min(1.0);
            }
            row(y, px0 + lo, &cov[lo..hi]);
        }
    }
}

/// Adds weight `w` times the covered fraction of each pixel of `[a, b)`.
fn add_span(cov: &mut [f32], a: f32, b: f32, w: f32) {
    let ia = a as usize;
    let ib = b as usize;
    if ia == ib {
        cov[ia] += (b - a) * w;
        return;
    }
    cov[ia] += (ia as f32 + 1.0 - a) * w;
    for c in &mut cov[ia + 1..ib] {
        *c += w;
    }
    let tail = b - ib as f32;
    if tail > 0.0 {
        cov[ib] += tail * w;
    }
}

/// The coverage of a polygon as a full `width x height` mask (tests, depth maps).
pub fn coverage_mask(poly: &[[f32; 2]], width: usize, height: usize) -> Vec<f32> {
    let mut mask = vec![0.0f32; width * height];
    coverage_rows(poly, width, height, |y, x0, c| {
        mask[y * width + x0..y * width + x0 + c.len()].copy_from_slice(c);
    });
    mask
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_axis_aligned_rectangle_covers_exactly_its_pixels() {
        // [1.5, 4.5) x [1, 3): columns 2 and 3 are full, 1 and 4 half covered;
        // rows 1 and 2 are full, everything else empty. Total area 3 * 2 = 6.
        let rect = [[1.5, 1.0], [4.5, 1.0], [4.5, 3.0], [1.5, 3.0]];
        let m = coverage_mask(&rect, 6, 4);
        let at = |x: usize, y: usize| m[y * 6 + x];
        assert!((at(2, 1) - 1.0).abs() < 1e-6 && (at(3, 2) - 1.0).abs() < 1e-6);
        assert!((at(1, 1) - 0.5).abs() < 1e-6 && (at(4, 2) - 0.5).abs() < 1e-6);
        assert_eq!(at(0, 1), 0.0);
        assert_eq!(at(2, 0), 0.0);
        assert_eq!(at(2, 3), 0.0);
        assert!((m.iter().sum::<f32>() - 6.0).abs() < 1e-4);
    }

    #[test]
    fn triangle_area_is_preserved_and_winding_does_not_matter() {
        // Right triangle with legs 8 and 6: area 24, either orientation.
        let cw = [[1.0, 1.0], [9.0, 1.0], [1.0, 7.0]];
        let ccw = [[1.0, 1.0], [1.0, 7.0], [9.0, 1.0]];
        for t in [cw, ccw] {
            let m = coverage_mask(&t, 10, 8);
            assert!((m.iter().sum::<f32>() - 24.0).abs() < 0.05);
        }
    }

    #[test]
    fn polygons_are_clipped_to_the_image() {
        let big = [[-5.0, -5.0], [20.0, -5.0], [20.0, 20.0], [-5.0, 20.0]];
        let m = coverage_mask(&big, 4, 3);
        assert!(m.iter().all(|&c| (c - 1.0).abs() < 1e-6));
    }
}
