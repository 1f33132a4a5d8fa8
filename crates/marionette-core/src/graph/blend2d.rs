//! 2D blend spaces: clips placed at points of a parameter plane (e.g. velocity x / z), and
//! the weights of each point at a parameter.
//!
//! * **Freeform** ([`BlendSpace2D::freeform`]): the points are triangulated once (Delaunay:
//!   every triangle whose circumcircle holds no other point; ties between co-circular
//!   points are broken so the triangles do not overlap). Inside a triangle the weights are
//!   the barycentric coordinates; outside the hull the parameter is moved to the nearest
//!   point of the hull and weighted linearly on that edge, so the weights are continuous
//!   everywhere. Collinear points interpolate along their line.
//! * **Gradient band** ([`BlendSpace2D::gradient_band`], Johansen's cartesian form):
//!   each point's influence is `hᵢ(p) = minⱼ clamp(1 − (p − pᵢ)·(pⱼ − pᵢ) / |pⱼ − pᵢ|², 0, 1)`,
//!   normalized; smoother than triangles on sparse sets, no hull to leave. The nearest
//!   point's `h` is always positive, so the sum never vanishes.
//! * **Polar gradient band** ([`BlendSpace2D::polar_gradient_band`], Johansen's polar form,
//!   for directional sets such as velocity points around an idle at the origin): the same
//!   influences with `p − pᵢ` and `pⱼ − pᵢ` measured in polar terms — the change of
//!   magnitude over the pair's mean magnitude, and the angle (times
//!   [`POLAR_ANGLE_SCALE`]) — so that a direction between two points blends them at the
//!   speed asked, instead of cutting the corner towards the centre. A point at the origin
//!   has no direction: its pairs use the angle between the parameter and the other point.
//!   Continuous wherever the parameter is off the origin when no point sits at the origin,
//!   and everywhere when one does and the directions go all round (neighbours less than
//!   180° apart).
//! * **Grid** ([`BlendSpace2D::grid`]): one clip per cell corner of a cartesian grid,
//!   bilinear weights, the parameter clamped to the grid.
//!
//! Weights are non-negative, sum to 1, are exactly 1 at a point's own parameter, and move
//! continuously with the parameter. [`BlendSpace2D::weights`] allocates nothing.

use glam::Vec2;

use super::error::GraphError;
use crate::animator::MAX_MEMBERS;

/// How the points are laid out.
#[derive(Clone, Debug, PartialEq)]
enum Layout {
    /// One point.
    Single,
    /// Collinear points, in order along `dir` from `origin`.
    Line {
        origin: Vec2,
        dir: Vec2,
        order: Vec<u8>,
    },
    /// Delaunay triangles and the hull edges (edges of one triangle only).
    Triangles {
        triangles: Vec<[u8; 3]>,
        hull: Vec<[u8; 2]>,
    },
    /// `xs.len() × ys.len()` points, row-major (`index = iy · nx + ix`).
    Grid { xs: Vec<f32>, ys: Vec<f32> },
    /// Gradient bands (no structure beyond the points).
    Band,
    /// Polar gradient bands.
    PolarBand,
}

/// How much an angle (radians) counts against a relative change of magnitude in polar
/// gradient bands (Johansen's and Unity's choice: 2).
pub const POLAR_ANGLE_SCALE: f32 = 2.0;

/// Below this length a point or parameter counts as the origin (no direction).
const POLAR_ORIGIN: f32 = 1e-6;

/// Unsigned angle between `a` and `b` (0 when either is at the origin).
fn angle_between(a: Vec2, b: Vec2) -> f32 {
    if a.length() < POLAR_ORIGIN || b.length() < POLAR_ORIGIN {
        0.0
    } else {
        a.angle_to(b).abs()
    }
}

/// The polar coordinates of `q − pᵢ` and `pⱼ − pᵢ` for the pair `(pᵢ, pⱼ)`.
fn polar_pair(pi: Vec2, pj: Vec2, q: Vec2) -> (Vec2, Vec2) {
    let (li, lj, lq) = (pi.length(), pj.length(), q.length());
    let (a_ij, a_iq, scale) = if li < POLAR_ORIGIN {
        (angle_between(q, pj), 0.0, 1.0)
    } else if lj < POLAR_ORIGIN {
        let a = angle_between(q, pi);
        (a, a, 1.0)
    } else {
        let a_ij = angle_between(pi, pj);
        let a_iq = if a_ij <= 0.0 {
            0.0
        } else if lq < POLAR_ORIGIN {
            a_ij
        } else {
            let a = angle_between(pi, q);
            // Signed towards pⱼ (nearly opposite pairs have no side: unsigned).
            if a_ij < 0.99 * std::f32::consts::PI && cross(pi, q) * cross(pi, pj) < 0.0 {
                -a
            } else {
                a
            }
        };
        (a_ij, a_iq, POLAR_ANGLE_SCALE)
    };
    let mean = 0.5 * (li + lj);
    (
        Vec2::new((lq - li) / mean, a_iq * scale),
        Vec2::new((lj - li) / mean, a_ij * scale),
    )
}

/// Clips on a 2D parameter plane (see the module docs). At most [`MAX_MEMBERS`] points.
#[derive(Clone, Debug, PartialEq)]
pub struct BlendSpace2D {
    points: Vec<(Vec2, usize)>,
    layout: Layout,
}

fn cross(a: Vec2, b: Vec2) -> f32 {
    a.x * b.y - a.y * b.x
}

/// Twice the signed area of `abc` (positive counter-clockwise).
fn area2(a: Vec2, b: Vec2, c: Vec2) -> f32 {
    cross(b - a, c - a)
}

/// Whether `p` lies strictly inside the circumcircle of counter-clockwise `abc` (in f64,
/// with a relative tolerance so co-circular points count as outside).
fn in_circle(a: Vec2, b: Vec2, c: Vec2, p: Vec2) -> bool {
    let (ax, ay) = (f64::from(a.x - p.x), f64::from(a.y - p.y));
    let (bx, by) = (f64::from(b.x - p.x), f64::from(b.y - p.y));
    let (cx, cy) = (f64::from(c.x - p.x), f64::from(c.y - p.y));
    let (a2, b2, c2) = (ax * ax + ay * ay, bx * bx + by * by, cx * cx + cy * cy);
    let det = ax * (by * c2 - b2 * cy) - ay * (bx * c2 - b2 * cx) + a2 * (bx * cy - by * cx);
    let scale = a2.max(b2).max(c2);
    det > 1e-9 * scale * scale
}

/// Whether segments `ab` and `cd` cross at a point interior to both.
fn segments_cross(a: Vec2, b: Vec2, c: Vec2, d: Vec2) -> bool {
    let d1 = area2(a, b, c);
    let d2 = area2(a, b, d);
    let d3 = area2(c, d, a);
    let d4 = area2(c, d, b);
    let eps = 1e-7 * (b - a).length_squared().max((d - c).length_squared());
    ((d1 > eps && d2 < -eps) || (d1 < -eps && d2 > eps))
        && ((d3 > eps && d4 < -eps) || (d3 < -eps && d4 > eps))
}

/// Barycentric coordinates of `p` in `abc`.
fn barycentric(a: Vec2, b: Vec2, c: Vec2, p: Vec2) -> [f32; 3] {
    let total = area2(a, b, c);
    let wa = area2(p, b, c) / total;
    let wb = area2(a, p, c) / total;
    [wa, wb, 1.0 - wa - wb]
}

impl BlendSpace2D {
    fn check_points(points: &[(Vec2, usize)]) -> Result<(), GraphError> {
        if points.is_empty() || points.len() > MAX_MEMBERS {
            return Err(GraphError::new(format!(
                "2D blend space: {} points (1 to {MAX_MEMBERS})",
                points.len()
            )));
        }
        for (i, &(p, clip)) in points.iter().enumerate() {
            if !p.is_finite() {
                return Err(GraphError::new(format!(
                    "2D blend space: point {i} (clip {clip}) is at ({}, {}), not finite",
                    p.x, p.y
                )));
            }
            if let Some(j) = points[..i].iter().position(|q| q.0 == p) {
                return Err(GraphError::new(format!(
                    "2D blend space: points {j} and {i} are both at ({}, {})",
                    p.x, p.y
                )));
            }
        }
        Ok(())
    }

    /// A freeform space over `(parameter, clip)` points (distinct, finite; 1 to
    /// [`MAX_MEMBERS`]), triangulated here.
    pub fn freeform(points: &[(Vec2, usize)]) -> Result<BlendSpace2D, GraphError> {
        Self::check_points(points)?;
        let pts: Vec<Vec2> = points.iter().map(|p| p.0).collect();
        let n = pts.len();
        let extent = pts
            .iter()
            .fold(0.0f32, |m, p| m.max((*p - pts[0]).length()));
        let flat = 1e-6 * extent * extent;
        // Every counter-clockwise triangle with an empty circumcircle, then the first of
        // any overlapping ones (co-circular points).
        let mut candidates = Vec::new();
        for i in 0..n {
            for j in i + 1..n {
                for k in j + 1..n {
                    let (mut b, mut c) = (j, k);
                    let s = area2(pts[i], pts[b], pts[c]);
                    if s.abs() <= flat {
                        continue;
                    }
                    if s < 0.0 {
                        std::mem::swap(&mut b, &mut c);
                    }
                    let empty = (0..n).all(|m| {
                        m == i || m == b || m == c || !in_circle(pts[i], pts[b], pts[c], pts[m])
                    });
                    if empty {
                        candidates.push([i as u8, b as u8, c as u8]);
                    }
                }
            }
        }
        let mut triangles: Vec<[u8; 3]> = Vec::new();
        for t in candidates {
            let overlaps = triangles.iter().any(|u| {
                let edges = |x: &[u8; 3]| {
                    [(x[0], x[1]), (x[1], x[2]), (x[2], x[0])]
                        .map(|(a, b)| (pts[a as usize], pts[b as usize]))
                };
                let crossing = edges(&t)
                    .iter()
                    .any(|&(a, b)| edges(u).iter().any(|&(c, d)| segments_cross(a, b, c, d)));
                let centroid = |x: &[u8; 3]| {
                    (pts[x[0] as usize] + pts[x[1] as usize] + pts[x[2] as usize]) / 3.0
                };
                let inside = |x: &[u8; 3], p: Vec2| {
                    barycentric(
                        pts[x[0] as usize],
                        pts[x[1] as usize],
                        pts[x[2] as usize],
                        p,
                    )
                    .iter()
                    .all(|&w| w > 1e-6)
                };
                crossing || inside(u, centroid(&t)) || inside(&t, centroid(u))
            });
            if !overlaps {
                triangles.push(t);
            }
        }
        let layout = if n == 1 {
            Layout::Single
        } else if triangles.is_empty() {
            // Collinear: order along the direction of the farthest point from the first.
            let far = pts
                .iter()
                .copied()
                .max_by(|a, b| (*a - pts[0]).length().total_cmp(&(*b - pts[0]).length()))
                .unwrap_or(pts[0]);
            let dir = (far - pts[0]).normalize();
            let mut order: Vec<u8> = (0..n as u8).collect();
            order.sort_by(|&a, &b| {
                (pts[a as usize] - pts[0])
                    .dot(dir)
                    .total_cmp(&(pts[b as usize] - pts[0]).dot(dir))
            });
            Layout::Line {
                origin: pts[0],
                dir,
                order,
            }
        } else {
            let mut hull = Vec::new();
            for t in &triangles {
                for (a, b) in [(t[0], t[1]), (t[1], t[2]), (t[2], t[0])] {
                    let shared = triangles
                        .iter()
                        .filter(|u| u.contains(&a) && u.contains(&b));
                    if shared.count() == 1 {
                        hull.push([a, b]);
                    }
                }
            }
            Layout::Triangles { triangles, hull }
        };
        Ok(BlendSpace2D {
            points: points.to_vec(),
            layout,
        })
    }

    /// A gradient-band space over `(parameter, clip)` points (distinct, finite; 1 to
    /// [`MAX_MEMBERS`]).
    pub fn gradient_band(points: &[(Vec2, usize)]) -> Result<BlendSpace2D, GraphError> {
        Self::check_points(points)?;
        Ok(BlendSpace2D {
            points: points.to_vec(),
            layout: Layout::Band,
        })
    }

    /// A polar gradient-band space over `(parameter, clip)` points (distinct, finite; 1 to
    /// [`MAX_MEMBERS`]): for directional sets (see the module docs).
    pub fn polar_gradient_band(points: &[(Vec2, usize)]) -> Result<BlendSpace2D, GraphError> {
        Self::check_points(points)?;
        Ok(BlendSpace2D {
            points: points.to_vec(),
            layout: Layout::PolarBand,
        })
    }

    /// A cartesian grid: `xs` and `ys` strictly increasing and finite, `clips` row-major
    /// (`clips[iy · xs.len() + ix]` at `(xs[ix], ys[iy])`), at most [`MAX_MEMBERS`] cells.
    pub fn grid(xs: &[f32], ys: &[f32], clips: &[usize]) -> Result<BlendSpace2D, GraphError> {
        for (what, axis) in [("x", xs), ("y", ys)] {
            if axis.is_empty() || axis.iter().any(|v| !v.is_finite()) {
                return Err(GraphError::new(format!(
                    "grid blend space: the {what} axis needs finite values"
                )));
            }
            if let Some(w) = axis.windows(2).find(|w| w[1] <= w[0]) {
                return Err(GraphError::new(format!(
                    "grid blend space: {what} values {} then {} do not increase",
                    w[0], w[1]
                )));
            }
        }
        if clips.len() != xs.len() * ys.len() {
            return Err(GraphError::new(format!(
                "grid blend space: {} clips for {} × {} cells",
                clips.len(),
                xs.len(),
                ys.len()
            )));
        }
        let points: Vec<(Vec2, usize)> = clips
            .iter()
            .enumerate()
            .map(|(i, &c)| (Vec2::new(xs[i % xs.len()], ys[i / xs.len()]), c))
            .collect();
        Self::check_points(&points)?;
        Ok(BlendSpace2D {
            points,
            layout: Layout::Grid {
                xs: xs.to_vec(),
                ys: ys.to_vec(),
            },
        })
    }

    /// The points: `(parameter, clip)`; [`BlendSpace2D::weights`] writes one weight per point.
    #[must_use]
    pub fn points(&self) -> &[(Vec2, usize)] {
        &self.points
    }

    /// The triangles of a freeform space (point indices, counter-clockwise); empty otherwise.
    #[must_use]
    pub fn triangles(&self) -> &[[u8; 3]] {
        match &self.layout {
            Layout::Triangles { triangles, .. } => triangles,
            _ => &[],
        }
    }

    /// Writes each point's weight at `parameter` into `out[..points().len()]` (the rest of
    /// `out` is left alone). A non-finite parameter counts as the first point's.
    ///
    /// # Panics
    /// If `out` is shorter than the number of points.
    pub fn weights(&self, parameter: Vec2, out: &mut [f32]) {
        let n = self.points.len();
        let out = &mut out[..n];
        out.fill(0.0);
        if !parameter.is_finite() {
            out[0] = 1.0;
            return;
        }
        let pts = |i: u8| self.points[i as usize].0;
        match &self.layout {
            Layout::Single => out[0] = 1.0,
            Layout::Line { origin, dir, order } => {
                let at = |i: u8| (pts(i) - *origin).dot(*dir);
                let x = (parameter - *origin).dot(*dir);
                line_weights(order, at, x, out);
            }
            Layout::Band => self.band_weights(parameter, out, |pi, pj, q| (q - pi, pj - pi)),
            Layout::PolarBand => self.band_weights(parameter, out, polar_pair),
            Layout::Grid { xs, ys } => {
                let (ix, fx) = axis_cell(xs, parameter.x);
                let (iy, fy) = axis_cell(ys, parameter.y);
                let nx = xs.len();
                let jx = (ix + 1).min(nx - 1);
                let jy = (iy + 1).min(ys.len() - 1);
                out[iy * nx + ix] += (1.0 - fx) * (1.0 - fy);
                out[iy * nx + jx] += fx * (1.0 - fy);
                out[jy * nx + ix] += (1.0 - fx) * fy;
                out[jy * nx + jx] += fx * fy;
            }
            Layout::Triangles { triangles, hull } => {
                // The triangle holding the parameter (the one whose smallest coordinate is
                // largest, so points on shared edges are decided the same way every time).
                let mut best: Option<([f32; 3], &[u8; 3])> = None;
                for t in triangles {
                    let w = barycentric(pts(t[0]), pts(t[1]), pts(t[2]), parameter);
                    let low = w[0].min(w[1]).min(w[2]);
                    if best.is_none_or(|(b, _)| low > b[0].min(b[1]).min(b[2])) {
                        best = Some((w, t));
                    }
                }
                if let Some((w, t)) = best.filter(|(w, _)| w.iter().all(|&x| x >= -1e-6)) {
                    let w = w.map(|x| x.max(0.0));
                    let sum = w[0] + w[1] + w[2];
                    for (k, &i) in t.iter().enumerate() {
                        out[i as usize] = w[k] / sum;
                    }
                    return;
                }
                // Outside the hull: the nearest point of the nearest hull edge.
                let mut nearest = (f32::INFINITY, 0u8, 0u8, 0.0f32);
                for &[a, b] in hull {
                    let (pa, pb) = (pts(a), pts(b));
                    let ab = pb - pa;
                    let s = ((parameter - pa).dot(ab) / ab.length_squared()).clamp(0.0, 1.0);
                    let d = (pa + ab * s - parameter).length_squared();
                    if d < nearest.0 {
                        nearest = (d, a, b, s);
                    }
                }
                let (_, a, b, s) = nearest;
                out[a as usize] += 1.0 - s;
                out[b as usize] += s;
            }
        }
    }
}

impl BlendSpace2D {
    /// Gradient-band weights, `coords(pᵢ, pⱼ, q)` giving `q − pᵢ` and `pⱼ − pᵢ` in the
    /// band's terms. Where every influence vanishes (only possible in polar form, on sparse
    /// sets) the nearest point takes the weight.
    fn band_weights(
        &self,
        parameter: Vec2,
        out: &mut [f32],
        coords: impl Fn(Vec2, Vec2, Vec2) -> (Vec2, Vec2),
    ) {
        let mut sum = 0.0;
        for (i, &(pi, _)) in self.points.iter().enumerate() {
            let mut h = 1.0f32;
            for (j, &(pj, _)) in self.points.iter().enumerate() {
                if i != j {
                    let (to_q, to_j) = coords(pi, pj, parameter);
                    h = h.min((1.0 - to_q.dot(to_j) / to_j.length_squared()).clamp(0.0, 1.0));
                }
            }
            out[i] = h;
            sum += h;
        }
        if sum > 0.0 {
            for w in out.iter_mut() {
                *w /= sum;
            }
        } else {
            let nearest = (0..self.points.len())
                .min_by(|&a, &b| {
                    let d = |i: usize| (self.points[i].0 - parameter).length_squared();
                    d(a).total_cmp(&d(b))
                })
                .unwrap_or(0);
            out[nearest] = 1.0;
        }
    }
}

/// Weights along a line of points sorted by `at`, clamped at the ends.
fn line_weights(order: &[u8], at: impl Fn(u8) -> f32, x: f32, out: &mut [f32]) {
    let first = order[0];
    let last = order[order.len() - 1];
    if x <= at(first) {
        out[first as usize] = 1.0;
        return;
    }
    if x >= at(last) {
        out[last as usize] = 1.0;
        return;
    }
    for w in order.windows(2) {
        let (a, b) = (at(w[0]), at(w[1]));
        if x <= b {
            let s = (x - a) / (b - a);
            out[w[0] as usize] = 1.0 - s;
            out[w[1] as usize] = s;
            return;
        }
    }
}

/// The cell of `x` on `axis` and the fraction across it (clamped to the axis).
fn axis_cell(axis: &[f32], x: f32) -> (usize, f32) {
    if axis.len() == 1 || x <= axis[0] {
        return (0, 0.0);
    }
    let last = axis.len() - 1;
    if x >= axis[last] {
        return (last, 0.0);
    }
    let i = axis.partition_point(|&v| v <= x) - 1;
    (i, (x - axis[i]) / (axis[i + 1] - axis[i]))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn square_is_two_triangles() {
        let s = BlendSpace2D::freeform(&[
            (Vec2::new(0.0, 0.0), 0),
            (Vec2::new(1.0, 0.0), 1),
            (Vec2::new(1.0, 1.0), 2),
            (Vec2::new(0.0, 1.0), 3),
        ])
        .unwrap();
        assert_eq!(s.triangles().len(), 2);
    }

    #[test]
    fn collinear_points_interpolate_on_their_line() {
        let s = BlendSpace2D::freeform(&[
            (Vec2::new(2.0, 0.0), 0),
            (Vec2::new(0.0, 0.0), 1),
            (Vec2::new(1.0, 0.0), 2),
        ])
        .unwrap();
        let mut w = [0.0; 3];
        s.weights(Vec2::new(1.5, 3.0), &mut w);
        assert_eq!(w, [0.5, 0.0, 0.5]);
    }

    /// Around an idle at the origin, a direction between two points at their speed blends
    /// them and keeps the speed better than the cartesian bands, which cut the corner
    /// towards the idle.
    #[test]
    fn polar_bands_keep_the_speed_between_directions() {
        let mut points = vec![(Vec2::ZERO, 0)];
        for k in 0..6 {
            let a = k as f32 * std::f32::consts::TAU / 6.0;
            points.push((Vec2::new(a.cos(), a.sin()) * 2.0, k + 1));
        }
        let polar = BlendSpace2D::polar_gradient_band(&points).unwrap();
        let cartesian = BlendSpace2D::gradient_band(&points).unwrap();
        let speed = |s: &BlendSpace2D, q: Vec2| {
            let mut w = [0.0; 8];
            s.weights(q, &mut w);
            points
                .iter()
                .zip(w)
                .map(|(p, w)| p.0.length() * w)
                .sum::<f32>()
        };
        for k in 0..60 {
            let a = k as f32 * std::f32::consts::TAU / 60.0 + 0.01;
            let q = Vec2::new(a.cos(), a.sin()) * 2.0;
            let (sp, sc) = (speed(&polar, q), speed(&cartesian, q));
            assert!(
                (sp - 2.0).abs() <= (sc - 2.0).abs() + 1e-6,
                "at {q}: {sp} vs {sc}"
            );
        }
        // Halfway between two directions at their speed: the idle's share (Johansen's form:
        // the origin pairs measure the parameter's full magnitude against the angle).
        let q = Vec2::new(30f32.to_radians().cos(), 30f32.to_radians().sin()) * 2.0;
        let mut w = [0.0; 8];
        polar.weights(q, &mut w);
        assert!((w[1] - w[2]).abs() < 1e-6, "{w:?}");
        assert!(w[0] < 0.15 && w[1] > 0.4, "{w:?}");
        let mut wc = [0.0; 8];
        cartesian.weights(q, &mut wc);
        assert!(w[0] < wc[0], "{w:?} vs {wc:?}");
    }

    #[test]
    fn bad_points_are_refused() {
        assert!(BlendSpace2D::freeform(&[]).is_err());
        assert!(BlendSpace2D::freeform(&[(Vec2::ZERO, 0), (Vec2::ZERO, 1)]).is_err());
        assert!(BlendSpace2D::grid(&[0.0, 0.0], &[0.0], &[0, 1]).is_err());
        assert!(BlendSpace2D::grid(&[0.0, 1.0], &[0.0], &[0]).is_err());
    }
}
