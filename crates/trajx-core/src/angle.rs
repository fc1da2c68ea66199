//! Angles and the linear interpolation of kinematic samples, written once for every crate:
//! the angle wrap, the heading between two headings on the shorter arc, and the 2-vector lerp
//! that trajectory points, simulated vehicle states and reference samples interpolate with.

use std::f64::consts::{PI, TAU};

/// `a_rad` wrapped to `(-pi, pi]`.
///
/// ```
/// use std::f64::consts::PI;
/// assert!((trajx_core::wrap_angle(3.0 * PI) - PI).abs() < 1e-12);
/// assert_eq!(trajx_core::wrap_angle(-PI), PI);
/// ```
#[must_use]
#[inline]
pub fn wrap_angle(a_rad: f64) -> f64 {
    let r = (a_rad + PI).rem_euclid(TAU) - PI;
    if r <= -PI { r + TAU } else { r }
}

/// The heading the fraction `w` of the way from `a_rad` to `b_rad` along the shorter arc:
/// `a_rad` plus `w` times their wrapped difference (not wrapped itself).
///
/// ```
/// use std::f64::consts::PI;
/// // from just below +pi to just above -pi: through pi, not through 0
/// let h = trajx_core::lerp_heading_rad(PI - 0.1, -PI + 0.1, 0.5);
/// assert!((h - PI).abs() < 1e-12);
/// ```
#[must_use]
#[inline]
pub fn lerp_heading_rad(a_rad: f64, b_rad: f64, w: f64) -> f64 {
    a_rad + w * wrap_angle(b_rad - a_rad)
}

/// The point the fraction `w` of the way from `a` to `b` (component-wise `a + w (b - a)`).
#[must_use]
#[inline]
pub fn lerp2(a: [f64; 2], b: [f64; 2], w: f64) -> [f64; 2] {
    [a[0] + w * (b[0] - a[0]), a[1] + w * (b[1] - a[1])]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wrap_lands_in_the_half_open_interval() {
        for k in -40..=40 {
            let a = f64::from(k) * 0.37;
            let w = wrap_angle(a);
            assert!(w > -PI && w <= PI, "{a} -> {w}");
            let turns = (a - w) / TAU;
            assert!((turns - turns.round()).abs() < 1e-9, "{a} -> {w}");
        }
    }

    #[test]
    fn lerp_ends_are_the_inputs() {
        assert_eq!(lerp2([1.0, -2.0], [3.0, 4.0], 0.0), [1.0, -2.0]);
        assert_eq!(lerp2([1.0, -2.0], [3.0, 4.0], 1.0), [3.0, 4.0]);
        assert!((lerp_heading_rad(0.5, 1.5, 1.0) - 1.5).abs() < 1e-15);
    }
}
