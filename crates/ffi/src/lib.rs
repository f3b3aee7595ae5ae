//! The C ABI of the Kestrel cascade: what a C flight stack links to run the MPC–ASMC
//! controller (`kestrel::PaperFlightController<f32>`, horizon 20) without writing Rust.
//!
//! The header `include/kestrel.h` is generated from this crate by cbindgen
//! (`cargo xtask ffi-header`) and checked in; `docs/c-api.md` describes the API, the
//! build and the link. In short:
//!
//! - `kestrel_controller_init` writes the `const` placeholder controller into storage the
//!   caller provides (`KESTREL_CONTROLLER_SIZE` bytes aligned to
//!   `KESTREL_CONTROLLER_ALIGN`, typically a `static` array), after checking the pointer,
//!   size and alignment;
//! - `kestrel_settings_default` fills a plain C `KestrelSettings` with the paper
//!   configuration, `kestrel_settings_flight` with the flight preset;
//!   `kestrel_controller_configure` validates and applies it;
//! - `kestrel_outer_tick` (every `T_s`, MPC and flatness) and `kestrel_inner_tick` (every
//!   inner period, attitude law) are the two loops of `kestrel::OuterLoop` and
//!   `kestrel::InnerLoop`, with timestamps (`tick_timed`), exchanging a `KestrelSetpoint`;
//! - outputs, faults and diagnostics are plain C structs; every enumeration is an integer
//!   with named constants.
//!
//! Why it is sound and real-time safe:
//! - Every pointer is checked for NULL and alignment before it is read or written, and the
//!   controller pointer for the tag `kestrel_controller_init` writes; each violation is a
//!   `KESTREL_STATUS_…` value. Inputs are copied in by value (floats and integers, every
//!   bit pattern valid; flags are integers checked to be 0 or 1), so a C caller cannot
//!   hand Rust an invalid value.
//! - Nothing panics: the cascade never panics (it answers bad numbers with a defined
//!   command and a fault code), and this layer only copies and compares. No `alloc`, no
//!   heap, no locks: the controller lives in the caller's storage, every call does a fixed
//!   amount of work on top of the cascade's bounded tick.
//! - The two ticks touch disjoint parts of the controller through pointers taken once at
//!   configuration (`FlightController::split_mut`), so an inner tick may pre-empt an
//!   outer tick on the same controller (different interrupt priorities or RTOS tasks);
//!   the caller copies the setpoint between them atomically. Configuration and reset must
//!   not run concurrently with a tick.
//!
//! The crate is `no_std` on bare-metal targets; on a hosted target (the host C test) it
//! links `std` only for the panic runtime a static library needs there.
#![cfg_attr(target_os = "none", no_std)]
#![deny(missing_docs)]

use core::ptr::{self, addr_of, addr_of_mut};

use kestrel::{InnerLoop, InnerTiming, OuterLoop, PaperFlightController};

pub mod abi;
mod convert;

pub use abi::*;

/// Written into every controller by [`kestrel_controller_init`]: a controller pointer
/// whose first word differs was not initialized.
const MAGIC: u32 = 0x4B53_5452; // "KSTR"

/// The controller as it lives in the caller's storage; opaque to C.
#[derive(Debug)]
pub struct KestrelController {
    magic: u32,
    /// A configuration succeeded and none failed since.
    configured: bool,
    /// `m g` of the configured vehicle, N, for `KestrelInnerOutput::total_thrust`.
    hover_thrust: f32,
    inner_period: f32,
    outer_period: f32,
    /// The two loops inside `cascade`, from `split_mut` after the last (re)configuration:
    /// each tick dereferences only its own.
    outer: *mut OuterLoop<f32, KESTREL_HORIZON>,
    inner: *mut InnerLoop<f32>,
    cascade: PaperFlightController<f32>,
}

const _: () = {
    assert!(core::mem::size_of::<KestrelController>() <= KESTREL_CONTROLLER_SIZE);
    assert!(core::mem::align_of::<KestrelController>() <= KESTREL_CONTROLLER_ALIGN);
    assert!(KESTREL_HORIZON == kestrel::PAPER_HORIZON);
};

/// NULL and alignment of a pointer argument.
fn check<T>(p: *const T) -> Result<(), KestrelStatus> {
    if p.is_null() {
        Err(KESTREL_STATUS_NULL_POINTER)
    } else if !p.is_aligned() {
        Err(KESTREL_STATUS_MISALIGNED)
    } else {
        Ok(())
    }
}

/// A controller pointer: non-NULL, aligned, initialized.
///
/// # Safety
/// `c`, when non-NULL and aligned, points to at least `KESTREL_CONTROLLER_SIZE` readable
/// bytes.
unsafe fn check_controller(c: *const KestrelController) -> Result<(), KestrelStatus> {
    check(c)?;
    // SAFETY: `c` is non-NULL, aligned and readable (caller); a raw place read of one
    // field creates no reference to the rest (which another tick may be using).
    let magic = unsafe { addr_of!((*c).magic).read() };
    if magic == MAGIC {
        Ok(())
    } else {
        Err(KESTREL_STATUS_NOT_INITIALIZED)
    }
}

/// Takes the loop pointers of `c`'s cascade anew (after a reconfiguration, which borrows
/// the whole cascade).
///
/// # Safety
/// `c` is an initialized controller that no tick is using.
unsafe fn split(c: *mut KestrelController) {
    // SAFETY: as the caller guarantees, nothing else refers to the cascade now.
    let cascade = unsafe { &mut *addr_of_mut!((*c).cascade) };
    let (outer, inner) = cascade.split_mut();
    let (outer, inner) = (ptr::from_mut(outer), ptr::from_mut(inner));
    // SAFETY: fields of the controller, outside the cascade.
    unsafe {
        addr_of_mut!((*c).outer).write(outer);
        addr_of_mut!((*c).inner).write(inner);
    }
}

/// Fills `*settings` with the defaults: the paper's configuration for the QDrone2 with
/// MPC–ASMC (set `attitude.adaptation_enabled = 0` for the MPC–SMC baseline), no
/// estimator, no rotor allocation, no delays, the default plausibility bounds.
///
/// Returns `KESTREL_STATUS_OK`, or `KESTREL_STATUS_NULL_POINTER`/`…_MISALIGNED`.
///
/// # Safety
/// `settings` is NULL or points to writable memory of `sizeof(KestrelSettings)` bytes.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn kestrel_settings_default(settings: *mut KestrelSettings) -> KestrelStatus {
    if let Err(e) = check(settings) {
        return e;
    }
    // SAFETY: checked non-NULL and aligned; writable (caller).
    unsafe { settings.write(convert::default_settings()) };
    KESTREL_STATUS_OK
}

/// Fills `*settings` with the flight preset (`kestrel::CascadeSettings::flight`, the
/// settings of `scenarios/flight.toml`) with MPC–ASMC (set
/// `attitude.adaptation_enabled = 0` for the MPC–SMC baseline): the offset-free estimator
/// with thrust scaling, 10 ms latency and 30 ms motor-lag prediction, the torque-disturbance
/// observer at 10 1/s, rotor allocation for 0–9 N rotors, the adaptation's dead zone, leakage and bounds, 4 QP iterations per outer
/// tick; the default plausibility bounds. Change the vehicle, the rotor range and the
/// delays to the vehicle's own.
///
/// Returns `KESTREL_STATUS_OK`, or `KESTREL_STATUS_NULL_POINTER`/`…_MISALIGNED`.
///
/// # Safety
/// `settings` is NULL or points to writable memory of `sizeof(KestrelSettings)` bytes.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn kestrel_settings_flight(settings: *mut KestrelSettings) -> KestrelStatus {
    if let Err(e) = check(settings) {
        return e;
    }
    // SAFETY: checked non-NULL and aligned; writable (caller).
    unsafe { settings.write(convert::flight_settings()) };
    KESTREL_STATUS_OK
}

/// Writes an unconfigured controller into `storage` and stores its pointer in
/// `*controller` (the same address as `storage`).
///
/// `storage` must be `storage_size >= KESTREL_CONTROLLER_SIZE` bytes aligned to
/// `KESTREL_CONTROLLER_ALIGN`, for example
/// `static _Alignas(KESTREL_CONTROLLER_ALIGN) uint8_t storage[KESTREL_CONTROLLER_SIZE];`.
/// It holds the controller until the caller stops using it; nothing else may write it
/// meanwhile. Calling it again on the same storage starts over (unconfigured).
///
/// Returns `KESTREL_STATUS_OK`; `…_NULL_POINTER` (`storage` or `controller`),
/// `…_MISALIGNED`, `…_STORAGE_TOO_SMALL`: then nothing was written.
///
/// # Safety
/// `storage`, when the checks pass, is writable for `storage_size` bytes; `controller` is
/// NULL or writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn kestrel_controller_init(
    storage: *mut core::ffi::c_void,
    storage_size: usize,
    controller: *mut *mut KestrelController,
) -> KestrelStatus {
    let c = storage.cast::<KestrelController>();
    if let Err(e) = check(controller).and(check(c)) {
        return e;
    }
    if storage_size < KESTREL_CONTROLLER_SIZE {
        return KESTREL_STATUS_STORAGE_TOO_SMALL;
    }
    // SAFETY: `c` is non-NULL, aligned, and writable for at least the controller's size
    // (checked against KESTREL_CONTROLLER_SIZE, which bounds it). Field by field, so the
    // 48 KB placeholder is written in place.
    unsafe {
        addr_of_mut!((*c).cascade).write(PaperFlightController::<f32>::EMPTY);
        addr_of_mut!((*c).configured).write(false);
        addr_of_mut!((*c).hover_thrust).write(0.0);
        addr_of_mut!((*c).inner_period).write(0.0);
        addr_of_mut!((*c).outer_period).write(0.0);
        split(c);
        addr_of_mut!((*c).magic).write(MAGIC);
        controller.write(c);
    }
    KESTREL_STATUS_OK
}

/// Validates `*settings` and configures the controller with them (condensing the MPC's
/// QPs: about 1.6 M instructions and 6.3 KiB of stack on a Cortex-M4F; run it before
/// flight, not in a control interrupt). Not concurrently with a tick.
///
/// Returns `KESTREL_STATUS_OK`; `KESTREL_STATUS_INVALID_SETTINGS` with the rejected
/// setting in `*error` (when `error` is not NULL; it is set to `KESTREL_SETTINGS_OK` on
/// success); `…_INVALID_FLAG`; `…_NULL_POINTER`, `…_MISALIGNED`, `…_NOT_INITIALIZED`.
/// After a rejection the controller counts as not configured: ticks return
/// `KESTREL_STATUS_NOT_CONFIGURED` until a configuration succeeds.
///
/// # Safety
/// `controller` as returned by [`kestrel_controller_init`], or NULL; `settings` NULL or
/// readable; `error` NULL or writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn kestrel_controller_configure(
    controller: *mut KestrelController,
    settings: *const KestrelSettings,
    error: *mut KestrelSettingsError,
) -> KestrelStatus {
    let report = |code: KestrelSettingsError| {
        if check(error).is_ok() {
            // SAFETY: non-NULL, aligned, writable (caller).
            unsafe { error.write(code) };
        }
    };
    if !error.is_null() && !error.is_aligned() {
        return KESTREL_STATUS_MISALIGNED;
    }
    // SAFETY: readable when non-NULL (caller).
    if let Err(e) = unsafe { check_controller(controller) }.and(check(settings)) {
        return e;
    }
    // SAFETY: checked non-NULL and aligned; readable (caller). Plain data: every bit
    // pattern is a valid value.
    let c_settings = unsafe { settings.read() };
    let Some((settings, bounds)) = convert::settings(&c_settings) else {
        return KESTREL_STATUS_INVALID_FLAG;
    };
    let c = controller;
    // SAFETY: an initialized controller that no tick uses (caller).
    unsafe { addr_of_mut!((*c).configured).write(false) };
    let result = bounds.validate().and_then(|()| {
        // SAFETY: as above; the loop pointers are taken anew below.
        let cascade = unsafe { &mut *addr_of_mut!((*c).cascade) };
        cascade.reinit(&settings)?;
        cascade.set_input_bounds(bounds)
    });
    // SAFETY: as above.
    unsafe { split(c) };
    match result {
        Ok(()) => {
            // SAFETY: fields outside the cascade.
            unsafe {
                addr_of_mut!((*c).hover_thrust)
                    .write(settings.vehicle.mass * settings.vehicle.gravity);
                addr_of_mut!((*c).inner_period).write(settings.inner_period());
                addr_of_mut!((*c).outer_period).write(settings.mpc.sample_time);
                addr_of_mut!((*c).configured).write(true);
            }
            report(KESTREL_SETTINGS_OK);
            KESTREL_STATUS_OK
        }
        Err(e) => {
            report(convert::settings_error(&e));
            KESTREL_STATUS_INVALID_SETTINGS
        }
    }
}

/// `KESTREL_STATUS_OK`, or `…_NOT_CONFIGURED`.
///
/// # Safety
/// `c` is an initialized controller.
unsafe fn configured_status(c: *const KestrelController) -> KestrelStatus {
    // SAFETY: field read (caller: initialized).
    if unsafe { addr_of!((*c).configured).read() } {
        KESTREL_STATUS_OK
    } else {
        KESTREL_STATUS_NOT_CONFIGURED
    }
}

/// One outer tick, every `T_s`: MPC on the measured position and velocity and the
/// reference preview, then the flatness mapping; the result's `setpoint` goes to the
/// inner tick. `measurement_age` (s, now minus the measurement's sample time) above
/// `T_s`, negative or not finite makes the tick apply the MPC's safe acceleration
/// (`KESTREL_INPUT_FAULT_STALE_MEASUREMENT`). Bad numbers give a defined output and a fault
/// code in `out->faults`, never an error status.
///
/// Returns `KESTREL_STATUS_OK` (output written); `…_NOT_CONFIGURED` (output written:
/// zero command); `…_NULL_POINTER`, `…_MISALIGNED`, `…_NOT_INITIALIZED` (nothing written).
///
/// # Safety
/// `controller` as returned by [`kestrel_controller_init`] or NULL; `state`, `reference`
/// NULL or readable; `out` NULL or writable. Not concurrently with another outer tick,
/// a configuration or a reset of the same controller.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn kestrel_outer_tick(
    controller: *mut KestrelController,
    state: *const KestrelState,
    reference: *const KestrelReference,
    measurement_age: f32,
    out: *mut KestrelOuterOutput,
) -> KestrelStatus {
    // SAFETY: readable when non-NULL (caller).
    let checked = unsafe { check_controller(controller) }
        .and(check(state))
        .and(check(reference))
        .and(check(out));
    if let Err(e) = checked {
        return e;
    }
    // SAFETY: checked non-NULL and aligned, readable (caller); plain data.
    let (state, reference) = unsafe { (state.read(), reference.read()) };
    let (state, reference) = (convert::state(&state), convert::reference(&reference));
    // SAFETY: the outer-loop pointer of an initialized controller, valid since its last
    // configuration; only outer ticks use it, one at a time (caller).
    let outer = unsafe { &mut *addr_of!((*controller).outer).read() };
    let result = outer.tick_timed(&state, &reference, measurement_age);
    // SAFETY: checked non-NULL and aligned, writable (caller).
    unsafe { out.write(convert::outer_output(&result)) };
    // SAFETY: initialized (checked).
    unsafe { configured_status(controller) }
}

/// One inner tick, every inner period: the attitude law tracking `setpoint` (normally the
/// latest `KestrelOuterOutput::setpoint`) from the measured attitude and body rate, with
/// the measured time step and the ages of the measurement and of the setpoint (see
/// `KestrelInnerTiming` and `docs/c-api.md` for the limits). Bad numbers give a defined
/// command and a fault code, never an error status.
///
/// Returns as [`kestrel_outer_tick`].
///
/// # Safety
/// As [`kestrel_outer_tick`], with `setpoint` and `timing` NULL or readable; not
/// concurrently with another inner tick, a configuration or a reset (an outer tick may
/// run concurrently).
#[unsafe(no_mangle)]
pub unsafe extern "C" fn kestrel_inner_tick(
    controller: *mut KestrelController,
    state: *const KestrelState,
    setpoint: *const KestrelSetpoint,
    timing: *const KestrelInnerTiming,
    out: *mut KestrelInnerOutput,
) -> KestrelStatus {
    // SAFETY: readable when non-NULL (caller).
    let checked = unsafe { check_controller(controller) }
        .and(check(state))
        .and(check(setpoint))
        .and(check(timing))
        .and(check(out));
    if let Err(e) = checked {
        return e;
    }
    // SAFETY: checked non-NULL and aligned, readable (caller); plain data.
    let (state, setpoint, timing) = unsafe { (state.read(), setpoint.read(), timing.read()) };
    let timing = InnerTiming {
        dt: timing.dt,
        measurement_age: timing.measurement_age,
        setpoint_age: timing.setpoint_age,
    };
    // SAFETY: the inner-loop pointer, as for the outer tick; disjoint from the outer loop.
    let inner = unsafe { &mut *addr_of!((*controller).inner).read() };
    let result = inner.tick_timed(
        &convert::state(&state),
        &convert::setpoint_in(&setpoint),
        &timing,
    );
    // SAFETY: field read of an initialized controller.
    let hover = unsafe { addr_of!((*controller).hover_thrust).read() };
    // SAFETY: checked non-NULL and aligned, writable (caller).
    unsafe { out.write(convert::inner_output(&result, hover)) };
    // SAFETY: initialized (checked).
    unsafe { configured_status(controller) }
}

/// Forgets the dynamic state (warm start, rate filter, adaptive estimates, estimator,
/// held setpoint: back to hover); the settings stay. Not concurrently with a tick.
///
/// Returns `KESTREL_STATUS_OK`, `…_NOT_CONFIGURED` (nothing to forget, nothing changed),
/// or `…_NULL_POINTER`, `…_MISALIGNED`, `…_NOT_INITIALIZED`.
///
/// # Safety
/// `controller` as returned by [`kestrel_controller_init`] or NULL.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn kestrel_controller_reset(
    controller: *mut KestrelController,
) -> KestrelStatus {
    // SAFETY: readable when non-NULL (caller).
    if let Err(e) = unsafe { check_controller(controller) } {
        return e;
    }
    // SAFETY: initialized.
    let status = unsafe { configured_status(controller) };
    if status == KESTREL_STATUS_OK {
        // SAFETY: no tick runs (caller); the loop pointers are taken anew.
        unsafe {
            (*addr_of_mut!((*controller).cascade)).reset();
            split(controller);
        }
    }
    status
}

/// The configured inner period and outer period `T_s`, s, into `*inner_period` and
/// `*outer_period`. The inner tick's `timing.dt` should be the measured time between two
/// inner ticks, close to the former.
///
/// Returns `KESTREL_STATUS_OK`, `…_NOT_CONFIGURED` (nothing written), or
/// `…_NULL_POINTER`, `…_MISALIGNED`, `…_NOT_INITIALIZED`.
///
/// # Safety
/// `controller` as returned by [`kestrel_controller_init`] or NULL; the two others NULL or
/// writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn kestrel_controller_periods(
    controller: *const KestrelController,
    inner_period: *mut f32,
    outer_period: *mut f32,
) -> KestrelStatus {
    // SAFETY: readable when non-NULL (caller).
    let checked = unsafe { check_controller(controller) }
        .and(check(inner_period))
        .and(check(outer_period));
    if let Err(e) = checked {
        return e;
    }
    // SAFETY: initialized.
    let status = unsafe { configured_status(controller) };
    if status == KESTREL_STATUS_OK {
        // SAFETY: fields of an initialized controller; outputs checked and writable.
        unsafe {
            inner_period.write(addr_of!((*controller).inner_period).read());
            outer_period.write(addr_of!((*controller).outer_period).read());
        }
    }
    status
}

/// Fills `*reference` with a hold of the point `(x, y, z)` (m) at `yaw` (rad): every
/// preview sample at that position with zero velocity, zero yaw rate. For a setpoint
/// source that gives one point at a time (see the Crazyflie section of `docs/c-api.md`).
///
/// Returns `KESTREL_STATUS_OK`, `…_NULL_POINTER` or `…_MISALIGNED`.
///
/// # Safety
/// `reference` NULL or writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn kestrel_reference_hold(
    reference: *mut KestrelReference,
    x: f32,
    y: f32,
    z: f32,
    yaw: f32,
) -> KestrelStatus {
    if let Err(e) = check(reference) {
        return e;
    }
    let r = KestrelReference {
        position: [[x, y, z]; KESTREL_HORIZON],
        velocity: [[0.0; 3]; KESTREL_HORIZON],
        yaw,
        yaw_rate: 0.0,
    };
    // SAFETY: checked non-NULL and aligned, writable (caller).
    unsafe { reference.write(r) };
    KESTREL_STATUS_OK
}

/// A no_std static library needs a panic handler; the cascade never panics, so this is
/// never reached. It traps, so that a broken build stops visibly (a HardFault on a
/// Cortex-M) instead of running on.
#[cfg(all(target_os = "none", not(feature = "external-panic-handler")))]
#[panic_handler]
fn panic(_: &core::panic::PanicInfo<'_>) -> ! {
    loop {
        #[cfg(target_arch = "arm")]
        // SAFETY: `udf` raises an undefined-instruction exception; no memory is touched.
        unsafe {
            core::arch::asm!("udf #0xfe", options(nomem, nostack));
        }
    }
}

#[cfg(test)]
mod tests;
