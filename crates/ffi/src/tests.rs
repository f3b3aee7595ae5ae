//! Host checks of the layer itself; the C test (`tests/c/`) checks the ABI from C.
// The calls below pass pointers to live local values; no comment per block.
#![allow(clippy::undocumented_unsafe_blocks)]

use super::*;
use core::mem::{MaybeUninit, align_of, size_of};

#[test]
fn the_storage_constants_fit_the_controller_closely() {
    let size = size_of::<KestrelController>();
    assert!(size <= KESTREL_CONTROLLER_SIZE);
    // Not much more than needed either: the constant is a RAM figure for firmware.
    assert!(
        KESTREL_CONTROLLER_SIZE - size < 256,
        "{size} vs {KESTREL_CONTROLLER_SIZE}"
    );
    assert_eq!(align_of::<KestrelController>(), KESTREL_CONTROLLER_ALIGN);
}

#[test]
fn the_default_settings_are_the_paper_configuration() {
    let (settings, bounds) = convert::settings(&convert::default_settings()).unwrap();
    assert_eq!(settings, convert::paper());
    assert_eq!(bounds, kestrel::InputBounds::default());
}

#[test]
fn the_flight_settings_are_the_flight_preset() {
    let (settings, bounds) = convert::settings(&convert::flight_settings()).unwrap();
    assert_eq!(
        settings,
        kestrel::CascadeSettings::flight(kestrel::ControllerKind::Asmc)
    );
    assert_eq!(bounds, kestrel::InputBounds::default());
    let mut smc = convert::flight_settings();
    smc.attitude.adaptation_enabled = 0;
    let (settings, _) = convert::settings(&smc).unwrap();
    assert_eq!(
        settings,
        kestrel::CascadeSettings::flight(kestrel::ControllerKind::Smc)
    );
}

#[test]
fn every_safeguard_and_the_adaptation_bound_cross_the_abi() {
    use kestrel::kestrel_asmc::Safeguard;
    let mut c = convert::default_settings();
    c.attitude.leakage = [0.3, 0.4, 0.5];
    c.attitude.dead_zone = [0.05, 0.06, 0.07];
    for (leak, dz) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
        c.attitude.leakage_enabled = leak;
        c.attitude.dead_zone_enabled = dz;
        let (s, _) = convert::settings(&c).unwrap();
        let sigma = nalgebra::Vector3::new(0.3, 0.4, 0.5);
        let width = nalgebra::Vector3::new(0.05, 0.06, 0.07);
        let expected = match (leak, dz) {
            (0, 0) => Safeguard::Plain,
            (1, 0) => Safeguard::Leakage { sigma },
            (0, 1) => Safeguard::DeadZone { width },
            _ => Safeguard::DeadZoneLeakage { width, sigma },
        };
        assert_eq!(s.attitude.adaptation.safeguard, expected, "{leak} {dz}");
    }
    c.attitude.upper_bound_enabled = 1;
    c.attitude.upper_bound_a0 = [1.0, 2.0, 3.0];
    let (s, _) = convert::settings(&c).unwrap();
    let bound = s.attitude.adaptation.upper_bound.unwrap();
    assert_eq!(bound.a0, nalgebra::Vector3::new(1.0, 2.0, 3.0));
    assert_eq!(bound.a1, nalgebra::Vector3::repeat(200.0));
    c.attitude.dead_zone_enabled = 2;
    assert!(convert::settings(&c).is_none());
}

#[test]
fn split_ticks_through_the_abi_equal_the_cascade_step() {
    let storage = Box::leak(Box::new(MaybeUninit::<KestrelController>::uninit()));
    let mut c = ptr::null_mut();
    let mut settings = MaybeUninit::uninit();
    unsafe {
        assert_eq!(
            kestrel_settings_default(settings.as_mut_ptr()),
            KESTREL_STATUS_OK
        );
        assert_eq!(
            kestrel_controller_init(storage.as_mut_ptr().cast(), KESTREL_CONTROLLER_SIZE, &mut c),
            KESTREL_STATUS_OK
        );
        let mut error = 99;
        assert_eq!(
            kestrel_controller_configure(c, settings.as_ptr(), &mut error),
            KESTREL_STATUS_OK
        );
        assert_eq!(error, KESTREL_SETTINGS_OK);
    }
    let mut reference =
        Box::new(kestrel::PaperFlightController::<f32>::new(&convert::paper()).unwrap());
    let (mut inner_period, mut outer_period) = (0.0, 0.0);
    unsafe {
        assert_eq!(
            kestrel_controller_periods(c, &mut inner_period, &mut outer_period),
            KESTREL_STATUS_OK
        );
    }
    assert_eq!(inner_period, reference.inner_period());
    let target = kestrel::Reference::hold(nalgebra::Vector3::new(1.0, -0.5, 1.2), 0.3);
    let mut c_reference = MaybeUninit::uninit();
    unsafe {
        kestrel_reference_hold(c_reference.as_mut_ptr(), 1.0, -0.5, 1.2, 0.3);
    }
    let c_reference = unsafe { c_reference.assume_init() };
    let mut outer_out = MaybeUninit::uninit();
    let mut setpoint = None;
    for k in 0..100 {
        let t = k as f32 * 1e-3;
        let state = KestrelState {
            position: [0.1 * t, 0.0, 1.0],
            velocity: [0.1, 0.0, 0.0],
            attitude: [0.01, -0.02, 0.05],
            body_rate: [0.1, 0.0, -0.1],
        };
        let expected = reference.step(&convert::state(&state), &target);
        if k % 20 == 0 {
            let status =
                unsafe { kestrel_outer_tick(c, &state, &c_reference, 0.0, outer_out.as_mut_ptr()) };
            assert_eq!(status, KESTREL_STATUS_OK);
            setpoint = Some(unsafe { outer_out.assume_init() }.setpoint);
        }
        let timing = KestrelInnerTiming {
            dt: inner_period,
            measurement_age: 0.0,
            setpoint_age: 0.0,
        };
        let mut out = MaybeUninit::uninit();
        let sp = setpoint.unwrap();
        let status = unsafe { kestrel_inner_tick(c, &state, &sp, &timing, out.as_mut_ptr()) };
        assert_eq!(status, KESTREL_STATUS_OK);
        let out = unsafe { out.assume_init() };
        assert_eq!(out.thrust, expected.command.thrust, "tick {k}");
        assert_eq!(
            out.torque,
            [
                expected.command.torque.x,
                expected.command.torque.y,
                expected.command.torque.z
            ]
        );
        assert_eq!(out.faults, convert::faults(&expected.faults));
    }
}
