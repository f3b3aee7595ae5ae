//! The simulated vehicle: **the part a real board replaces.**
//!
//! The template closes the loop on the QDrone2 rigid body of `kestrel-plant` (RK4 at the
//! attitude rate), so that the flight in QEMU means something: the attitude task reads
//! the vehicle's state where a board reads its IMU and state estimator, and hands the
//! command to [`SimulatedVehicle::actuate`] where a board writes its motor outputs (after
//! rotor allocation, `CascadeSettings::rotors`, or the ESC protocol's own mixer).
//!
//! On a board, replace:
//! - [`SimulatedVehicle::sample`] by the estimator's latest state (`State::from_quaternion`
//!   for a quaternion estimator) and the time its IMU sample was taken;
//! - [`SimulatedVehicle::actuate`] by the motor output (PWM, DShot);
//! - the model's time step by nothing: the world advances on its own.

use kestrel::nalgebra::Vector3;
use kestrel::{GeneralizedInput, State};
use kestrel_plant::{PlantError, Quadrotor};

/// The plant model and its state.
#[derive(Debug)]
pub struct SimulatedVehicle {
    plant: Quadrotor<f32>,
    state: State<f32>,
    /// The model's time step: the attitude period, s.
    dt: f32,
    /// Model steps that failed (non-finite command or state); the state is then held.
    failed_steps: u32,
}

impl SimulatedVehicle {
    /// The QDrone2 hovering at `position`, stepped every `dt` seconds.
    pub fn hovering_at(position: Vector3<f32>, dt: f32) -> Self {
        SimulatedVehicle {
            plant: Quadrotor::qdrone2(),
            state: State::hover_at(position),
            dt,
            failed_steps: 0,
        }
    }

    /// The measured state (a board: the estimator's output).
    pub fn sample(&self) -> State<f32> {
        self.state
    }

    /// Applies `command` for one time step (a board: writes the motor outputs).
    pub fn actuate(&mut self, command: &GeneralizedInput<f32>) {
        let step: Result<(), PlantError> = self.plant.step(&mut self.state, command, self.dt);
        if step.is_err() {
            self.failed_steps = self.failed_steps.saturating_add(1);
        }
    }

    /// Model steps that failed so far.
    pub fn failed_steps(&self) -> u32 {
        self.failed_steps
    }
}
