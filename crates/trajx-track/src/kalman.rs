//! The Kalman filter: a constant-velocity model over the state `[x_m, y_m, vx_mps, vy_mps]`
//! with an explicit `dt_secs` per step, and numerically careful updates (Cholesky solves, never
//! an explicit inverse; covariance updates that never subtract a gain from the identity where
//! it loses precision: the position update in the `E = R S^-1` form, the others in Joseph's;
//! symmetric results).

use nalgebra::{Matrix2, Matrix4, SMatrix, SVector, Vector2, Vector4};
use serde::{Deserialize, Serialize};
use trajx_core::Cov4;

use crate::TrackError;
use crate::error::check_positive;

/// The state vector `[x_m, y_m, vx_mps, vy_mps]`.
pub type StateVec = Vector4<f64>;
/// A 4x4 matrix over the state (covariance, transition).
pub type StateMat = Matrix4<f64>;

/// The motion model: constant velocity driven by white-noise acceleration.
///
/// The process noise is the continuous white-noise acceleration model: with spectral density
/// `q` (m^2/s^3) per axis, over `dt` seconds
/// `Q = q [[dt^3/3, dt^2/2], [dt^2/2, dt]]` for each of `(x, vx)` and `(y, vy)`. It is isotropic,
/// so filtering in the Setup frame is equivalent to filtering in Road coordinates (see
/// `ARCHITECTURE.md`), and it composes exactly: predicting over `dt1` then `dt2` equals
/// predicting over `dt1 + dt2`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CvModel {
    /// White-noise acceleration spectral density, m^2/s^3 per axis. The paper assumes "a low
    /// process noise" without a number; the default 2.0 m^2/s^3 lets the velocity drift by
    /// about 1.4 m/s over one second, which covers normal highway manoeuvres.
    pub accel_psd_m2ps3: f64,
}

impl Default for CvModel {
    fn default() -> Self {
        Self {
            accel_psd_m2ps3: 2.0,
        }
    }
}

impl CvModel {
    /// Checks the parameter.
    ///
    /// # Errors
    /// [`TrackError::InvalidConfig`] for a non-finite or non-positive density.
    pub fn validate(&self) -> Result<(), TrackError> {
        check_positive("accel_psd_m2ps3", self.accel_psd_m2ps3)
    }

    /// The transition matrix `F(dt)`.
    #[must_use]
    #[inline]
    pub fn transition(&self, dt_secs: f64) -> StateMat {
        let mut f = StateMat::identity();
        f[(0, 2)] = dt_secs;
        f[(1, 3)] = dt_secs;
        f
    }

    /// The process noise `Q(dt)`.
    #[must_use]
    pub fn process_noise(&self, dt_secs: f64) -> StateMat {
        let q = self.accel_psd_m2ps3;
        let dt2 = dt_secs * dt_secs;
        let a = q * dt2 * dt_secs / 3.0;
        let b = q * dt2 / 2.0;
        let c = q * dt_secs;
        StateMat::new(
            a, 0.0, b, 0.0, //
            0.0, a, 0.0, b, //
            b, 0.0, c, 0.0, //
            0.0, b, 0.0, c,
        )
    }
}

/// A Gaussian state estimate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gaussian {
    /// Mean.
    pub x: StateVec,
    /// Covariance (symmetric positive definite).
    pub p: StateMat,
}

/// Makes a matrix exactly symmetric by averaging it with its transpose.
#[must_use]
pub fn symmetrise<const N: usize>(m: &SMatrix<f64, N, N>) -> SMatrix<f64, N, N> {
    (m + m.transpose()) * 0.5
}

/// The inverse of a 4x4 symmetric positive-definite matrix by 2x2 blocks (Schur complement):
/// `A^-1`, `S = D - B^T A^-1 B`, `S^-1` in closed form. Only two divisions lie on the critical
/// path (the Cholesky route has four square roots and four divisions in series, which made it
/// the smoother's bottleneck). `None` when a leading block or the Schur complement is not
/// positive definite, i.e. when the matrix is not. For the covariances met here (condition
/// numbers well under 1e8) this is accurate to ~1e-8 relative; the RTS property tests check the
/// smoother's laws on random ill-scaled covariances.
#[must_use]
pub fn spd4_inverse(m: &StateMat) -> Option<StateMat> {
    // written out over 2x2 blocks as arrays (the generic block views and products showed in
    // the smoother's profile); each sum runs in the order of nalgebra's products, so the
    // result is bitwise that of the block formulas above (tested)
    let g = |r: usize, c: usize| m[(r, c)];
    let a = sym2([[g(0, 0), g(0, 1)], [g(1, 0), g(1, 1)]]);
    let b = [[g(0, 2), g(0, 3)], [g(1, 2), g(1, 3)]];
    let d = [[g(2, 2), g(2, 3)], [g(3, 2), g(3, 3)]];
    let a_inv = inv2(&a)?;
    let x = mul2(&a_inv, &b);
    let btx = mul2(&tr2(&b), &x);
    let s = sym2([
        [d[0][0] - btx[0][0], d[0][1] - btx[0][1]],
        [d[1][0] - btx[1][0], d[1][1] - btx[1][1]],
    ]);
    let s_inv = inv2(&s)?;
    let xs = mul2(&x, &s_inv);
    let xsxt = mul2(&xs, &tr2(&x));
    let tl = sym2([
        [a_inv[0][0] + xsxt[0][0], a_inv[0][1] + xsxt[0][1]],
        [a_inv[1][0] + xsxt[1][0], a_inv[1][1] + xsxt[1][1]],
    ]);
    Some(StateMat::new(
        tl[0][0],
        tl[0][1],
        -xs[0][0],
        -xs[0][1], //
        tl[1][0],
        tl[1][1],
        -xs[1][0],
        -xs[1][1], //
        -xs[0][0],
        -xs[1][0],
        s_inv[0][0],
        s_inv[0][1], //
        -xs[0][1],
        -xs[1][1],
        s_inv[1][0],
        s_inv[1][1],
    ))
}

/// A 2x2 block, row-major.
type Block2 = [[f64; 2]; 2];

#[inline]
fn sym2(m: Block2) -> Block2 {
    let o = (m[0][1] + m[1][0]) * 0.5;
    let p = (m[1][0] + m[0][1]) * 0.5;
    [
        [(m[0][0] + m[0][0]) * 0.5, o],
        [p, (m[1][1] + m[1][1]) * 0.5],
    ]
}

#[inline]
fn tr2(m: &Block2) -> Block2 {
    [[m[0][0], m[1][0]], [m[0][1], m[1][1]]]
}

#[inline]
fn mul2(a: &Block2, b: &Block2) -> Block2 {
    let e = |i: usize, j: usize| a[i][0] * b[0][j] + a[i][1] * b[1][j];
    [[e(0, 0), e(0, 1)], [e(1, 0), e(1, 1)]]
}

/// [`spd2_inverse`] on a block.
#[inline]
fn inv2(s: &Block2) -> Option<Block2> {
    let (a, b, d) = (s[0][0], s[0][1], s[1][1]);
    let det = a * d - b * b;
    if !(a > 0.0 && det > 0.0 && det.is_finite()) {
        return None;
    }
    Some([[d / det, -b / det], [-b / det, a / det]])
}

/// `base + J D J^T` for symmetric `base` and `D`, computing only the upper triangle of the
/// product and mirroring it (exactly symmetric, about a third fewer operations than two full
/// products).
#[must_use]
pub fn add_congruence(base: &StateMat, j: &StateMat, d: &StateMat) -> StateMat {
    let m = mul4(j, d);
    let mut out = *base;
    for r in 0..4 {
        for c in r..4 {
            let mut acc = 0.0;
            for k in 0..4 {
                acc += m[(r, k)] * j[(c, k)];
            }
            let v = (base[(r, c)] + base[(c, r)]) * 0.5 + acc;
            out[(r, c)] = v;
            out[(c, r)] = v;
        }
    }
    out
}

/// The product `m v` of a 4x4 matrix and a 4-vector, accumulated over columns in the order of
/// nalgebra's product (bitwise the same as `m * v`).
#[must_use]
#[inline]
pub fn mul4_vec(m: &StateMat, v: &StateVec) -> StateVec {
    let mut acc = [0.0; 4];
    for (r, a) in acc.iter_mut().enumerate() {
        *a = m[(r, 0)] * v[0];
    }
    for k in 1..4 {
        for (r, a) in acc.iter_mut().enumerate() {
            *a += m[(r, k)] * v[k];
        }
    }
    StateVec::from(acc)
}

/// The 4x4 product `a b`, written out over columns (the generic product was not inlined and
/// showed in the RTS profile). Each output column is accumulated as
/// `a.col(0) b[0,j] + a.col(1) b[1,j] + ...` in that order, as nalgebra does, so the result
/// is bitwise the same as `a * b`.
#[must_use]
#[inline]
pub fn mul4(a: &StateMat, b: &StateMat) -> StateMat {
    let mut out = StateMat::zeros();
    for j in 0..4 {
        let mut acc = [0.0; 4];
        for (r, v) in acc.iter_mut().enumerate() {
            *v = a[(r, 0)] * b[(0, j)];
        }
        for k in 1..4 {
            let bkj = b[(k, j)];
            for (r, v) in acc.iter_mut().enumerate() {
                *v += a[(r, k)] * bkj;
            }
        }
        for (r, v) in acc.iter().enumerate() {
            out[(r, j)] = *v;
        }
    }
    out
}

/// `(I - K H) P (I - K H)^T` for a position measurement (`H = [I 0]`): `i_kh` has the
/// identity in its last two columns, and only its first two are multiplied. The sums run in
/// the order of the full products ([`mul4`]) with the exact zero and one terms left out, so
/// for finite inputs the result is bitwise that of the full products.
#[cfg(test)]
#[must_use]
fn joseph_position(i_kh: &StateMat, p: &StateMat) -> StateMat {
    // A = i_kh P
    let mut a = StateMat::zeros();
    for j in 0..4 {
        for r in 0..4 {
            let mut v = i_kh[(r, 0)] * p[(0, j)] + i_kh[(r, 1)] * p[(1, j)];
            if r >= 2 {
                v += p[(r, j)];
            }
            a[(r, j)] = v;
        }
    }
    // A i_kh^T
    let mut out = StateMat::zeros();
    for j in 0..4 {
        for r in 0..4 {
            let mut v = a[(r, 0)] * i_kh[(j, 0)] + a[(r, 1)] * i_kh[(j, 1)];
            if j >= 2 {
                v += a[(r, j)];
            }
            out[(r, j)] = v;
        }
    }
    out
}

/// A state covariance as a row-major array.
#[must_use]
pub fn cov4_from(m: &StateMat) -> Cov4 {
    let mut c = [[0.0; 4]; 4];
    for (r, row) in c.iter_mut().enumerate() {
        for (k, v) in row.iter_mut().enumerate() {
            *v = m[(r, k)];
        }
    }
    c
}

/// The inverse of a 2x2 symmetric positive-definite matrix, `None` when it is not.
#[must_use]
pub fn spd2_inverse(s: &Matrix2<f64>) -> Option<Matrix2<f64>> {
    let (a, b, d) = (s[(0, 0)], s[(0, 1)], s[(1, 1)]);
    let det = a * d - b * b;
    if !(a > 0.0 && det > 0.0 && det.is_finite()) {
        return None;
    }
    Some(Matrix2::new(d, -b, -b, a) / det)
}

/// The Cholesky factor `L` (`A = L L^T`) of a 4x4 symmetric positive-definite matrix, written
/// out for the fixed size (the generic factorisation dominated the tracker's profile).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Chol4 {
    l: [[f64; 4]; 4],
    inv_diag: [f64; 4],
}

#[expect(
    clippy::needless_range_loop,
    reason = "index-based triangular loops read best here"
)]
impl Chol4 {
    /// Factors `a` (its lower triangle is read); `None` when it is not positive definite or
    /// not finite.
    #[must_use]
    pub fn new(a: &StateMat) -> Option<Self> {
        let mut l = [[0.0; 4]; 4];
        let mut inv_diag = [0.0; 4];
        for j in 0..4 {
            let mut d = a[(j, j)];
            for k in 0..j {
                d -= l[j][k] * l[j][k];
            }
            if !(d > 0.0 && d.is_finite()) {
                return None;
            }
            let djj = d.sqrt();
            l[j][j] = djj;
            inv_diag[j] = 1.0 / djj;
            for i in j + 1..4 {
                let mut s = a[(i, j)];
                for k in 0..j {
                    s -= l[i][k] * l[j][k];
                }
                l[i][j] = s * inv_diag[j];
            }
        }
        Some(Self { l, inv_diag })
    }

    fn solve_in_place(&self, x: &mut [f64; 4]) {
        let l = &self.l;
        for i in 0..4 {
            let mut s = x[i];
            for k in 0..i {
                s -= l[i][k] * x[k];
            }
            x[i] = s * self.inv_diag[i];
        }
        for i in (0..4).rev() {
            let mut s = x[i];
            for k in i + 1..4 {
                s -= l[k][i] * x[k];
            }
            x[i] = s * self.inv_diag[i];
        }
    }

    /// Solves `A x = b`.
    #[must_use]
    pub fn solve_vec(&self, b: &StateVec) -> StateVec {
        let mut x = [b[0], b[1], b[2], b[3]];
        self.solve_in_place(&mut x);
        StateVec::from(x)
    }

    /// Solves `A X = B`. The four right-hand sides are carried together row by row
    /// (unrolled), so the arithmetic runs across independent columns.
    #[must_use]
    pub fn solve_mat(&self, b: &StateMat) -> StateMat {
        #[inline(always)]
        fn axpy(acc: &mut [f64; 4], a: f64, x: &[f64; 4]) {
            for c in 0..4 {
                acc[c] -= a * x[c];
            }
        }
        #[inline(always)]
        fn scale(acc: &mut [f64; 4], d: f64) {
            for v in acc.iter_mut() {
                *v *= d;
            }
        }
        let l = &self.l;
        let d = &self.inv_diag;
        let row = |i: usize| [b[(i, 0)], b[(i, 1)], b[(i, 2)], b[(i, 3)]];
        // forward: L Y = B
        let mut y0 = row(0);
        scale(&mut y0, d[0]);
        let mut y1 = row(1);
        axpy(&mut y1, l[1][0], &y0);
        scale(&mut y1, d[1]);
        let mut y2 = row(2);
        axpy(&mut y2, l[2][0], &y0);
        axpy(&mut y2, l[2][1], &y1);
        scale(&mut y2, d[2]);
        let mut y3 = row(3);
        axpy(&mut y3, l[3][0], &y0);
        axpy(&mut y3, l[3][1], &y1);
        axpy(&mut y3, l[3][2], &y2);
        scale(&mut y3, d[3]);
        // backward: L^T X = Y
        scale(&mut y3, d[3]);
        axpy(&mut y2, l[3][2], &y3);
        scale(&mut y2, d[2]);
        axpy(&mut y1, l[2][1], &y2);
        axpy(&mut y1, l[3][1], &y3);
        scale(&mut y1, d[1]);
        axpy(&mut y0, l[1][0], &y1);
        axpy(&mut y0, l[2][0], &y2);
        axpy(&mut y0, l[3][0], &y3);
        scale(&mut y0, d[0]);
        let x = [y0, y1, y2, y3];
        StateMat::from_fn(|r, c| x[r][c])
    }
}

/// `F P` where `F` has the constant-velocity form `I + dt (e_02 + e_13)` (checked), else the
/// general product.
#[must_use]
pub fn transition_times(f: &StateMat, p: &StateMat) -> StateMat {
    let dt = f[(0, 2)];
    let cv_form = f[(1, 3)] == dt
        && (0..4).all(|r| {
            (0..4).all(|c| {
                let expect = if r == c {
                    1.0
                } else if (r, c) == (0, 2) || (r, c) == (1, 3) {
                    dt
                } else {
                    0.0
                };
                f[(r, c)] == expect
            })
        });
    if !cv_form {
        return f * p;
    }
    let mut fp = *p;
    for c in 0..4 {
        fp[(0, c)] += dt * p[(2, c)];
        fp[(1, c)] += dt * p[(3, c)];
    }
    fp
}

/// A symmetric 4x4 matrix by its 2x2 blocks `[[A, B], [B^T, D]]` (position and velocity),
/// the symmetric blocks stored once: ten numbers instead of sixteen, and every result made
/// from them exactly symmetric.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Sym4 {
    /// `A`: `[a00, a01, a11]`.
    pub a: [f64; 3],
    /// `B`, row-major.
    pub b: [[f64; 2]; 2],
    /// `D`: `[d00, d01, d11]`.
    pub d: [f64; 3],
}

impl Sym4 {
    /// The upper triangle of `m` (the covariances here are exactly symmetric).
    #[inline]
    pub fn upper(m: &StateMat) -> Self {
        Self {
            a: [m[(0, 0)], m[(0, 1)], m[(1, 1)]],
            b: [[m[(0, 2)], m[(0, 3)]], [m[(1, 2)], m[(1, 3)]]],
            d: [m[(2, 2)], m[(2, 3)], m[(3, 3)]],
        }
    }

    /// The full matrix.
    #[inline]
    pub fn matrix(&self) -> StateMat {
        let (a, b, d) = (&self.a, &self.b, &self.d);
        StateMat::new(
            a[0], a[1], b[0][0], b[0][1], //
            a[1], a[2], b[1][0], b[1][1], //
            b[0][0], b[1][0], d[0], d[1], //
            b[0][1], b[1][1], d[1], d[2],
        )
    }

    /// The full matrix by columns (`m[c][r]`; the same as by rows).
    #[inline]
    pub fn cols(&self) -> [[f64; 4]; 4] {
        let (a, b, d) = (&self.a, &self.b, &self.d);
        [
            [a[0], a[1], b[0][0], b[0][1]],
            [a[1], a[2], b[1][0], b[1][1]],
            [b[0][0], b[1][0], d[0], d[1]],
            [b[0][1], b[1][1], d[1], d[2]],
        ]
    }

    /// `self - o`.
    #[inline]
    pub fn sub(&self, o: &Self) -> Self {
        Self {
            a: [self.a[0] - o.a[0], self.a[1] - o.a[1], self.a[2] - o.a[2]],
            b: [
                [self.b[0][0] - o.b[0][0], self.b[0][1] - o.b[0][1]],
                [self.b[1][0] - o.b[1][0], self.b[1][1] - o.b[1][1]],
            ],
            d: [self.d[0] - o.d[0], self.d[1] - o.d[1], self.d[2] - o.d[2]],
        }
    }
}

/// The constant-velocity prediction of a covariance over `dt_secs`:
/// `F P F^T + Q` in closed form on the 2x2 blocks (`F = [[I, dt I], [0, I]]`):
/// `A' = A + dt (B + B^T) + dt^2 D + qa I`, `B' = B + dt D + qb I`, `D' = D + qc I`.
#[inline(always)]
pub(crate) fn predict_cov(p: &Sym4, model: &CvModel, dt_secs: f64) -> Sym4 {
    let dt = dt_secs;
    let q = model.accel_psd_m2ps3;
    // Q(dt): three products per prediction, off the covariance's dependency chain
    let qc = q * dt;
    let qb = qc * dt * 0.5;
    let qa = qc * dt * dt * (1.0 / 3.0);
    let (a, b, d) = (&p.a, &p.b, &p.d);
    // B + dt D (before Q), row-major
    let fb = [
        [b[0][0] + dt * d[0], b[0][1] + dt * d[1]],
        [b[1][0] + dt * d[1], b[1][1] + dt * d[2]],
    ];
    Sym4 {
        a: [
            a[0] + dt * (b[0][0] + fb[0][0]) + qa,
            a[1] + dt * (b[0][1] + fb[1][0]),
            a[2] + dt * (b[1][1] + fb[1][1]) + qa,
        ],
        b: [[fb[0][0] + qb, fb[0][1]], [fb[1][0], fb[1][1] + qb]],
        d: [d[0] + qc, d[1], d[2] + qc],
    }
}

/// The innovation covariance that is not positive definite, as an error (out of line: the
/// filter's loops never take it).
#[cold]
#[inline(never)]
fn innovation_error(s: [f64; 3]) -> TrackError {
    TrackError::Numerical {
        operation: "Kalman update",
        detail: format!(
            "innovation covariance not positive definite: [[{}, {}], [{}, {}]]",
            s[0], s[1], s[1], s[2]
        ),
    }
}

/// The position update on a symmetric covariance: the gain by one reciprocal of the 2x2
/// innovation covariance's determinant, and the posterior covariance `(I - K H) P` on the 2x2
/// blocks (`H = [I 0]`, `P = [[A, B], [B^T, D]]`, `S = A + R`, `K = [K1; K2] = [A; B^T] S^-1`)
/// with the position rows' `I - K1` taken as `E = R S^-1`, equal in exact arithmetic
/// (`I - A S^-1 = (S - A) S^-1`): position block `E A` (the parallel sum `R S^-1 A`), cross
/// block `E B`, velocity block `D - K2 B`, the upper triangle only.
///
/// Why this form: the plain `(I - K H) P` subtracts `K1` from `I`, which loses the position
/// block when the measurement is much more precise than the prior (`K1` near `I`, as when a
/// coasted track meets a camera's lateral fix); Joseph's `(I - K H) P (I - K H)^T + K R K^T`
/// survives that but costs twice the operations, on the forward filter's serial chain. This
/// form never forms `I - K1`. Measured against a 60-digit reference
/// (benches/report/joseph_vs_simple.py, 200 random priors per ratio of prior to measurement
/// variance, 1e2 to 1e14): the position block within 1.1e-14 of its largest variance
/// (Joseph's 4.3e-16, the plain form's up to 0.15), the velocity block within 2.8e-14
/// (Joseph's 5.2e-15, the plain form's 5.0e-14), none not positive definite; over the RTS
/// benchmark's 300 steps 8.5e-16 (Joseph's 9.7e-16). Every product is formed with `adj(S)`
/// and divided by `det` at its end, so the division runs beside the products instead of in
/// front of them (benches/REPORT.md, RTS row: 32.0 -> 28.5 us for 300 steps, forward filter
/// and backward pass, with the smoothed result's printed digits unchanged).
/// Returns the mean, the covariance and the squared Mahalanobis distance of the innovation.
#[inline(always)]
pub(crate) fn update_position_sym(
    x: &[f64; 4],
    p: &Sym4,
    z: [f64; 2],
    r: [f64; 3],
) -> Result<([f64; 4], Sym4, f64), TrackError> {
    let (a, b, d) = (&p.a, &p.b, &p.d);
    let s = [a[0] + r[0], a[1] + r[1], a[2] + r[2]];
    let det = s[0] * s[2] - s[1] * s[1];
    if !(s[0] > 0.0 && det > 0.0 && det.is_finite()) {
        return Err(innovation_error(s));
    }
    // every product below is formed with adj(S) = [[s2, -s1], [-s1, s0]] and divided by
    // det at its end: the division (the filter's longest latency) then runs beside them
    // instead of in front of them on the step-to-step chain
    let inv = 1.0 / det;
    // K = P H^T S^-1 = L adj(S) / det, L = P[:, 0..2]
    let l = [
        [a[0], a[1]],
        [a[1], a[2]],
        [b[0][0], b[1][0]],
        [b[0][1], b[1][1]],
    ];
    let ka = l.map(|[l0, l1]| [l0 * s[2] - l1 * s[1], l1 * s[0] - l0 * s[1]]);
    let y = [z[0] - x[0], z[1] - x[1]];
    let kx = |i: usize| (ka[i][0] * y[0] + ka[i][1] * y[1]) * inv;
    let xo = [x[0] + kx(0), x[1] + kx(1), x[2] + kx(2), x[3] + kx(3)];
    let nis = (y[0] * (s[2] * y[0] - s[1] * y[1]) + y[1] * (s[0] * y[1] - s[1] * y[0])) * inv;
    // E = R S^-1 (= I - K1) as R adj(S)
    let e = [
        [r[0] * s[2] - r[1] * s[1], r[1] * s[0] - r[0] * s[1]],
        [r[1] * s[2] - r[2] * s[1], r[2] * s[0] - r[1] * s[1]],
    ];
    let eb = |i: usize, j: usize| (e[i][0] * b[0][j] + e[i][1] * b[1][j]) * inv;
    let dv = |i: usize, j: usize| {
        d_at(d, i, j) - (ka[2 + i][0] * b[0][j] + ka[2 + i][1] * b[1][j]) * inv
    };
    let po = Sym4 {
        a: [
            (e[0][0] * a[0] + e[0][1] * a[1]) * inv,
            (e[0][0] * a[1] + e[0][1] * a[2]) * inv,
            (e[1][0] * a[1] + e[1][1] * a[2]) * inv,
        ],
        b: [[eb(0, 0), eb(0, 1)], [eb(1, 0), eb(1, 1)]],
        d: [dv(0, 0), dv(0, 1), dv(1, 1)],
    };
    Ok((xo, po, nis))
}

/// Entry `(i, j)` of a symmetric 2x2 block stored as `[m00, m01, m11]`.
#[inline]
fn d_at(d: &[f64; 3], i: usize, j: usize) -> f64 {
    d[i + j]
}

impl Gaussian {
    /// Predicts over `dt_secs` (must be `>= 0`); also returns the transition matrix used.
    /// The covariance is `F P F^T + Q` in closed form on its 2x2 blocks, exactly symmetric
    /// (the upper triangle of `P` is read).
    #[must_use]
    #[inline(always)]
    pub fn predict(&self, model: &CvModel, dt_secs: f64) -> (Self, StateMat) {
        let mut x = self.x;
        x[0] += dt_secs * self.x[2];
        x[1] += dt_secs * self.x[3];
        let p = predict_cov(&Sym4::upper(&self.p), model, dt_secs).matrix();
        (Self { x, p }, model.transition(dt_secs))
    }

    /// Squared Mahalanobis distance of a position measurement `z` with covariance `r`
    /// (2 degrees of freedom); `None` when the innovation covariance is not positive definite.
    #[must_use]
    pub fn position_nis(&self, z: &Vector2<f64>, r: &Matrix2<f64>) -> Option<f64> {
        let s = self.p.fixed_view::<2, 2>(0, 0) + r;
        let inv = spd2_inverse(&s)?;
        let y = z - self.x.fixed_rows::<2>(0);
        Some((y.transpose() * inv * y)[(0, 0)])
    }

    /// Squared Mahalanobis distance of a full-state measurement (position and velocity, 4
    /// degrees of freedom).
    #[must_use]
    pub fn full_nis(&self, z: &StateVec, r: &StateMat) -> Option<f64> {
        let inv = spd4_inverse(&symmetrise(&(self.p + r)))?;
        let y = z - self.x;
        Some(y.dot(&(inv * y)))
    }

    /// The Kalman update with a linear measurement `z = H x + v`, `v ~ N(0, R)`; Joseph-form
    /// covariance. Returns the posterior and the squared Mahalanobis distance of the innovation.
    ///
    /// # Errors
    /// [`TrackError::Numerical`] when the innovation covariance is not positive definite.
    pub fn update<const M: usize>(
        &self,
        h: &SMatrix<f64, M, 4>,
        z: &SVector<f64, M>,
        r: &SMatrix<f64, M, M>,
    ) -> Result<(Self, f64), TrackError> {
        let ph_t = self.p * h.transpose();
        let s = symmetrise(&(h * ph_t + r));
        let chol = s.cholesky().ok_or_else(|| TrackError::Numerical {
            operation: "Kalman update",
            detail: format!("innovation covariance not positive definite: {s:?}"),
        })?;
        let y = z - h * self.x;
        // K = P H^T S^-1  <=>  S K^T = H P
        let k = chol.solve(&ph_t.transpose()).transpose();
        let x = self.x + k * y;
        let i_kh = StateMat::identity() - k * h;
        let p =
            symmetrise(&(mul4(&mul4(&i_kh, &self.p), &i_kh.transpose()) + k * r * k.transpose()));
        let nis = y.dot(&chol.solve(&y));
        Ok((Self { x, p }, nis))
    }

    /// Position update (camera, or a radar that reports no velocity): `(I - K H) P` on the
    /// covariance's 2x2 blocks with `I - K1` taken as `R S^-1` (see `update_position_sym`:
    /// as accurate as Joseph's form, half its work), exactly symmetric; the upper
    /// triangles of `P` and `R` are read.
    ///
    /// # Errors
    /// As [`Gaussian::update`].
    #[inline(always)]
    pub fn update_position(
        &self,
        z: &Vector2<f64>,
        r: &Matrix2<f64>,
    ) -> Result<(Self, f64), TrackError> {
        let x = [self.x[0], self.x[1], self.x[2], self.x[3]];
        let (x, p, nis) = update_position_sym(
            &x,
            &Sym4::upper(&self.p),
            [z[0], z[1]],
            [r[(0, 0)], r[(0, 1)], r[(1, 1)]],
        )?;
        Ok((
            Self {
                x: StateVec::from(x),
                p: p.matrix(),
            },
            nis,
        ))
    }

    /// The position update in its generic matrix form (the reference for
    /// [`Self::update_position`]'s written-out arithmetic).
    #[cfg(test)]
    fn update_position_matrix_form(
        &self,
        z: &Vector2<f64>,
        r: &Matrix2<f64>,
    ) -> Result<(Self, f64), TrackError> {
        let s = symmetrise(&(self.p.fixed_view::<2, 2>(0, 0) + r));
        let s_inv = spd2_inverse(&s).ok_or_else(|| TrackError::Numerical {
            operation: "Kalman update",
            detail: format!("innovation covariance not positive definite: {s:?}"),
        })?;
        let y = z - self.x.fixed_rows::<2>(0);
        let k = self.p.fixed_columns::<2>(0) * s_inv;
        let x = self.x + k * y;
        let mut i_kh = StateMat::identity();
        for r in 0..4 {
            for c in 0..2 {
                i_kh[(r, c)] -= k[(r, c)];
            }
        }
        let p = symmetrise(&(joseph_position(&i_kh, &self.p) + k * r * k.transpose()));
        let nis = (y.transpose() * s_inv * y)[(0, 0)];
        Ok((Self { x, p }, nis))
    }

    /// Position and velocity update (radar).
    ///
    /// # Errors
    /// As [`Gaussian::update`].
    pub fn update_full(&self, z: &StateVec, r: &StateMat) -> Result<(Self, f64), TrackError> {
        // the general update with H = I, written without the identity products
        // S = P + R is at least R (floored upstream), so well conditioned: its block inverse
        // (see `spd4_inverse`) is accurate and has a short dependency chain
        let s = symmetrise(&(self.p + r));
        let s_inv = spd4_inverse(&s).ok_or_else(|| TrackError::Numerical {
            operation: "Kalman update",
            detail: format!("innovation covariance not positive definite: {s:?}"),
        })?;
        let y = z - self.x;
        let k = mul4(&self.p, &s_inv);
        let x = self.x + k * y;
        let i_k = StateMat::identity() - k;
        let p = symmetrise(
            &(mul4(&mul4(&i_k, &self.p), &i_k.transpose()) + mul4(&mul4(&k, r), &k.transpose())),
        );
        let nis = y.dot(&(s_inv * y));
        Ok((Self { x, p }, nis))
    }
}

/// `H` for a position measurement.
#[must_use]
pub fn position_h() -> SMatrix<f64, 2, 4> {
    SMatrix::<f64, 2, 4>::new(1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn predict_matches_the_matrix_form_and_composes() {
        let m = CvModel {
            accel_psd_m2ps3: 3.0,
        };
        let g = Gaussian {
            x: StateVec::new(1.0, 2.0, 3.0, -4.0),
            p: StateMat::from_diagonal(&StateVec::new(1.0, 2.0, 0.5, 0.25)),
        };
        let (a, f) = g.predict(&m, 0.3);
        let p = f * g.p * f.transpose() + m.process_noise(0.3);
        assert!((a.p - p).abs().max() < 1e-12);
        assert!((a.x - f * g.x).abs().max() < 1e-12);
        let (b1, _) = g.predict(&m, 0.1);
        let (b2, _) = b1.predict(&m, 0.2);
        assert!((b2.p - a.p).abs().max() < 1e-12, "{:?} vs {:?}", b2.p, a.p);
    }

    #[test]
    fn position_update_matches_the_general_form() {
        let g = Gaussian {
            x: StateVec::new(1.0, 2.0, 3.0, 4.0),
            p: StateMat::new(
                2.0, 0.1, 0.3, 0.0, 0.1, 1.0, 0.0, 0.2, 0.3, 0.0, 4.0, 0.1, 0.0, 0.2, 0.1, 3.0,
            ),
        };
        let r = Matrix2::new(0.5, 0.1, 0.1, 0.2);
        let z = Vector2::new(1.5, 1.0);
        let (a, na) = g.update_position(&z, &r).unwrap();
        let (b, nb) = g.update(&position_h(), &z, &r).unwrap();
        assert!((a.x - b.x).abs().max() < 1e-12);
        assert!((a.p - b.p).abs().max() < 1e-12);
        assert!((na - nb).abs() < 1e-12);
    }

    /// The block inverse in its matrix form, as it was written before the arrays.
    fn spd4_inverse_matrix_form(m: &StateMat) -> Option<StateMat> {
        let a = m.fixed_view::<2, 2>(0, 0).into_owned();
        let b = m.fixed_view::<2, 2>(0, 2).into_owned();
        let d = m.fixed_view::<2, 2>(2, 2).into_owned();
        let a_inv = spd2_inverse(&symmetrise(&a))?;
        let x = a_inv * b;
        let s = symmetrise(&(d - b.transpose() * x));
        let s_inv = spd2_inverse(&s)?;
        let xs = x * s_inv;
        let top_left = symmetrise(&(a_inv + xs * x.transpose()));
        let mut out = StateMat::zeros();
        out.fixed_view_mut::<2, 2>(0, 0).copy_from(&top_left);
        out.fixed_view_mut::<2, 2>(0, 2).copy_from(&(-xs));
        out.fixed_view_mut::<2, 2>(2, 0)
            .copy_from(&(-xs.transpose()));
        out.fixed_view_mut::<2, 2>(2, 2).copy_from(&s_inv);
        Some(out)
    }

    /// Random symmetric positive-definite matrices (`A A^T + diag`, scales over decades).
    fn random_spd(seed: &mut u64) -> StateMat {
        let mut next = || {
            *seed = seed
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            let u = (*seed >> 11) as f64 / (1_u64 << 53) as f64;
            u * 2.0 - 1.0
        };
        let a = StateMat::from_fn(|_, _| next());
        let scale = StateVec::from_fn(|_, _| 10f64.powf(2.0 * next()));
        let s = StateMat::from_diagonal(&scale);
        symmetrise(&(s * a * a.transpose() * s + StateMat::from_diagonal(&scale) * 0.01))
    }

    #[test]
    fn written_out_arithmetic_matches_the_matrix_form() {
        let mut seed = 7;
        for _ in 0..2000 {
            let p = random_spd(&mut seed);
            let q = random_spd(&mut seed);
            let g = Gaussian {
                x: StateVec::new(p[(0, 1)], q[(2, 3)], p[(3, 3)], -q[(0, 0)]),
                p,
            };
            let r = Matrix2::new(q[(0, 0)], q[(0, 1)], q[(1, 0)], q[(1, 1)]);
            let z = Vector2::new(q[(2, 2)], -p[(1, 2)]);
            // the block forms against the matrix forms: equal to rounding (relative to the
            // matrices' scale), and exactly symmetric
            let (a, na) = g.update_position(&z, &r).unwrap();
            let (b, nb) = g.update_position_matrix_form(&z, &r).unwrap();
            let scale = p.abs().max().max(q.abs().max());
            assert!((a.x - b.x).abs().max() <= 1e-9 * (b.x.abs().max() + scale));
            assert!(
                (a.p - b.p).abs().max() <= 1e-9 * scale,
                "{} vs {}",
                a.p,
                b.p
            );
            assert!((na - nb).abs() <= 1e-9 * nb.abs().max(1.0));
            assert_eq!(a.p, a.p.transpose());
            let (pa, _) = g.predict(&CvModel::default(), 0.07);
            let f = CvModel::default().transition(0.07);
            let pb = f * p * f.transpose() + CvModel::default().process_noise(0.07);
            assert!((pa.p - pb).abs().max() <= 1e-12 * scale);
            assert_eq!(pa.p, pa.p.transpose());
            let (i, j) = (
                spd4_inverse(&p).unwrap(),
                spd4_inverse_matrix_form(&p).unwrap(),
            );
            assert_eq!(i.map(f64::to_bits), j.map(f64::to_bits));
            assert_eq!(
                mul4_vec(&p, &g.x).map(f64::to_bits),
                (p * g.x).map(f64::to_bits)
            );
            assert_eq!(mul4(&p, &q).map(f64::to_bits), (p * q).map(f64::to_bits));
        }
        assert!(spd4_inverse(&(-random_spd(&mut seed))).is_none());
    }

    #[test]
    fn cholesky_solves() {
        let a = StateMat::new(
            4.0, 1.0, 0.5, 0.0, 1.0, 3.0, 0.2, 0.1, 0.5, 0.2, 2.0, 0.3, 0.0, 0.1, 0.3, 1.0,
        );
        let c = Chol4::new(&a).unwrap();
        let b = StateMat::new(
            1.0, 2.0, 3.0, 4.0, 0.0, 1.0, 0.0, 1.0, 5.0, 0.0, 1.0, 0.0, 2.0, 2.0, 2.0, 2.0,
        );
        assert!((a * c.solve_mat(&b) - b).abs().max() < 1e-12);
        let x = c.solve_vec(&StateVec::new(1.0, 2.0, 3.0, 4.0));
        assert!((a * x - StateVec::new(1.0, 2.0, 3.0, 4.0)).abs().max() < 1e-12);
        let m = CvModel::default();
        let f = m.transition(0.3);
        assert!((transition_times(&f, &b) - f * b).abs().max() < 1e-12);
        let mut g = f;
        g[(2, 0)] = 0.5;
        assert_eq!(transition_times(&g, &b), g * b);
        assert!(Chol4::new(&(-a)).is_none());
        let inv = spd4_inverse(&a).unwrap();
        assert!((a * inv - StateMat::identity()).abs().max() < 1e-12);
        assert_eq!(inv, inv.transpose());
        assert!(spd4_inverse(&(-a)).is_none());
        assert!(Chol4::new(&StateMat::from_element(f64::NAN)).is_none());
    }

    #[test]
    fn full_update_matches_the_general_form() {
        let g = Gaussian {
            x: StateVec::new(1.0, 2.0, 3.0, 4.0),
            p: StateMat::new(
                2.0, 0.1, 0.3, 0.0, 0.1, 1.0, 0.0, 0.2, 0.3, 0.0, 4.0, 0.1, 0.0, 0.2, 0.1, 3.0,
            ),
        };
        let r = StateMat::from_diagonal(&StateVec::new(0.5, 0.6, 0.1, 0.2));
        let z = StateVec::new(1.5, 1.0, 2.0, 5.0);
        let (a, na) = g.update_full(&z, &r).unwrap();
        let (b, nb) = g.update(&StateMat::identity(), &z, &r).unwrap();
        assert!((a.x - b.x).abs().max() < 1e-12);
        assert!((a.p - b.p).abs().max() < 1e-12);
        assert!((na - nb).abs() < 1e-12);
    }

    #[test]
    fn position_update_pulls_towards_the_measurement() {
        let g = Gaussian {
            x: StateVec::zeros(),
            p: StateMat::identity(),
        };
        let (u, nis) = g
            .update_position(&Vector2::new(1.0, 0.0), &Matrix2::identity())
            .unwrap();
        assert!((u.x[0] - 0.5).abs() < 1e-12);
        assert!((u.p[(0, 0)] - 0.5).abs() < 1e-12);
        assert!((nis - 0.5).abs() < 1e-12);
        assert!(
            (g.position_nis(&Vector2::new(1.0, 0.0), &Matrix2::identity())
                .unwrap()
                - 0.5)
                .abs()
                < 1e-12
        );
    }
}
