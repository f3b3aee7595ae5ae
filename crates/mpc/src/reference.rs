//! Measured translational state and the reference preview supplied by the caller.

use nalgebra::{RealField, Vector3};

/// Measured translational state `x_m` of eq. (8), inertial frame, z up.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TranslationalState<T> {
    /// Position `p = [X Y Z]`, m.
    pub position: Vector3<T>,
    /// Velocity `v = [Ẋ Ẏ Ż]`, m/s.
    pub velocity: Vector3<T>,
}

impl<T: RealField + Copy> TranslationalState<T> {
    /// A state from its position (m) and velocity (m/s).
    pub fn new(position: Vector3<T>, velocity: Vector3<T>) -> Self {
        Self { position, velocity }
    }

    /// True when every component is finite.
    pub fn is_finite(&self) -> bool {
        self.position
            .iter()
            .chain(self.velocity.iter())
            .all(|x| x.is_finite())
    }
}

/// Position and velocity references over the horizon: entry `i` is the reference at sample
/// `k + 1 + i`, `i = 0 … N−1`, i.e. `p^r_{k+1} … p^r_{k+N}` of eq. (10).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReferencePreview<T, const HORIZON: usize> {
    /// Reference positions `p^r_{k+1} … p^r_{k+N}`, m.
    pub position: [Vector3<T>; HORIZON],
    /// Reference velocities `v^r_{k+1} … v^r_{k+N}`, m/s.
    pub velocity: [Vector3<T>; HORIZON],
}

impl<T: RealField + Copy, const HORIZON: usize> ReferencePreview<T, HORIZON> {
    /// Holding a fixed position with zero velocity over the whole horizon (hover).
    pub fn hold(position: Vector3<T>) -> Self {
        Self {
            position: [position; HORIZON],
            velocity: [Vector3::zeros(); HORIZON],
        }
    }

    /// A preview sampled from a trajectory: `sample(i)` returns the (position, velocity)
    /// reference at sample `k + 1 + i`.
    pub fn from_fn(mut sample: impl FnMut(usize) -> (Vector3<T>, Vector3<T>)) -> Self {
        let mut preview = Self::hold(Vector3::zeros());
        for (i, (p, v)) in preview
            .position
            .iter_mut()
            .zip(preview.velocity.iter_mut())
            .enumerate()
        {
            let (position, velocity) = sample(i);
            *p = position;
            *v = velocity;
        }
        preview
    }

    /// True when every component is finite.
    pub fn is_finite(&self) -> bool {
        self.position
            .iter()
            .chain(self.velocity.iter())
            .all(|x| x.iter().all(|c| c.is_finite()))
    }
}
