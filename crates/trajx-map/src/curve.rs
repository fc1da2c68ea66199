//! Plan-view geometries: the pieces of a road's reference line.
//!
//! Each [`Geometry`] starts at `(x, y)` with heading `hdg` at road distance `s` and is evaluated
//! in its local distance `ds` in `[0, length]`:
//!
//! - **line** and **arc**: closed form.
//! - **spiral** (clothoid, curvature linear in `ds`): the heading is closed form; the position is
//!   the integral of `(cos, sin)` of the heading, taken by 8-point Gauss-Legendre quadrature over
//!   steps of at most [`SPIRAL_STEP_M`] from a table of exact nodes built at load time. The
//!   quadrature error over such a step is below 1e-12 m for any curvature a road has (it is exact
//!   for polynomials of degree 15 in `ds`), so a spiral is accurate to far better than a
//!   millimetre over its whole length.
//! - **poly3** (deprecated in 1.6) and **paramPoly3**: the parameter is taken as the arc length
//!   (`u = ds` for poly3; `p = ds` for `pRange="arcLength"` and `p = ds / length` for
//!   `pRange="normalized"`), as libOpenDRIVE and esmini do. For the curves road tools write (`bU`
//!   close to 1) this is the arc length to well under a millimetre per 100 m; the heading is the
//!   direction of the curve's true derivative either way.

use serde::{Deserialize, Serialize};

/// The longest quadrature step for spirals, metres (for spirals longer than
/// [`SPIRAL_MAX_NODES`] steps the step grows so that the table stays bounded).
pub const SPIRAL_STEP_M: f64 = 1.0;
/// The most nodes a spiral's table holds.
pub const SPIRAL_MAX_NODES: f64 = 100_000.0;

/// The node spacing of a spiral of `length_m`.
#[inline]
fn spiral_step(length_m: f64) -> f64 {
    SPIRAL_STEP_M.max(length_m / SPIRAL_MAX_NODES)
}

/// The kind of a geometry and its parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum GeometryKind {
    /// `<line/>`.
    Line,
    /// `<arc curvature>`, 1/m, positive to the left.
    Arc {
        /// Curvature, 1/m.
        curvature: f64,
    },
    /// `<spiral curvStart curvEnd>`.
    Spiral {
        /// Curvature at `ds = 0`, 1/m.
        curv_start: f64,
        /// Curvature at `ds = length`, 1/m.
        curv_end: f64,
        /// Exact positions `[x, y]` in the local frame (start at the origin, heading 0) every
        /// [`SPIRAL_STEP_M`] metres, built by [`Geometry::new`].
        #[serde(skip)]
        nodes: Vec<[f64; 2]>,
    },
    /// `<poly3 a b c d>`: `v(u) = a + b u + c u^2 + d u^3` in the local frame.
    Poly3 {
        /// Constant term.
        a: f64,
        /// Linear term.
        b: f64,
        /// Quadratic term.
        c: f64,
        /// Cubic term.
        d: f64,
    },
    /// `<paramPoly3>`: `u(p)`, `v(p)` cubics in the local frame.
    ParamPoly3 {
        /// `[aU, bU, cU, dU]`.
        u: [f64; 4],
        /// `[aV, bV, cV, dV]`.
        v: [f64; 4],
        /// `pRange`.
        p_range: PRange,
    },
}

/// The parameter range of a paramPoly3.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum PRange {
    /// `p` runs over `[0, length]`.
    ArcLength,
    /// `p` runs over `[0, 1]` (the default).
    #[default]
    Normalized,
}

/// A point of a curve with its heading and curvature.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct CurvePose {
    /// x, metres.
    pub x_m: f64,
    /// y, metres.
    pub y_m: f64,
    /// Heading, radians, counter-clockwise from x.
    pub hdg_rad: f64,
    /// Curvature, 1/m, positive when turning left.
    pub curvature: f64,
}

/// One `<geometry>` of a plan view.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Geometry {
    /// Start, metres along the road.
    pub s_m: f64,
    /// Start x, metres.
    pub x_m: f64,
    /// Start y, metres.
    pub y_m: f64,
    /// Start heading, radians.
    pub hdg_rad: f64,
    /// Length, metres.
    pub length_m: f64,
    /// What it is.
    pub kind: GeometryKind,
}

/// 8-point Gauss-Legendre nodes and weights on [-1, 1].
const GL8: [(f64, f64); 8] = [
    (-0.960_289_856_497_536_3, 0.101_228_536_290_376_26),
    (-0.796_666_477_413_626_7, 0.222_381_034_453_374_47),
    (-0.525_532_409_916_329, 0.313_706_645_877_887_3),
    (-0.183_434_642_495_649_8, 0.362_683_783_378_362),
    (0.183_434_642_495_649_8, 0.362_683_783_378_362),
    (0.525_532_409_916_329, 0.313_706_645_877_887_3),
    (0.796_666_477_413_626_7, 0.222_381_034_453_374_47),
    (0.960_289_856_497_536_3, 0.101_228_536_290_376_26),
];

/// Heading of a spiral in its local frame at `u`.
#[inline]
fn spiral_theta(k0: f64, dk: f64, u: f64) -> f64 {
    u * (k0 + 0.5 * dk * u)
}

/// `integral_a^b (cos, sin)(theta(u)) du` by 8-point Gauss-Legendre.
#[inline]
fn spiral_integral(k0: f64, dk: f64, a: f64, b: f64) -> [f64; 2] {
    let half = 0.5 * (b - a);
    let mid = 0.5 * (a + b);
    let mut acc = [0.0, 0.0];
    for (x, w) in GL8 {
        let th = spiral_theta(k0, dk, mid + half * x);
        let (s, c) = th.sin_cos();
        acc[0] += w * c;
        acc[1] += w * s;
    }
    [acc[0] * half, acc[1] * half]
}

impl Geometry {
    /// A geometry; builds the spiral node table.
    #[must_use]
    pub fn new(
        s_m: f64,
        x_m: f64,
        y_m: f64,
        hdg_rad: f64,
        length_m: f64,
        kind: GeometryKind,
    ) -> Self {
        let kind = match kind {
            GeometryKind::Spiral {
                curv_start,
                curv_end,
                ..
            } => {
                let dk = if length_m > 0.0 {
                    (curv_end - curv_start) / length_m
                } else {
                    0.0
                };
                // Truncation is intended: the count of whole steps.
                let step = spiral_step(length_m);
                let n = (length_m.max(0.0) / step)
                    .ceil()
                    .min(SPIRAL_MAX_NODES + 1.0) as usize;
                let mut nodes = Vec::with_capacity(n + 1);
                let mut p = [0.0, 0.0];
                nodes.push(p);
                for i in 0..n {
                    let a = i as f64 * step;
                    let b = (a + step).min(length_m);
                    let d = spiral_integral(curv_start, dk, a, b);
                    p = [p[0] + d[0], p[1] + d[1]];
                    nodes.push(p);
                }
                GeometryKind::Spiral {
                    curv_start,
                    curv_end,
                    nodes,
                }
            }
            k => k,
        };
        Self {
            s_m,
            x_m,
            y_m,
            hdg_rad,
            length_m,
            kind,
        }
    }

    /// The pose at local distance `ds` (clamped to `[0, length]`).
    #[must_use]
    #[inline]
    pub fn eval(&self, ds: f64) -> CurvePose {
        let ds = ds.clamp(0.0, self.length_m.max(0.0));
        // local frame: (u, v, heading, curvature)
        let (u, v, h, k) = match &self.kind {
            GeometryKind::Line => (ds, 0.0, 0.0, 0.0),
            GeometryKind::Arc { curvature } => {
                let k = *curvature;
                let th = k * ds;
                if k.abs() < 1e-12 {
                    (ds, 0.0, th, k)
                } else {
                    let (s, c) = th.sin_cos();
                    (s / k, (1.0 - c) / k, th, k)
                }
            }
            GeometryKind::Spiral {
                curv_start,
                curv_end,
                nodes,
            } => {
                let dk = if self.length_m > 0.0 {
                    (curv_end - curv_start) / self.length_m
                } else {
                    0.0
                };
                let step = spiral_step(self.length_m);
                let i = ((ds / step).floor() as usize).min(nodes.len().saturating_sub(1));
                let a = i as f64 * step;
                let base = nodes.get(i).copied().unwrap_or([0.0, 0.0]);
                let d = if ds > a {
                    spiral_integral(*curv_start, dk, a, ds)
                } else {
                    [0.0, 0.0]
                };
                (
                    base[0] + d[0],
                    base[1] + d[1],
                    spiral_theta(*curv_start, dk, ds),
                    curv_start + dk * ds,
                )
            }
            GeometryKind::Poly3 { a, b, c, d } => {
                let u = ds;
                let v = a + u * (b + u * (c + u * d));
                let dv = b + u * (2.0 * c + u * 3.0 * d);
                let ddv = 2.0 * c + 6.0 * d * u;
                (u, v, dv.atan(), ddv / (1.0 + dv * dv).powf(1.5))
            }
            GeometryKind::ParamPoly3 { u, v, p_range } => {
                let p = match p_range {
                    PRange::ArcLength => ds,
                    PRange::Normalized => {
                        if self.length_m > 0.0 {
                            ds / self.length_m
                        } else {
                            0.0
                        }
                    }
                };
                let cub = |c: &[f64; 4]| c[0] + p * (c[1] + p * (c[2] + p * c[3]));
                let d1 = |c: &[f64; 4]| c[1] + p * (2.0 * c[2] + p * 3.0 * c[3]);
                let d2 = |c: &[f64; 4]| 2.0 * c[2] + 6.0 * c[3] * p;
                let (du, dv) = (d1(u), d1(v));
                let (ddu, ddv) = (d2(u), d2(v));
                let n2 = du * du + dv * dv;
                let k = if n2 > 0.0 {
                    (du * ddv - dv * ddu) / n2.powf(1.5)
                } else {
                    0.0
                };
                (cub(u), cub(v), dv.atan2(du), k)
            }
        };
        let (sh, ch) = self.hdg_rad.sin_cos();
        CurvePose {
            x_m: self.x_m + ch * u - sh * v,
            y_m: self.y_m + sh * u + ch * v,
            hdg_rad: self.hdg_rad + h,
            curvature: k,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spiral_with_constant_curvature_is_the_arc() {
        let k = 0.02;
        let arc = Geometry::new(
            0.0,
            1.0,
            2.0,
            0.3,
            150.0,
            GeometryKind::Arc { curvature: k },
        );
        let spi = Geometry::new(
            0.0,
            1.0,
            2.0,
            0.3,
            150.0,
            GeometryKind::Spiral {
                curv_start: k,
                curv_end: k,
                nodes: Vec::new(),
            },
        );
        for i in 0..=300 {
            let ds = f64::from(i) * 0.5;
            let a = arc.eval(ds);
            let b = spi.eval(ds);
            assert!((a.x_m - b.x_m).abs() < 1e-9, "ds {ds}: {a:?} vs {b:?}");
            assert!((a.y_m - b.y_m).abs() < 1e-9, "ds {ds}: {a:?} vs {b:?}");
            assert!((a.hdg_rad - b.hdg_rad).abs() < 1e-12);
        }
    }

    #[test]
    fn clothoid_matches_the_fresnel_series() {
        // A clothoid from curvature 0 with rate c: x(s) = sum (-1)^n (c/2)^(2n) s^(4n+1) /
        // ((4n+1) (2n)!), y(s) = sum (-1)^n (c/2)^(2n+1) s^(4n+3) / ((4n+3) (2n+1)!).
        let (c, len) = (1.0 / (100.0 * 50.0), 100.0);
        let g = Geometry::new(
            0.0,
            0.0,
            0.0,
            0.0,
            len,
            GeometryKind::Spiral {
                curv_start: 0.0,
                curv_end: c * len,
                nodes: Vec::new(),
            },
        );
        for ds in [0.0_f64, 13.7, 50.0, 99.2, 100.0] {
            let a: f64 = c / 2.0;
            let (mut x, mut y, mut fact) = (0.0, 0.0, 1.0_f64);
            for n in 0..20_i32 {
                // fact = (2n)!
                if n > 0 {
                    fact *= f64::from(2 * n - 1) * f64::from(2 * n);
                }
                let sign = if n % 2 == 0 { 1.0 } else { -1.0 };
                x += sign * a.powi(2 * n) * ds.powi(4 * n + 1) / (f64::from(4 * n + 1) * fact);
                y += sign * a.powi(2 * n + 1) * ds.powi(4 * n + 3)
                    / (f64::from(4 * n + 3) * fact * f64::from(2 * n + 1));
            }
            let p = g.eval(ds);
            assert!((p.x_m - x).abs() < 1e-9, "x at {ds}: {} vs {x}", p.x_m);
            assert!((p.y_m - y).abs() < 1e-9, "y at {ds}: {} vs {y}", p.y_m);
            assert!((p.hdg_rad - a * ds * ds).abs() < 1e-12);
        }
    }

    #[test]
    fn param_poly3_ranges_agree_and_heading_is_the_derivative_direction() {
        // the same cubic curve written with both parameter ranges
        let len = 80.0_f64;
        let (u, v) = ([0.0, 1.0, 0.0, -1e-5], [0.0, 0.0, 2e-3, -1e-5]);
        let scale = |c: [f64; 4]| [c[0], c[1] * len, c[2] * len * len, c[3] * len.powi(3)];
        let arc = Geometry::new(
            0.0,
            5.0,
            -3.0,
            0.4,
            len,
            GeometryKind::ParamPoly3 {
                u,
                v,
                p_range: PRange::ArcLength,
            },
        );
        let norm = Geometry::new(
            0.0,
            5.0,
            -3.0,
            0.4,
            len,
            GeometryKind::ParamPoly3 {
                u: scale(u),
                v: scale(v),
                p_range: PRange::Normalized,
            },
        );
        let poly3 = Geometry::new(
            0.0,
            5.0,
            -3.0,
            0.4,
            len,
            GeometryKind::Poly3 {
                a: 0.0,
                b: 0.0,
                c: 2e-3,
                d: -1e-5,
            },
        );
        for i in 0..=80 {
            let ds = f64::from(i);
            let (a, b) = (arc.eval(ds), norm.eval(ds));
            assert!(
                (a.x_m - b.x_m).abs() < 1e-9 && (a.y_m - b.y_m).abs() < 1e-9,
                "{a:?} {b:?}"
            );
            assert!((a.hdg_rad - b.hdg_rad).abs() < 1e-12);
            assert!((a.curvature - b.curvature).abs() < 1e-12);
            // heading = direction of the finite-difference derivative, for both kinds
            for g in [&arc, &poly3] {
                let h = 1e-5;
                let (p, q) = (g.eval((ds - h).max(0.0)), g.eval((ds + h).min(len)));
                let dir = (q.y_m - p.y_m).atan2(q.x_m - p.x_m);
                let mid = g.eval(0.5 * ((ds - h).max(0.0) + (ds + h).min(len)));
                assert!((dir - mid.hdg_rad).abs() < 1e-6, "{:?} at {ds}", g.kind);
            }
        }
        // poly3: v(u) in the local frame, rotated by hdg about the start
        let p = poly3.eval(10.0);
        let v10 = 2e-3 * 100.0 - 1e-5 * 1000.0;
        let (s, c) = 0.4_f64.sin_cos();
        assert!((p.x_m - (5.0 + c * 10.0 - s * v10)).abs() < 1e-12);
        assert!((p.y_m - (-3.0 + s * 10.0 + c * v10)).abs() < 1e-12);
    }
}
