//! Rigid-body dynamics, eq. (4)–(5), and the fixed-step RK4 integrator.

use nalgebra::{RealField, Vector3};

use crate::{
    GeneralizedInput, Parameter, PlantError, State, StateDerivative, Vehicle, advanced,
    euler_rate_map, lit, thrust_direction,
};

/// External force and torque disturbances `d_p`, `d_τ` of eq. (4).
///
/// These act on the rigid body directly, unlike the generalized-input disturbances of
/// eq. (33), which the caller adds to the [`GeneralizedInput`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Disturbance<T> {
    /// Force `d_p` in the inertial frame, N.
    pub force: Vector3<T>,
    /// Torque `d_τ` in the body frame, N m.
    pub torque: Vector3<T>,
}

impl<T: RealField + Copy> Disturbance<T> {
    /// No disturbance.
    pub fn zero() -> Self {
        Self {
            force: Vector3::zeros(),
            torque: Vector3::zeros(),
        }
    }

    /// `true` when no component is NaN or infinite.
    pub fn is_finite(&self) -> bool {
        self.force
            .iter()
            .chain(self.torque.iter())
            .all(|x| x.is_finite())
    }
}

impl<T: RealField + Copy> Default for Disturbance<T> {
    fn default() -> Self {
        Self::zero()
    }
}

/// The QDrone2 rigid body of eq. (4) with a validated [`Vehicle`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Quadrotor<T> {
    vehicle: Vehicle<T>,
    inverse_inertia: Vector3<T>,
}

impl<T: RealField + Copy> Quadrotor<T> {
    /// A rigid body with the parameters of `vehicle`.
    ///
    /// # Errors
    /// [`PlantError::InvalidParameter`] if `vehicle` fails [`Vehicle::validate`].
    pub fn new(vehicle: Vehicle<T>) -> Result<Self, PlantError> {
        vehicle.validate()?;
        Ok(Self {
            vehicle,
            inverse_inertia: vehicle.inertia.map(|j| T::one() / j),
        })
    }

    /// The QDrone2 of Table I.
    pub fn qdrone2() -> Self {
        let vehicle = Vehicle::qdrone2();
        Self {
            vehicle,
            inverse_inertia: vehicle.inertia.map(|j| T::one() / j),
        }
    }

    /// The vehicle parameters.
    pub fn vehicle(&self) -> &Vehicle<T> {
        &self.vehicle
    }

    /// Body angular acceleration `ω̇ = J⁻¹(τ − ω × Jω + d_τ)`, last line of eq. (4).
    pub fn angular_acceleration(&self, body_rate: &Vector3<T>, torque: &Vector3<T>) -> Vector3<T> {
        let momentum = self.vehicle.inertia.component_mul(body_rate);
        (torque - body_rate.cross(&momentum)).component_mul(&self.inverse_inertia)
    }

    /// Right-hand side of eq. (4) with the hover-relative thrust of eq. (5).
    ///
    /// `input` is the generalized input `GF` actually reaching the plant (the controller
    /// output plus any eq. (33) disturbance); `disturbance` holds `d_p` and `d_τ`.
    /// The translational line is evaluated as `v̇ = (g + U_z/m) R(η) e₃ − g e₃ + d_p/m`,
    /// algebraically equal to eq. (4) with `U_T = m g + U_z`, so that hover (`U_z = 0`,
    /// level) gives exactly zero acceleration in floating point.
    ///
    /// # Errors
    /// [`PlantError::NonFiniteState`], [`PlantError::NonFiniteInput`] for NaN/∞ data,
    /// [`PlantError::EulerSingularity`] near `|θ| = 90°`.
    pub fn derivative(
        &self,
        state: &State<T>,
        input: &GeneralizedInput<T>,
        disturbance: &Disturbance<T>,
    ) -> Result<StateDerivative<T>, PlantError> {
        if !state.is_finite() {
            return Err(PlantError::NonFiniteState);
        }
        if !input.is_finite() || !disturbance.is_finite() {
            return Err(PlantError::NonFiniteInput);
        }
        let euler_map = euler_rate_map(&state.attitude)?;
        let v = &self.vehicle;
        let specific_thrust = v.gravity + input.thrust / v.mass;
        let gravity = Vector3::new(T::zero(), T::zero(), v.gravity);
        let acceleration = thrust_direction(&state.attitude) * specific_thrust - gravity
            + disturbance.force / v.mass;
        let derivative = StateDerivative {
            velocity: state.velocity,
            acceleration,
            attitude_rate: euler_map * state.body_rate,
            angular_acceleration: self
                .angular_acceleration(&state.body_rate, &(input.torque + disturbance.torque)),
        };
        Ok(derivative)
    }

    /// Advances `state` by one classical fourth-order Runge–Kutta step of length `dt`
    /// (s) with `input` held constant over the step (zero-order hold) and no `d_p`, `d_τ`.
    ///
    /// # Errors
    /// As [`Quadrotor::step_with`]; on error `state` is left unchanged.
    pub fn step(
        &self,
        state: &mut State<T>,
        input: &GeneralizedInput<T>,
        dt: T,
    ) -> Result<(), PlantError> {
        self.step_with(state, input, &Disturbance::zero(), dt)
    }

    /// RK4 step as [`Quadrotor::step`], with force/torque disturbances `d_p`, `d_τ`
    /// also held constant over the step.
    ///
    /// # Errors
    /// [`PlantError::InvalidParameter`] (`TimeStep`) unless `dt` is finite and > 0; the
    /// errors of [`Quadrotor::derivative`] at any stage; [`PlantError::NonFiniteState`]
    /// if the result overflows. On error `state` is left unchanged.
    pub fn step_with(
        &self,
        state: &mut State<T>,
        input: &GeneralizedInput<T>,
        disturbance: &Disturbance<T>,
        dt: T,
    ) -> Result<(), PlantError> {
        if !(dt.is_finite() && dt > T::zero()) {
            return Err(PlantError::InvalidParameter {
                which: Parameter::TimeStep,
            });
        }
        let half = dt * lit(0.5);
        let k1 = self.derivative(state, input, disturbance)?;
        let k2 = self.derivative(&advanced(state, &k1, half), input, disturbance)?;
        let k3 = self.derivative(&advanced(state, &k2, half), input, disturbance)?;
        let k4 = self.derivative(&advanced(state, &k3, dt), input, disturbance)?;
        let sixth = dt / lit(6.0);
        let third = dt / lit(3.0);
        let increment =
            StateDerivative::combine4([(&k1, sixth), (&k2, third), (&k3, third), (&k4, sixth)]);
        let next = advanced(state, &increment, T::one());
        if !next.is_finite() {
            return Err(PlantError::NonFiniteState);
        }
        *state = next;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Parameter, rotation};
    use nalgebra::{Matrix3, Vector3};
    use proptest::prelude::*;

    fn simulate<T: RealField + Copy>(
        plant: &Quadrotor<T>,
        mut state: State<T>,
        input: &GeneralizedInput<T>,
        dt: T,
        steps: usize,
    ) -> State<T> {
        for _ in 0..steps {
            plant.step(&mut state, input, dt).unwrap();
        }
        state
    }

    fn hover_is_exact<T: RealField + Copy>() {
        let plant = Quadrotor::<T>::qdrone2();
        for yaw in [0.0, 0.7, -2.5, 3.0] {
            let mut start = State::hover_at(Vector3::new(lit(1.25), lit(-3.5), lit(1.5)));
            start.attitude.z = lit(yaw);
            let end = simulate(&plant, start, &GeneralizedInput::zero(), lit(1.0e-3), 2000);
            assert_eq!(end, start, "yaw {yaw}");
            let rate = plant
                .derivative(&start, &GeneralizedInput::zero(), &Disturbance::zero())
                .unwrap();
            assert!(rate.acceleration.iter().all(|a| *a == T::zero()));
            assert!(rate.angular_acceleration.iter().all(|a| *a == T::zero()));
        }
    }

    #[test]
    fn hover_with_zero_thrust_stays_exactly_at_rest_f64() {
        hover_is_exact::<f64>();
    }

    #[test]
    fn hover_with_zero_thrust_stays_exactly_at_rest_f32() {
        hover_is_exact::<f32>();
    }

    /// Rotational kinetic energy ½ ωᵀJω and angular-momentum magnitude |Jω|.
    fn energy_and_momentum<T: RealField + Copy>(plant: &Quadrotor<T>, w: &Vector3<T>) -> (T, T) {
        let momentum = plant.vehicle().inertia.component_mul(w);
        (w.dot(&momentum) * lit(0.5), momentum.norm())
    }

    /// Torque-free tumbling for 0.5 s at 1 kHz. With |q|, |r| <= 2 rad/s, |θ̇| <= 2.83 rad/s
    /// (second row of eq. 3), so |θ| stays below 1.42 rad, clear of the singularity.
    fn torque_free_drift<T: RealField + Copy>(w0: [f64; 3]) -> (T, T) {
        let plant = Quadrotor::<T>::qdrone2();
        let mut start = State::hover_at(Vector3::zeros());
        start.body_rate = Vector3::new(lit(w0[0]), lit(w0[1]), lit(w0[2]));
        // U_z = -m g: no thrust at all, so no coupling into the rotation either way.
        let free = GeneralizedInput {
            thrust: -plant.vehicle().hover_thrust(),
            torque: Vector3::zeros(),
        };
        let end = simulate(&plant, start, &free, lit(1.0e-3), 500);
        let (e0, h0) = energy_and_momentum(&plant, &start.body_rate);
        let (e1, h1) = energy_and_momentum(&plant, &end.body_rate);
        ((e1 - e0).abs() / e0, (h1 - h0).abs() / h0)
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]

        #[test]
        fn torque_free_motion_conserves_energy_and_momentum_f64(
            w in prop::array::uniform3(-2.0f64..2.0)
                .prop_filter("not at rest", |w| w.iter().map(|x| x * x).sum::<f64>() > 1e-2)
        ) {
            let (de, dh) = torque_free_drift::<f64>(w);
            prop_assert!(de < 1e-12, "relative energy drift {de}");
            prop_assert!(dh < 1e-12, "relative momentum drift {dh}");
        }

        #[test]
        fn torque_free_motion_conserves_energy_and_momentum_f32(
            w in prop::array::uniform3(-2.0f64..2.0)
                .prop_filter("not at rest", |w| w.iter().map(|x| x * x).sum::<f64>() > 1e-2)
        ) {
            let (de, dh) = torque_free_drift::<f32>(w);
            prop_assert!(de < 1e-4, "relative energy drift {de}");
            prop_assert!(dh < 1e-4, "relative momentum drift {dh}");
        }
    }

    #[test]
    fn torque_free_tumbling_actually_exchanges_rates() {
        // Guards the conservation test: the rates do change while E and |Jω| do not.
        let plant = Quadrotor::<f64>::qdrone2();
        let mut state = State::hover_at(Vector3::zeros());
        state.body_rate = Vector3::new(1.5, -1.0, 1.8);
        let free = GeneralizedInput {
            thrust: -plant.vehicle().hover_thrust(),
            torque: Vector3::zeros(),
        };
        let end = simulate(&plant, state, &free, 1.0e-3, 500);
        assert!((end.body_rate - state.body_rate).norm() > 0.1);
    }

    /// A demanding trajectory: tilted, spinning, with thrust, torque and d_p/d_τ.
    fn convergence_run(steps: usize) -> State<f64> {
        let plant = Quadrotor::<f64>::qdrone2();
        let mut state = State {
            position: Vector3::new(0.3, -0.2, 1.0),
            velocity: Vector3::new(0.5, 0.1, -0.3),
            attitude: Vector3::new(0.2, -0.3, 0.5),
            body_rate: Vector3::new(1.2, -0.8, 0.6),
        };
        let input = GeneralizedInput::from_array([2.0, 0.02, -0.015, 0.01]);
        let disturbance = Disturbance {
            force: Vector3::new(0.3, -0.2, 0.1),
            torque: Vector3::new(0.0, 0.005, -0.004),
        };
        let dt = 1.0 / steps as f64;
        for _ in 0..steps {
            plant
                .step_with(&mut state, &input, &disturbance, dt)
                .unwrap();
        }
        state
    }

    fn distance(a: &State<f64>, b: &State<f64>) -> f64 {
        ((a.position - b.position).norm_squared()
            + (a.velocity - b.velocity).norm_squared()
            + (a.attitude - b.attitude).norm_squared()
            + (a.body_rate - b.body_rate).norm_squared())
        .sqrt()
    }

    #[test]
    fn rk4_converges_with_fourth_order() {
        let reference = convergence_run(3200);
        let errors: [f64; 3] = [25, 50, 100].map(|n| distance(&convergence_run(n), &reference));
        eprintln!("RK4 errors at 25/50/100 steps: {errors:?}");
        for pair in errors.windows(2) {
            let ratio = pair[0] / pair[1];
            assert!(
                (13.0..19.0).contains(&ratio),
                "error ratio {ratio} for errors {errors:?}"
            );
        }
    }

    fn constant_roll_torque<T: RealField + Copy>(tolerance: f64) {
        let plant = Quadrotor::<T>::qdrone2();
        let torque: T = lit(0.002);
        let input = GeneralizedInput::from_array([T::zero(), torque, T::zero(), T::zero()]);
        let dt: T = lit(1.0e-3);
        let mut state = State::hover_at(Vector3::zeros());
        for k in 1..=1000usize {
            plant.step(&mut state, &input, dt).unwrap();
            let t = dt * lit(k as f64);
            let expected = torque * t * t / (plant.vehicle().inertia.x * lit(2.0));
            let err: f64 = nalgebra::try_convert((state.attitude.x - expected).abs()).unwrap();
            assert!(err < tolerance, "t = {t}: roll error {err}");
            assert_eq!(state.attitude.y, T::zero());
            assert_eq!(state.attitude.z, T::zero());
        }
        // After 1 s: φ = 0.002 / (2 · 0.0177209) ≈ 0.0564 rad, a small angle.
        let phi: f64 = nalgebra::try_convert(state.attitude.x).unwrap();
        assert!((phi - 0.002 / (2.0 * 0.017_720_9)).abs() < tolerance);
    }

    #[test]
    fn constant_roll_torque_matches_closed_form_f64() {
        constant_roll_torque::<f64>(1e-12);
    }

    #[test]
    fn constant_roll_torque_matches_closed_form_f32() {
        constant_roll_torque::<f32>(1e-5);
    }

    #[test]
    fn tilt_and_thrust_accelerate_along_the_thrust_axis() {
        let plant = Quadrotor::<f64>::qdrone2();
        let mut state = State::hover_at(Vector3::zeros());
        state.attitude = Vector3::new(0.0, 0.1, 0.0); // nose down
        let input = GeneralizedInput::from_array([1.0, 0.0, 0.0, 0.0]);
        let rate = plant
            .derivative(&state, &input, &Disturbance::zero())
            .unwrap();
        let m = 1.504;
        let g = 9.81;
        let expected = rotation(&state.attitude) * Vector3::new(0.0, 0.0, (m * g + 1.0) / m)
            - Vector3::new(0.0, 0.0, g);
        assert!((rate.acceleration - expected).norm() < 1e-12);
        assert!(
            rate.acceleration.x > 0.0,
            "positive pitch tilts thrust to +x"
        );
    }

    #[test]
    fn gyroscopic_term_matches_euler_equations() {
        let plant = Quadrotor::<f64>::qdrone2();
        let w = Vector3::new(0.4, -1.1, 2.0);
        let tau = Vector3::new(0.01, 0.02, -0.03);
        let j = Matrix3::from_diagonal(&plant.vehicle().inertia);
        let expected = j.try_inverse().unwrap() * (tau - w.cross(&(j * w)));
        assert!((plant.angular_acceleration(&w, &tau) - expected).norm() < 1e-12);
    }

    #[test]
    fn constant_force_disturbance_gives_parabola() {
        let plant = Quadrotor::<f64>::qdrone2();
        let force = Vector3::new(0.6, -0.3, 0.15);
        let disturbance = Disturbance {
            force,
            torque: Vector3::zeros(),
        };
        let mut state = State::hover_at(Vector3::zeros());
        for _ in 0..500 {
            plant
                .step_with(&mut state, &GeneralizedInput::zero(), &disturbance, 2.0e-3)
                .unwrap();
        }
        let expected = force / 1.504 * 0.5; // F t² / (2 m) at t = 1 s
        assert!((state.position - expected).norm() < 1e-12);
        assert_eq!(state.attitude, Vector3::zeros());
    }

    #[test]
    fn torque_disturbance_adds_to_the_input_torque() {
        let plant = Quadrotor::<f64>::qdrone2();
        let state = State::hover_at(Vector3::zeros());
        let via_input = plant
            .derivative(
                &state,
                &GeneralizedInput::from_array([0.0, 0.1, 0.0, 0.0]),
                &Disturbance::zero(),
            )
            .unwrap();
        let via_disturbance = plant
            .derivative(
                &state,
                &GeneralizedInput::zero(),
                &Disturbance {
                    force: Vector3::zeros(),
                    torque: Vector3::new(0.1, 0.0, 0.0),
                },
            )
            .unwrap();
        assert_eq!(via_input, via_disturbance);
        assert!(via_input.angular_acceleration.x > 0.0);
    }

    #[test]
    fn rejects_non_finite_state_and_leaves_it_unchanged() {
        let plant = Quadrotor::<f64>::qdrone2();
        for field in 0..4 {
            let mut state = State::hover_at(Vector3::zeros());
            match field {
                0 => state.position.x = f64::NAN,
                1 => state.velocity.y = f64::INFINITY,
                2 => state.attitude.z = f64::NAN,
                _ => state.body_rate.x = f64::NEG_INFINITY,
            }
            let before = state;
            let err = plant
                .step(&mut state, &GeneralizedInput::zero(), 1e-3)
                .unwrap_err();
            assert_eq!(err, PlantError::NonFiniteState);
            // NaN != NaN, so compare the printed states.
            assert_eq!(format!("{state:?}"), format!("{before:?}"));
        }
    }

    #[test]
    fn rejects_non_finite_input() {
        let plant = Quadrotor::<f32>::qdrone2();
        let mut state = State::hover_at(Vector3::zeros());
        for input in [
            GeneralizedInput::from_array([f32::NAN, 0.0, 0.0, 0.0]),
            GeneralizedInput::from_array([0.0, 0.0, f32::INFINITY, 0.0]),
        ] {
            assert_eq!(
                plant.step(&mut state, &input, 1e-3),
                Err(PlantError::NonFiniteInput)
            );
        }
        assert_eq!(state, State::hover_at(Vector3::zeros()));
    }

    #[test]
    fn rejects_non_finite_disturbance() {
        let plant = Quadrotor::<f64>::qdrone2();
        let state = State::hover_at(Vector3::zeros());
        let disturbance = Disturbance {
            force: Vector3::new(0.0, f64::NAN, 0.0),
            torque: Vector3::zeros(),
        };
        assert_eq!(
            plant.derivative(&state, &GeneralizedInput::zero(), &disturbance),
            Err(PlantError::NonFiniteInput)
        );
    }

    #[test]
    fn rejects_singular_attitude() {
        let plant = Quadrotor::<f64>::qdrone2();
        let mut state = State::hover_at(Vector3::zeros());
        state.attitude.y = core::f64::consts::FRAC_PI_2;
        let before = state;
        assert_eq!(
            plant.step(&mut state, &GeneralizedInput::zero(), 1e-3),
            Err(PlantError::EulerSingularity)
        );
        assert_eq!(state, before);
    }

    #[test]
    fn reports_singularity_reached_during_a_step() {
        // Pitching up at 2 rad/s from 89.5°: a 10 ms step crosses 89.94°.
        let plant = Quadrotor::<f64>::qdrone2();
        let mut state = State::hover_at(Vector3::zeros());
        state.attitude.y = 89.5f64.to_radians();
        state.body_rate.y = 2.0;
        let before = state;
        assert_eq!(
            plant.step(&mut state, &GeneralizedInput::zero(), 1e-2),
            Err(PlantError::EulerSingularity)
        );
        assert_eq!(state, before);
    }

    #[test]
    fn rejects_bad_time_step() {
        let plant = Quadrotor::<f64>::qdrone2();
        let mut state = State::hover_at(Vector3::zeros());
        for dt in [0.0, -1e-3, f64::NAN, f64::INFINITY] {
            assert_eq!(
                plant.step(&mut state, &GeneralizedInput::zero(), dt),
                Err(PlantError::InvalidParameter {
                    which: Parameter::TimeStep
                })
            );
        }
    }

    #[test]
    fn reports_overflow_as_non_finite_state() {
        let plant = Quadrotor::<f32>::qdrone2();
        let mut state = State::hover_at(Vector3::zeros());
        let huge = GeneralizedInput::from_array([1.0e37, 0.0, 0.0, 0.0]);
        assert_eq!(
            plant.step(&mut state, &huge, 1.0e3),
            Err(PlantError::NonFiniteState)
        );
        assert_eq!(state, State::hover_at(Vector3::zeros()));
    }

    #[test]
    fn quadrotor_new_rejects_bad_vehicle() {
        let mut vehicle = Vehicle::<f64>::qdrone2();
        vehicle.mass = 0.0;
        assert_eq!(
            Quadrotor::new(vehicle),
            Err(PlantError::InvalidParameter {
                which: Parameter::Mass
            })
        );
        assert!(Quadrotor::new(Vehicle::<f64>::qdrone2()).is_ok());
    }
}
