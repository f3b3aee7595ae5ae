//! Shared test support: seeded random problem generators. The clarabel reference and the
//! independent KKT check are `kestrel_oracle`'s.
#![allow(dead_code, clippy::expect_used, clippy::unwrap_used, clippy::panic)]

use kestrel_qp::Bounds;
use nalgebra::{SMatrix, SVector};

/// Objective `½ xᵀHx + fᵀx` of a dense point (f64).
pub(crate) fn objective<const N: usize>(
    h: &SMatrix<f64, N, N>,
    f: &SVector<f64, N>,
    x: &[f64],
) -> f64 {
    let x = SVector::<f64, N>::from_iterator(x.iter().copied());
    0.5 * x.dot(&(h * x)) + f.dot(&x)
}

/// A small deterministic generator (SplitMix64), so every case is reproducible from a seed.
#[derive(Debug, Clone)]
pub(crate) struct Rng(u64);

impl Rng {
    pub(crate) fn new(seed: u64) -> Self {
        Self(seed ^ 0x9E37_79B9_7F4A_7C15)
    }
    pub(crate) fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in `[0, 1)`.
    pub(crate) fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
    /// Uniform in `[lo, hi)`.
    pub(crate) fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.unit()
    }
    /// Uniform index in `0..n`.
    pub(crate) fn index(&mut self, n: usize) -> usize {
        (self.next_u64() % n as u64) as usize
    }
}

/// What kind of random problem to draw.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Class {
    /// Random dense rows, bounds around a feasible point, tight enough that many bind.
    Dense,
    /// Degenerate: repeated rows, rows parallel to bounds, equalities `l = u`, rows that are
    /// redundant with the box.
    Degenerate,
    /// MPC-like: banded H and difference rows `x_i − x_{i−1}` (first row absolute), tight.
    RateLimited,
    /// Infeasible: a row that cannot be met inside the box (or crossed bounds).
    Infeasible,
    /// The MPC's per-axis structure: three diagonal blocks of `H` (each rate-limited-like)
    /// and difference rows that stay inside their block; tight bounds.
    Blocks,
}

/// A random strictly convex QP.
#[derive(Debug, Clone)]
pub(crate) struct RandomQp<const N: usize, const M: usize> {
    pub(crate) h: SMatrix<f64, N, N>,
    pub(crate) a: SMatrix<f64, M, N>,
    pub(crate) f: SVector<f64, N>,
    pub(crate) bounds: Bounds<f64, N, M>,
}

/// Draws a random QP of the given class from `seed`.
pub(crate) fn random_qp<const N: usize, const M: usize>(seed: u64, class: Class) -> RandomQp<N, M> {
    let mut rng = Rng::new(seed);
    let mut h = SMatrix::<f64, N, N>::zeros();
    let mut a = SMatrix::<f64, M, N>::zeros();
    if class == Class::Blocks {
        let b = (N / 3).max(1);
        let block_of = |i: usize| (i / b).min(2);
        let ridge = rng.range(0.01, 0.5);
        let weight = rng.range(0.5, 2.0);
        for k in 0..N {
            let mut g = SVector::<f64, N>::zeros();
            for i in 0..=k {
                if block_of(i) == block_of(k) {
                    g[i] = ((k - i) as f64 + 1.0) * 0.02 * weight;
                }
            }
            h += g * g.transpose();
        }
        for i in 0..N {
            h[(i, i)] += ridge;
        }
        for j in 0..M {
            let i = j % N;
            a[(j, i)] = 1.0;
            if i > 0 && block_of(i - 1) == block_of(i) {
                a[(j, i - 1)] = -1.0;
            }
        }
    } else if class == Class::RateLimited {
        // Condensed-MPC-like Hessian: a sum of positive semidefinite "prediction" terms
        // (lower-triangular Toeplitz rows) plus a ridge.
        let ridge = rng.range(0.01, 0.5);
        for k in 0..N {
            let mut g = SVector::<f64, N>::zeros();
            for i in 0..=k {
                g[i] = ((k - i) as f64 + 1.0) * 0.02;
            }
            h += g * g.transpose();
        }
        for i in 0..N {
            h[(i, i)] += ridge;
        }
        for j in 0..M {
            let i = j % N;
            a[(j, i)] = 1.0;
            if i > 0 {
                a[(j, i - 1)] = -1.0;
            }
        }
    } else {
        let mut g = SMatrix::<f64, N, N>::zeros();
        for v in g.iter_mut() {
            *v = rng.range(-1.0, 1.0);
        }
        h = g.transpose() * g / (N as f64);
        let ridge = rng.range(0.05, 1.0);
        for i in 0..N {
            h[(i, i)] += ridge;
        }
        for v in a.iter_mut() {
            *v = rng.range(-1.0, 1.0);
        }
    }
    // Force exact symmetry.
    h = (h + h.transpose()) * 0.5;

    let mut f = SVector::<f64, N>::zeros();
    let f_scale = rng.range(1.0, 20.0);
    for v in f.iter_mut() {
        *v = f_scale * rng.range(-1.0, 1.0);
    }
    let mut lower = SVector::<f64, N>::zeros();
    let mut upper = SVector::<f64, N>::zeros();
    let mut x0 = SVector::<f64, N>::zeros();
    for i in 0..N {
        let c = rng.range(-0.5, 0.5);
        let w = rng.range(0.2, 2.0);
        lower[i] = c - w;
        upper[i] = c + w;
        x0[i] = rng.range(lower[i], upper[i]);
    }
    if class == Class::Degenerate {
        for _ in 0..(N / 4).max(1) {
            let i = rng.index(N);
            lower[i] = x0[i];
            upper[i] = x0[i];
        }
        if M > 0 {
            for j in 0..M {
                match rng.index(4) {
                    0 if j > 0 => {
                        let k = rng.index(j);
                        let row = a.row(k).into_owned();
                        a.set_row(j, &row);
                    }
                    1 => {
                        let mut row = a.row(j).into_owned() * 0.0;
                        let i = rng.index(N);
                        row[i] = rng.range(0.5, 2.0);
                        a.set_row(j, &row);
                    }
                    _ => {}
                }
            }
        }
    }
    let ax0 = a * x0;
    let mut row_lower = SVector::<f64, M>::zeros();
    let mut row_upper = SVector::<f64, M>::zeros();
    for j in 0..M {
        let (w_lo, w_hi) = match class {
            Class::RateLimited | Class::Blocks => (rng.range(0.05, 0.3), rng.range(0.05, 0.3)),
            _ => (rng.range(0.0, 0.5), rng.range(0.0, 0.5)),
        };
        row_lower[j] = ax0[j] - w_lo;
        row_upper[j] = ax0[j] + w_hi;
        if class == Class::Degenerate && rng.index(5) == 0 {
            row_lower[j] = ax0[j];
            row_upper[j] = ax0[j];
        }
        if class == Class::Degenerate && rng.index(5) == 0 {
            // Redundant with the box: never binds alone but may bind weakly.
            let row = a.row(j);
            let reach: f64 = (0..N)
                .map(|i| row[i].abs() * lower[i].abs().max(upper[i].abs()))
                .sum();
            row_upper[j] = reach;
            row_lower[j] = -reach;
        }
    }
    if class == Class::Infeasible {
        if M > 0 && rng.index(3) > 0 {
            // Row j demands more than the box allows.
            let j = rng.index(M);
            let row = a.row(j);
            let reach: f64 = (0..N)
                .map(|i| row[i].max(0.0) * upper[i] + row[i].min(0.0) * lower[i])
                .sum();
            row_lower[j] = reach + rng.range(0.05, 1.0);
            row_upper[j] = row_lower[j] + 1.0;
        } else {
            let i = rng.index(N);
            upper[i] = lower[i] - rng.range(0.01, 1.0);
        }
    }
    RandomQp {
        h,
        a,
        f,
        bounds: Bounds::new(lower, upper, row_lower, row_upper),
    }
}

/// Runs `body` on a thread with a large stack: the solvers are fixed-size values that
/// unoptimized builds copy on the stack.
pub(crate) fn with_large_stack(body: impl FnOnce() + Send + 'static) {
    std::thread::Builder::new()
        .stack_size(64 << 20)
        .spawn(body)
        .unwrap()
        .join()
        .unwrap_or_else(|panic| std::panic::resume_unwind(panic));
}
