//! Instruction and stack budgets of the controller code, ticked in f32 on the Cortex-M4F.
//!
//! Workloads (each reported as `<name>_ticks`, `<name>_instructions_median`,
//! `<name>_instructions_worst` and `<name>_stack_bytes`):
//! - `plant_rk4`: one RK4 step of the QDrone2 rigid body (eq. (4)), the model that the
//!   controller crates share; measured so the plant crate's f32 cost on the target is known.
#![no_std]
#![no_main]

use cortex_m_rt::entry;
use kestrel_firmware::clock::InstructionClock;
use kestrel_firmware::stats::TickStats;
use kestrel_firmware::{EXIT_OK, STACK_WINDOW, fail, probe, report, stack};
use kestrel_plant::{GeneralizedInput, Quadrotor, State};
use nalgebra::Vector3;

/// Plant integration step (s): the 1 kHz of the simulator.
const PLANT_DT: f32 = 1.0e-3;
/// Number of plant steps measured.
const PLANT_TICKS: u32 = 400;

fn plant_rk4(clock: &mut InstructionClock) {
    let plant = Quadrotor::<f32>::qdrone2();
    let mut state = State::hover_at(Vector3::new(0.0, 0.0, 1.0));
    let mut stats = TickStats::<{ PLANT_TICKS as usize }>::new();
    let painted = stack::Painted::below_sp(STACK_WINDOW);
    for k in 0..PLANT_TICKS {
        // A slow torque oscillation so the attitude (and the sin/cos arguments) changes.
        let phase = k as f32 * 0.05;
        let input = GeneralizedInput {
            thrust: 0.5,
            torque: Vector3::new(0.01 * libm::sinf(phase), 0.01 * libm::cosf(phase), 0.001),
        };
        let mut tick = |clock: &mut InstructionClock| {
            clock.measure(|| plant.step(&mut state, &input, PLANT_DT))
        };
        // One step in the middle is also bracketed for the host's library-call count.
        let measured = if k == PLANT_TICKS / 2 {
            probe::traced("plant_rk4", || tick(clock))
        } else {
            tick(clock)
        };
        match measured {
            Ok((Ok(()), n)) => stats.record(n),
            Ok((Err(e), _)) => fail(format_args!("plant step {k} failed: {e}")),
            Err(_) => fail(format_args!("plant step {k}: SysTick overflow")),
        }
    }
    let Some(stack_bytes) = painted.high_water() else {
        fail(format_args!(
            "plant_rk4 overflowed the {STACK_WINDOW}-byte stack window"
        ))
    };
    stats.report("plant_rk4");
    report::figure("plant_rk4_stack_bytes", stack_bytes as u64);
}

#[entry]
fn main() -> ! {
    let mut clock = kestrel_firmware::start();
    plant_rk4(&mut clock);
    report::exit(EXIT_OK)
}
