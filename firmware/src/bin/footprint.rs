//! What a flight image gains by linking the controller: `empty` plus the controller ticked
//! on inputs it cannot predict (volatile reads), its outputs written out (volatile writes).
//!
//! `controller_flash_bytes` = flash of this image - flash of `empty`. No measurement or
//! reporting code is linked here, so the difference is the controller's code and data
//! (with the `nalgebra`, `libm` and compiler-builtins code it pulls in).
//!
//! Controller linked: the ASMC attitude controller (`kestrel-asmc`), eq. (14)-(21).
#![no_std]
#![no_main]

use core::ptr::{addr_of, addr_of_mut, read_volatile, write_volatile};

use cortex_m_rt::entry;
use kestrel_asmc::{AsmcSettings, AttitudeController, AttitudeReference};
use kestrel_firmware::{EXIT_CHECK_FAILED, EXIT_OK, report};
use nalgebra::Vector3;

/// Measured attitude and body rate, reference attitude and Euler rate (as in `empty`).
static mut INPUT: [f32; 12] = [0.0; 12];
/// Torque command.
static mut OUTPUT: [f32; 3] = [0.0; 3];

#[entry]
fn main() -> ! {
    let inertia = Vector3::new(0.017_720_9, 0.016_910_1, 0.029_448);
    let Ok(mut controller) = AttitudeController::<f32>::new(AsmcSettings::asmc(), inertia) else {
        report::exit(EXIT_CHECK_FAILED)
    };
    let mut faults = 0u32;
    for _ in 0..100 {
        // SAFETY: single-threaded access to plain statics, volatile so nothing is folded.
        let i = unsafe { read_volatile(addr_of!(INPUT)) };
        let reference = AttitudeReference::new(
            Vector3::new(i[6], i[7], i[8]),
            Vector3::new(i[9], i[10], i[11]),
        );
        let out = controller.step(
            Vector3::new(i[0], i[1], i[2]),
            Vector3::new(i[3], i[4], i[5]),
            &reference,
            1.0e-3,
        );
        faults += u32::from(out.fault.is_some());
        // SAFETY: as above.
        unsafe {
            write_volatile(
                addr_of_mut!(OUTPUT),
                [out.torque.x, out.torque.y, out.torque.z],
            )
        };
    }
    report::exit(if faults == 0 {
        EXIT_OK
    } else {
        EXIT_CHECK_FAILED
    })
}
