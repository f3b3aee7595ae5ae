//! `kestrel::FlightController::step` (the paper-size cascade) on arbitrary sequences of
//! measured states and references, in f64 and in the f32 build that flies: a finite
//! command on every tick, the thrust within the flatness range, the torque within its
//! limit, and non-finite inputs reported in `Faults`.
#![no_main]

use kestrel_fuzz::{Bytes, CascadeSetup, check_cascade, decode_ticks};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let mut bytes = Bytes::new(data);
    let setup = CascadeSetup::decode(&mut bytes);
    if bytes.u8() & 1 == 0 {
        let ticks = decode_ticks::<f64>(&mut bytes, 48);
        check_cascade(&setup, &ticks);
    } else {
        let ticks = decode_ticks::<f32>(&mut bytes, 48);
        check_cascade(&setup, &ticks);
    }
});
