//! The Bezier position reference of Section IV.
//!
//! Each axis is a Bezier polynomial in Bernstein form over the normalised time
//! `u = (t − t_s) / t_f ∈ [0, 1]`:
//!
//! ```text
//! p(u)   = Σ_{i=0}^{n}   B_i^n(u)     P_i,          B_i^n(u) = C(n, i) uⁱ (1 − u)^{n−i}
//! ṗ(t)   = n / t_f        Σ_{i=0}^{n−1} B_i^{n−1}(u) (P_{i+1} − P_i)
//! p̈(t)   = n (n−1) / t_f² Σ_{i=0}^{n−2} B_i^{n−2}(u) (P_{i+2} − 2 P_{i+1} + P_i)
//! ```
//!
//! evaluated with de Casteljau's algorithm (stable, no binomials). Before `t_s` the
//! reference holds `P_0`, after `t_s + t_f` it holds `P_n`, both with zero velocity and
//! acceleration.

use serde::{Deserialize, Serialize};

/// Most control points a curve may have (degree 15).
pub const MAX_CONTROL_POINTS: usize = 16;

/// Position reference and its derivatives at one time.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct ReferenceSample {
    /// Position p^r, m.
    pub position: [f64; 3],
    /// Velocity v^r, m/s.
    pub velocity: [f64; 3],
    /// Acceleration, m/s².
    pub acceleration: [f64; 3],
}

/// A Bezier curve in 3-D with a start time and a length, held constant outside.
#[derive(Debug, Clone, PartialEq)]
pub struct BezierTrajectory {
    /// Control points per axis, `count` of them used.
    points: [[f64; MAX_CONTROL_POINTS]; 3],
    /// The same polynomials in the power basis about u = 0, `Σ_j power[axis][j] u^j`,
    /// and about u = 1, `Σ_j power_end[axis][j] (1 − u)^j`, for
    /// [`BezierTrajectory::position`] (each used on its half, where it is accurate).
    power: [[f64; MAX_CONTROL_POINTS]; 3],
    power_end: [[f64; MAX_CONTROL_POINTS]; 3],
    count: usize,
    start_time: f64,
    duration: f64,
}

/// Binomial coefficient C(n, k) for n < [`MAX_CONTROL_POINTS`] (exact in f64).
fn binomial(n: usize, k: usize) -> f64 {
    (0..k).fold(1.0, |c, i| c * (n - i) as f64 / (i + 1) as f64)
}

impl BezierTrajectory {
    /// The twelve control points (11th order per axis) of the paper scenario, [x, y, z] in m.
    ///
    /// The paper gives only the ends and the peak altitude, so these are our choice:
    /// - the curve starts at the hover point `p_0 = [0 0 0]` (the vehicle starts at rest,
    ///   level, there; z is height above that point, the plant has no ground) and ends at
    ///   `p_f = [3 4 0]`, eq. (32);
    /// - the first three and the last three points coincide, so velocity and acceleration
    ///   are zero at both ends and the joins with the holds are twice differentiable;
    /// - the six inner z points are 1.605 m, which by symmetry puts the peak at mid-time
    ///   (t = 45 s) at 1.605 · 1914 / 2048 = 1.49995 m ("approximately 1.5 m");
    /// - x swings out to about 3.7 m and back, y rises with a dwell, so the path is truly
    ///   three-dimensional; the largest speed is about 0.24 m/s.
    pub const PAPER_CONTROL_POINTS: [[f64; 3]; 12] = [
        [0.0, 0.0, 0.0],
        [0.0, 0.0, 0.0],
        [0.0, 0.0, 0.0],
        [-1.0, 1.5, 1.605],
        [0.0, 3.0, 1.605],
        [2.0, 3.0, 1.605],
        [4.0, 0.5, 1.605],
        [5.0, 1.0, 1.605],
        [4.0, 3.0, 1.605],
        [3.0, 4.0, 0.0],
        [3.0, 4.0, 0.0],
        [3.0, 4.0, 0.0],
    ];

    /// A curve through `control_points` (2 to [`MAX_CONTROL_POINTS`]), starting at
    /// `start_time` s and lasting `duration` s.
    pub fn new(
        control_points: &[[f64; 3]],
        start_time: f64,
        duration: f64,
    ) -> Result<Self, &'static str> {
        if control_points.len() < 2 || control_points.len() > MAX_CONTROL_POINTS {
            return Err("needs between 2 and 16 control points");
        }
        if !(start_time.is_finite() && duration.is_finite() && duration > 0.0) {
            return Err("start time must be finite and duration finite and positive");
        }
        let mut points = [[0.0; MAX_CONTROL_POINTS]; 3];
        for (i, p) in control_points.iter().enumerate() {
            if !p.iter().all(|c| c.is_finite()) {
                return Err("control points must be finite");
            }
            for axis in 0..3 {
                points[axis][i] = p[axis];
            }
        }
        // a_j = C(n, j) Σ_{i ≤ j} (−1)^(j−i) C(j, i) P_i.
        let n = control_points.len() - 1;
        let mut power = [[0.0; MAX_CONTROL_POINTS]; 3];
        let mut power_end = [[0.0; MAX_CONTROL_POINTS]; 3];
        for axis in 0..3 {
            for j in 0..=n {
                let (mut sum, mut sum_end) = (0.0, 0.0);
                for i in 0..=j {
                    let sign = if (j - i) % 2 == 0 { 1.0 } else { -1.0 };
                    sum += sign * binomial(j, i) * points[axis][i];
                    sum_end += sign * binomial(j, i) * points[axis][n - i];
                }
                power[axis][j] = binomial(n, j) * sum;
                power_end[axis][j] = binomial(n, j) * sum_end;
            }
        }
        Ok(Self {
            points,
            power,
            power_end,
            count: control_points.len(),
            start_time,
            duration,
        })
    }

    /// Polynomial degree n (control points − 1).
    pub fn degree(&self) -> usize {
        self.count - 1
    }

    /// Start time t_s, s.
    pub fn start_time(&self) -> f64 {
        self.start_time
    }

    /// End time t_s + t_f, s.
    pub fn end_time(&self) -> f64 {
        self.start_time + self.duration
    }

    /// Position, velocity and acceleration at time `t`, s.
    pub fn sample(&self, t: f64) -> ReferenceSample {
        let n = self.degree();
        let (u, inside) = if t <= self.start_time {
            (0.0, false)
        } else if t >= self.end_time() {
            (1.0, false)
        } else {
            ((t - self.start_time) / self.duration, true)
        };
        let mut out = ReferenceSample::default();
        for axis in 0..3 {
            let p = &self.points[axis][..self.count];
            out.position[axis] = de_casteljau(p, u);
            if inside {
                let mut d1 = [0.0; MAX_CONTROL_POINTS];
                for i in 0..n {
                    d1[i] = p[i + 1] - p[i];
                }
                out.velocity[axis] = n as f64 / self.duration * de_casteljau(&d1[..n], u);
                if n >= 2 {
                    let mut d2 = [0.0; MAX_CONTROL_POINTS];
                    for i in 0..n - 1 {
                        d2[i] = d1[i + 1] - d1[i];
                    }
                    out.acceleration[axis] = (n * (n - 1)) as f64 / (self.duration * self.duration)
                        * de_casteljau(&d2[..n - 1], u);
                }
            }
        }
        out
    }

    /// Samples at `t0 + k·dt` for `k = 1..=out.len()`: the preview the MPC needs for the
    /// predicted steps `k+1 … k+N` of eq. (10).
    pub fn preview_into(&self, t0: f64, dt: f64, out: &mut [ReferenceSample]) {
        for (k, slot) in out.iter_mut().enumerate() {
            *slot = self.sample(t0 + (k + 1) as f64 * dt);
        }
    }

    /// The position at time `t` alone, s: `sample(t).position` to rounding (a Horner
    /// evaluation in the power basis, several times cheaper; the holds before and after
    /// the curve are exact).
    pub fn position(&self, t: f64) -> [f64; 3] {
        let n = self.count - 1;
        if t <= self.start_time {
            return std::array::from_fn(|axis| self.points[axis][0]);
        }
        if t >= self.end_time() {
            return std::array::from_fn(|axis| self.points[axis][n]);
        }
        let u = (t - self.start_time) / self.duration;
        let (coefficients, x) = if u <= 0.5 {
            (&self.power, u)
        } else {
            (&self.power_end, 1.0 - u)
        };
        std::array::from_fn(|axis| {
            let a = &coefficients[axis];
            (0..n).rev().fold(a[n], |acc, j| acc * x + a[j])
        })
    }
}

/// Value at `u` of the Bezier polynomial with coefficients `coeffs` (at most
/// [`MAX_CONTROL_POINTS`]); 0 for an empty slice.
fn de_casteljau(coeffs: &[f64], u: f64) -> f64 {
    let n = coeffs.len().min(MAX_CONTROL_POINTS);
    let mut b = [0.0; MAX_CONTROL_POINTS];
    b[..n].copy_from_slice(&coeffs[..n]);
    for level in 1..n {
        for i in 0..n - level {
            b[i] = (1.0 - u) * b[i] + u * b[i + 1];
        }
    }
    if n == 0 { 0.0 } else { b[0] }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn position_alone_agrees_with_the_full_sample() {
        let curve = paper();
        for k in 0..=8000 {
            let t = 0.01 * f64::from(k);
            let (fast, full) = (curve.position(t), curve.sample(t).position);
            for axis in 0..3 {
                assert!(
                    (fast[axis] - full[axis]).abs() < 1e-12,
                    "t = {t}: {fast:?} {full:?}"
                );
            }
        }
        // Exact on the holds.
        assert_eq!(curve.position(5.0), curve.sample(5.0).position);
        assert_eq!(curve.position(75.0), curve.sample(75.0).position);
    }

    fn paper() -> BezierTrajectory {
        BezierTrajectory::new(&BezierTrajectory::PAPER_CONTROL_POINTS, 20.0, 50.0).unwrap()
    }

    fn binomial(n: usize, k: usize) -> f64 {
        (0..k).fold(1.0, |acc, i| acc * (n - i) as f64 / (i + 1) as f64)
    }

    #[test]
    fn endpoints_and_holds() {
        let b = paper();
        assert_eq!(b.degree(), 11);
        for t in [0.0, 10.0, 20.0] {
            let s = b.sample(t);
            assert_eq!(s.position, [0.0, 0.0, 0.0]);
            assert_eq!(s.velocity, [0.0; 3]);
            assert_eq!(s.acceleration, [0.0; 3]);
        }
        for t in [70.0, 72.5, 75.0] {
            let s = b.sample(t);
            for (a, e) in s.position.iter().zip([3.0, 4.0, 0.0]) {
                assert!((a - e).abs() < 1e-12, "{:?}", s.position);
            }
            assert_eq!(s.velocity, [0.0; 3]);
        }
        // Triple end points: velocity and acceleration vanish at the ends from inside too.
        for t in [20.0 + 1e-9, 70.0 - 1e-9] {
            let s = b.sample(t);
            assert!(
                s.velocity.iter().all(|v| v.abs() < 1e-9),
                "{:?}",
                s.velocity
            );
            assert!(
                s.acceleration.iter().all(|a| a.abs() < 1e-6),
                "{:?}",
                s.acceleration
            );
        }
    }

    #[test]
    fn matches_explicit_bernstein_sum() {
        let b = paper();
        let n = 11;
        for k in 0..=20 {
            let u = k as f64 / 20.0;
            let s = b.sample(20.0 + 50.0 * u);
            for axis in 0..3 {
                let expected: f64 = (0..=n)
                    .map(|i| {
                        binomial(n, i)
                            * u.powi(i as i32)
                            * (1.0 - u).powi((n - i) as i32)
                            * BezierTrajectory::PAPER_CONTROL_POINTS[i][axis]
                    })
                    .sum();
                assert!((s.position[axis] - expected).abs() < 1e-12);
            }
        }
    }

    #[test]
    fn derivatives_match_finite_differences() {
        let b = paper();
        let h = 1e-4;
        for k in 1..50 {
            let t = 20.0 + k as f64;
            let (m, s, p) = (b.sample(t - h), b.sample(t), b.sample(t + h));
            for axis in 0..3 {
                let fd_v = (p.position[axis] - m.position[axis]) / (2.0 * h);
                let fd_a = (p.velocity[axis] - m.velocity[axis]) / (2.0 * h);
                assert!(
                    (s.velocity[axis] - fd_v).abs() < 1e-8,
                    "v t={t} axis={axis}"
                );
                assert!(
                    (s.acceleration[axis] - fd_a).abs() < 1e-8,
                    "a t={t} axis={axis}"
                );
            }
        }
    }

    #[test]
    fn peak_altitude_near_one_and_a_half_metres() {
        let b = paper();
        let (mut peak, mut t_peak) = (f64::MIN, 0.0);
        for k in 0..=75_000 {
            let t = k as f64 * 1e-3;
            let z = b.sample(t).position[2];
            if z > peak {
                peak = z;
                t_peak = t;
            }
        }
        assert!((peak - 1.5).abs() < 1e-3, "peak {peak}");
        assert!((t_peak - 45.0).abs() < 0.01, "peak at {t_peak}");
        // Gentle trajectory: the MPC's acceleration limits are never approached.
        let fastest = (0..=5000)
            .map(|k| {
                let v = b.sample(20.0 + k as f64 * 0.01).velocity;
                (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
            })
            .fold(0.0, f64::max);
        assert!(fastest > 0.1 && fastest < 0.3, "{fastest}");
    }

    #[test]
    fn straight_line_has_constant_velocity() {
        let b = BezierTrajectory::new(&[[0.0, 0.0, 0.0], [2.0, -4.0, 1.0]], 1.0, 2.0).unwrap();
        let s = b.sample(1.5);
        assert_eq!(s.position, [0.5, -1.0, 0.25]);
        assert_eq!(s.velocity, [1.0, -2.0, 0.5]);
        assert_eq!(s.acceleration, [0.0; 3]);
    }

    #[test]
    fn preview_steps_forward() {
        let b = paper();
        let mut buf = [ReferenceSample::default(); 20];
        b.preview_into(30.0, 0.02, &mut buf);
        assert_eq!(buf[0], b.sample(30.02));
        assert_eq!(buf[19], b.sample(30.0 + 20.0 * 0.02));
    }

    #[test]
    fn rejects_bad_input() {
        assert!(BezierTrajectory::new(&[[0.0; 3]], 0.0, 1.0).is_err());
        assert!(BezierTrajectory::new(&[[0.0; 3]; 17], 0.0, 1.0).is_err());
        assert!(BezierTrajectory::new(&[[0.0; 3]; 3], 0.0, 0.0).is_err());
        assert!(BezierTrajectory::new(&[[0.0, f64::NAN, 0.0]; 3], 0.0, 1.0).is_err());
    }
}
