//! What a flight image gains by linking the controller: `empty` plus the cascade ticked on
//! inputs it cannot predict (volatile reads), its outputs written out (volatile writes).
//!
//! `controller_flash_bytes` = flash of this image - flash of `empty`. No measurement or
//! reporting code is linked here, so the difference is the controller's code and constant
//! data, with the `nalgebra`, `libm` and compiler-builtins code it pulls in.
//!
//! Controller linked: `kestrel::PaperFlightController<f32>` (MPC-ASMC, `N = 20`).
#![no_std]
#![no_main]

use core::ptr::{addr_of, addr_of_mut, read_volatile, write_volatile};

use cortex_m_rt::entry;
use kestrel::{
    CascadeSettings, ControllerKind, PaperFlightController, Reference, ReferencePreview, State,
};
use kestrel_firmware::{EXIT_CHECK_FAILED, EXIT_OK, report};
use nalgebra::Vector3;

/// Horizon samples of the reference preview.
const N: usize = kestrel::PAPER_HORIZON;

/// Stand-in for the sensor input: measured state (12 values), then the reference preview
/// (`N` positions and `N` velocities), yaw and yaw rate.
static mut INPUT: [f32; 12 + 6 * N + 2] = [0.0; 12 + 6 * N + 2];
/// Stand-in for the actuator output: `GF`.
static mut OUTPUT: [f32; 4] = [0.0; 4];

fn v3(a: &[f32], at: usize) -> Vector3<f32> {
    match a.get(at..at + 3) {
        Some(&[x, y, z]) => Vector3::new(x, y, z),
        _ => Vector3::zeros(),
    }
}

#[entry]
fn main() -> ! {
    let settings = CascadeSettings::<f32>::paper(ControllerKind::Asmc);
    let Ok(mut controller) = PaperFlightController::<f32>::new(&settings) else {
        report::exit(EXIT_CHECK_FAILED)
    };
    let mut faults = 0u32;
    for _ in 0..40 {
        // SAFETY: single-threaded access to plain statics, volatile so nothing is folded.
        let i = unsafe { read_volatile(addr_of!(INPUT)) };
        let state = State {
            position: v3(&i, 0),
            velocity: v3(&i, 3),
            attitude: v3(&i, 6),
            body_rate: v3(&i, 9),
        };
        let reference = Reference {
            preview: ReferencePreview::from_fn(|k| (v3(&i, 12 + 3 * k), v3(&i, 12 + 3 * (N + k)))),
            yaw: i[12 + 6 * N],
            yaw_rate: i[12 + 6 * N + 1],
        };
        let out = controller.step(&state, &reference);
        faults += u32::from(!out.faults.is_empty());
        let gf = out.command.to_array();
        // SAFETY: as above.
        unsafe { write_volatile(addr_of_mut!(OUTPUT), gf) };
    }
    // All-zero input is the origin at rest, level, with a hold reference: no fault.
    report::exit(if faults == 0 {
        EXIT_OK
    } else {
        EXIT_CHECK_FAILED
    })
}
