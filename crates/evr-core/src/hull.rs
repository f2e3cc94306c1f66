//! The body's outline from touches (Fig. 3.2 E): each touch gives a point on the body's
//! perimeter (the camera-to-target distance along the approach direction); their convex
//! hull approximates the body in embodied units.

/// A point in the body's floor plane, embodied units, relative to the camera's pan axis.
pub type Point2 = [f64; 2];

/// The perimeter point of one touch: `extent` (embodied) along the unit approach
/// direction `(cos a, sin a)` at `angle_rad`.
pub fn touch_point(angle_rad: f64, extent: f64) -> Point2 {
    [extent * angle_rad.cos(), extent * angle_rad.sin()]
}

/// Convex hull (counter-clockwise, Andrew's monotone chain) of the touch points; fewer
/// than three non-collinear points give the points themselves (sorted).
pub fn convex_hull(points: &[Point2]) -> Vec<Point2> {
    let mut p: Vec<Point2> = points
        .iter()
        .copied()
        .filter(|q| q[0].is_finite() && q[1].is_finite())
        .collect();
    p.sort_by(|a, b| a[0].total_cmp(&b[0]).then(a[1].total_cmp(&b[1])));
    p.dedup();
    if p.len() < 3 {
        return p;
    }
    let cross = |o: Point2, a: Point2, b: Point2| {
        (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
    };
    let mut hull: Vec<Point2> = Vec::with_capacity(2 * p.len());
    for &q in &p {
        while hull.len() >= 2 && cross(hull[hull.len() - 2], hull[hull.len() - 1], q) <= 0.0 {
            hull.pop();
        }
        hull.push(q);
    }
    let lower = hull.len() + 1;
    for &q in p.iter().rev().skip(1) {
        while hull.len() >= lower && cross(hull[hull.len() - 2], hull[hull.len() - 1], q) <= 0.0 {
            hull.pop();
        }
        hull.push(q);
    }
    hull.pop();
    hull
}

/// Width of a hull across the unit direction at `angle_rad` (the extent of the
/// projections onto it).
pub fn width_along(hull: &[Point2], angle_rad: f64) -> f64 {
    let (s, c) = angle_rad.sin_cos();
    let proj = hull.iter().map(|q| q[0] * c + q[1] * s);
    let lo = proj.clone().fold(f64::INFINITY, f64::min);
    let hi = proj.fold(f64::NEG_INFINITY, f64::max);
    if hi >= lo { hi - lo } else { 0.0 }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hull_of_a_square_with_interior_points() {
        let pts = [
            [0.0, 0.0],
            [1.0, 0.0],
            [1.0, 1.0],
            [0.0, 1.0],
            [0.5, 0.5],
            [0.2, 0.7],
        ];
        let h = convex_hull(&pts);
        assert_eq!(h.len(), 4);
        assert!((width_along(&h, 0.0) - 1.0).abs() < 1e-12);
        assert!((width_along(&h, std::f64::consts::FRAC_PI_4) - 2f64.sqrt()).abs() < 1e-12);
    }
}
