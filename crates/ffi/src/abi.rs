//! The C-visible types and integer constants. Everything here is `#[repr(C)]` plain data
//! (floats, fixed-width integers, `bool` only in outputs) or a constant; cbindgen turns it
//! into `include/kestrel.h`.
//!
//! Enumerations are integers with named constants rather than Rust enums: a C caller may
//! store any value in an integer, which would be undefined behaviour in a Rust enum, and
//! the Rust enums behind them are `#[non_exhaustive]` (a later version may add a value; it
//! is reported as the stage's `…_UNKNOWN` code until the table here names it).

/// Version of this C ABI: changes whenever a type's layout or a function's meaning
/// changes.
pub const KESTREL_ABI_VERSION: u32 = 1;

/// MPC horizon `N`: samples in a `KestrelReference` preview.
pub const KESTREL_HORIZON: usize = 20;

/// Bytes of caller storage `kestrel_controller_init` needs, at least
/// `sizeof(KestrelController)` on this target.
#[cfg(target_pointer_width = "64")]
pub const KESTREL_CONTROLLER_SIZE: usize = 50_880;
/// Bytes of caller storage `kestrel_controller_init` needs, at least
/// `sizeof(KestrelController)` on this target.
#[cfg(not(target_pointer_width = "64"))]
pub const KESTREL_CONTROLLER_SIZE: usize = 48_464;

/// Alignment, in bytes, of the storage given to `kestrel_controller_init`.
#[cfg(target_pointer_width = "64")]
pub const KESTREL_CONTROLLER_ALIGN: usize = 8;
/// Alignment, in bytes, of the storage given to `kestrel_controller_init`.
#[cfg(not(target_pointer_width = "64"))]
pub const KESTREL_CONTROLLER_ALIGN: usize = 4;

// ---------------------------------------------------------------------------------------
// Status of a call.

/// What a call did: [`KESTREL_STATUS_OK`] or why it could not (a `KESTREL_STATUS_…`
/// constant). The faults of a tick that ran are in its output, not here.
pub type KestrelStatus = u32;
/// The call did what it says.
pub const KESTREL_STATUS_OK: KestrelStatus = 0;
/// A required pointer argument was NULL; nothing was read or written.
pub const KESTREL_STATUS_NULL_POINTER: KestrelStatus = 1;
/// A pointer argument is not aligned for its type (the controller storage: to
/// `KESTREL_CONTROLLER_ALIGN`); nothing was read or written.
pub const KESTREL_STATUS_MISALIGNED: KestrelStatus = 2;
/// The storage given to `kestrel_controller_init` is smaller than
/// `KESTREL_CONTROLLER_SIZE`; nothing was written.
pub const KESTREL_STATUS_STORAGE_TOO_SMALL: KestrelStatus = 3;
/// The controller pointer does not point to a controller made by
/// `kestrel_controller_init`; nothing was written.
pub const KESTREL_STATUS_NOT_INITIALIZED: KestrelStatus = 4;
/// The controller has not been configured successfully (no `kestrel_controller_configure`
/// yet, or the last one failed). A tick still ran and wrote its output (the cascade's
/// zero command of an unconfigured controller, or the previous settings' command after a
/// failed reconfiguration); firmware must not arm.
pub const KESTREL_STATUS_NOT_CONFIGURED: KestrelStatus = 5;
/// The settings were rejected; the `KestrelSettingsError` says which one.
pub const KESTREL_STATUS_INVALID_SETTINGS: KestrelStatus = 6;
/// A flag field is neither 0 nor 1; nothing was changed.
pub const KESTREL_STATUS_INVALID_FLAG: KestrelStatus = 7;

// ---------------------------------------------------------------------------------------
// Why settings were rejected.

/// Which setting `kestrel_controller_configure` rejected (`KESTREL_SETTINGS_…`).
pub type KestrelSettingsError = u32;
/// No error.
pub const KESTREL_SETTINGS_OK: KestrelSettingsError = 0;
/// `inner_ticks_per_outer` is 0.
pub const KESTREL_SETTINGS_ZERO_INNER_TICKS: KestrelSettingsError = 1;
/// `mpc.sample_time` is not finite and positive.
pub const KESTREL_SETTINGS_MPC_SAMPLE_TIME: KestrelSettingsError = 2;
/// `mpc.position_weight` has a negative or non-finite entry.
pub const KESTREL_SETTINGS_MPC_POSITION_WEIGHT: KestrelSettingsError = 3;
/// `mpc.velocity_weight` has a negative or non-finite entry.
pub const KESTREL_SETTINGS_MPC_VELOCITY_WEIGHT: KestrelSettingsError = 4;
/// `mpc.acceleration_weight` has a negative or non-finite entry.
pub const KESTREL_SETTINGS_MPC_ACCELERATION_WEIGHT: KestrelSettingsError = 5;
/// `mpc.acceleration_increment_weight` has a negative or non-finite entry.
pub const KESTREL_SETTINGS_MPC_ACCELERATION_INCREMENT_WEIGHT: KestrelSettingsError = 6;
/// `mpc.acceleration_min`/`acceleration_max` not finite or `min > max`.
pub const KESTREL_SETTINGS_MPC_ACCELERATION_LIMITS: KestrelSettingsError = 7;
/// `mpc.jerk_max` not finite and positive.
pub const KESTREL_SETTINGS_MPC_JERK_LIMIT: KestrelSettingsError = 8;
/// `mpc.iteration_budget` rejected.
pub const KESTREL_SETTINGS_MPC_ITERATION_BUDGET: KestrelSettingsError = 9;
/// An axis has no positive MPC weight: the condensed Hessian is not positive definite.
pub const KESTREL_SETTINGS_MPC_HESSIAN: KestrelSettingsError = 10;
/// The QP solvers could not be built.
pub const KESTREL_SETTINGS_QP_SOLVER: KestrelSettingsError = 11;
/// `vehicle.mass` not finite and positive.
pub const KESTREL_SETTINGS_MASS: KestrelSettingsError = 20;
/// `vehicle.gravity` not finite and positive.
pub const KESTREL_SETTINGS_GRAVITY: KestrelSettingsError = 21;
/// `flatness.max_tilt` not in (0, π/2).
pub const KESTREL_SETTINGS_FLATNESS_TILT: KestrelSettingsError = 22;
/// `flatness.min_thrust`/`max_thrust` inconsistent.
pub const KESTREL_SETTINGS_FLATNESS_THRUST: KestrelSettingsError = 23;
/// `flatness.min_vertical_acceleration` not finite and positive.
pub const KESTREL_SETTINGS_FLATNESS_VERTICAL_FLOOR: KestrelSettingsError = 24;
/// `flatness.rate_filter_time_constant` negative or not finite.
pub const KESTREL_SETTINGS_FLATNESS_FILTER: KestrelSettingsError = 25;
/// The acceleration box does not contain 0 or the thrust range does not contain `m g`.
pub const KESTREL_SETTINGS_INCONSISTENT_LIMITS: KestrelSettingsError = 30;
/// `attitude.lambda` not finite and positive.
pub const KESTREL_SETTINGS_ATTITUDE_LAMBDA: KestrelSettingsError = 40;
/// `attitude.k1` not finite and positive.
pub const KESTREL_SETTINGS_ATTITUDE_K1: KestrelSettingsError = 41;
/// `attitude.k2` negative or not finite.
pub const KESTREL_SETTINGS_ATTITUDE_K2: KestrelSettingsError = 42;
/// `attitude.boundary_layer` not finite and positive (with a finite reciprocal).
pub const KESTREL_SETTINGS_ATTITUDE_BOUNDARY_LAYER: KestrelSettingsError = 43;
/// `attitude.rho0` negative or not finite.
pub const KESTREL_SETTINGS_ATTITUDE_RHO0: KestrelSettingsError = 44;
/// `attitude.rho1` negative or not finite.
pub const KESTREL_SETTINGS_ATTITUDE_RHO1: KestrelSettingsError = 45;
/// `attitude.rho2` negative or not finite.
pub const KESTREL_SETTINGS_ATTITUDE_RHO2: KestrelSettingsError = 46;
/// `attitude.leakage` not finite and positive (with `leakage_enabled`).
pub const KESTREL_SETTINGS_ATTITUDE_LEAKAGE: KestrelSettingsError = 47;
/// `attitude.torque_limit` not finite and positive (with `torque_limit_enabled`).
pub const KESTREL_SETTINGS_ATTITUDE_TORQUE_LIMIT: KestrelSettingsError = 48;
/// `attitude.dead_zone` not in (0, `boundary_layer`] (with `dead_zone_enabled`).
pub const KESTREL_SETTINGS_ATTITUDE_DEAD_ZONE: KestrelSettingsError = 52;
/// `attitude.upper_bound_a*` not finite and positive (with `upper_bound_enabled`).
pub const KESTREL_SETTINGS_ATTITUDE_UPPER_BOUND: KestrelSettingsError = 53;
/// `attitude.singularity_margin` not in [0, π/2).
pub const KESTREL_SETTINGS_ATTITUDE_SINGULARITY_MARGIN: KestrelSettingsError = 49;
/// `vehicle.inertia` not finite and positive.
pub const KESTREL_SETTINGS_INERTIA: KestrelSettingsError = 50;
/// Another attitude setting (one the C settings do not carry) was rejected.
pub const KESTREL_SETTINGS_ATTITUDE_OTHER: KestrelSettingsError = 51;
/// An `estimator` field is not finite and positive.
pub const KESTREL_SETTINGS_ESTIMATOR: KestrelSettingsError = 60;
/// The estimator gain could not be computed (noise values too far apart).
pub const KESTREL_SETTINGS_ESTIMATOR_GAIN: KestrelSettingsError = 61;
/// `rotors.thrust_min`/`thrust_max` inconsistent (or cannot hold `m g`), or the vehicle's
/// arms and yaw ratio give no mixer.
pub const KESTREL_SETTINGS_ROTORS: KestrelSettingsError = 70;
/// `delays.latency` not in `[0, T_s]` or `delays.motor_time_constant` negative.
pub const KESTREL_SETTINGS_DELAYS: KestrelSettingsError = 71;
/// `torque_observer.bandwidth` negative, not finite or above 0.5 / inner period, or
/// `torque_observer.limit` not finite and positive.
pub const KESTREL_SETTINGS_TORQUE_OBSERVER: KestrelSettingsError = 72;
/// An `input_bounds` field is not finite and positive.
pub const KESTREL_SETTINGS_INPUT_BOUNDS: KestrelSettingsError = 80;
/// A rejection this version of the table does not name.
pub const KESTREL_SETTINGS_UNKNOWN: KestrelSettingsError = 255;

// ---------------------------------------------------------------------------------------
// Faults of a tick, one code per stage (0 = none).

/// A fault code of one stage of a tick: 0 (`KESTREL_FAULT_NONE`) or a stage's constant.
pub type KestrelFault = u32;
/// No fault in this stage.
pub const KESTREL_FAULT_NONE: KestrelFault = 0;
/// A fault this version of the tables does not name.
pub const KESTREL_FAULT_UNKNOWN: KestrelFault = 255;

/// Input stage: measured position beyond the plausibility bound (safe acceleration).
pub const KESTREL_INPUT_FAULT_POSITION: KestrelFault = 1;
/// Input stage: measured velocity beyond the plausibility bound (safe acceleration).
pub const KESTREL_INPUT_FAULT_VELOCITY: KestrelFault = 2;
/// Input stage: measured attitude beyond the plausibility bound (zero torque).
pub const KESTREL_INPUT_FAULT_ATTITUDE: KestrelFault = 3;
/// Input stage: measured body rate beyond the plausibility bound (zero torque).
pub const KESTREL_INPUT_FAULT_BODY_RATE: KestrelFault = 4;
/// Input stage: reference beyond the plausibility bounds (safe acceleration).
pub const KESTREL_INPUT_FAULT_REFERENCE: KestrelFault = 5;
/// Input stage: measurement older than its limit, or its age not finite/non-negative.
pub const KESTREL_INPUT_FAULT_STALE_MEASUREMENT: KestrelFault = 6;
/// Input stage: setpoint older than two outer periods (level attitude, hover thrust).
pub const KESTREL_INPUT_FAULT_STALE_SETPOINT: KestrelFault = 7;
/// Input stage: `dt` outside [½, 2] inner periods (nominal period, adaptation frozen).
pub const KESTREL_INPUT_FAULT_TIME_STEP: KestrelFault = 8;

/// MPC stage: measured position or velocity not finite (safe acceleration).
pub const KESTREL_MPC_FAULT_NON_FINITE_STATE: KestrelFault = 1;
/// MPC stage: reference preview not finite (safe acceleration).
pub const KESTREL_MPC_FAULT_NON_FINITE_REFERENCE: KestrelFault = 2;
/// MPC stage: last applied acceleration not finite.
pub const KESTREL_MPC_FAULT_NON_FINITE_LAST_ACCELERATION: KestrelFault = 3;
/// MPC stage: inputs so large the QP data overflowed.
pub const KESTREL_MPC_FAULT_INPUT_OVERFLOW: KestrelFault = 4;
/// MPC stage: the QP solver and its fallback gave no usable answer.
pub const KESTREL_MPC_FAULT_SOLVER_FAILURE: KestrelFault = 5;
/// MPC stage (not a failure): the work budget ran out; the unfinished plan was applied.
pub const KESTREL_MPC_FAULT_BUDGET_EXHAUSTED: KestrelFault = 6;
/// MPC stage: the controller is not configured (zero command).
pub const KESTREL_MPC_FAULT_NOT_CONFIGURED: KestrelFault = 7;

/// Flatness stage: the acceleration or yaw command was not finite (hover reference).
pub const KESTREL_FLATNESS_FAULT_NON_FINITE_INPUT: KestrelFault = 1;

/// Attitude stage: measured attitude not finite (fallback torque).
pub const KESTREL_ATTITUDE_FAULT_NON_FINITE_ATTITUDE: KestrelFault = 1;
/// Attitude stage: measured body rate not finite (fallback torque).
pub const KESTREL_ATTITUDE_FAULT_NON_FINITE_BODY_RATE: KestrelFault = 2;
/// Attitude stage: attitude reference (setpoint) not finite.
pub const KESTREL_ATTITUDE_FAULT_NON_FINITE_REFERENCE: KestrelFault = 3;
/// Attitude stage: the torque overflowed (finite inputs far out of range).
pub const KESTREL_ATTITUDE_FAULT_NON_FINITE_TORQUE: KestrelFault = 4;
/// Attitude stage: the time step was not finite and positive (adaptation frozen).
pub const KESTREL_ATTITUDE_FAULT_INVALID_TIME_STEP: KestrelFault = 5;
/// Attitude stage: pitch near ±π/2, the Euler singularity.
pub const KESTREL_ATTITUDE_FAULT_NEAR_SINGULARITY: KestrelFault = 6;
/// Attitude stage: input rejected before the law ran (zero torque).
pub const KESTREL_ATTITUDE_FAULT_REJECTED_INPUT: KestrelFault = 7;
/// Attitude stage: the controller is not configured (zero torque).
pub const KESTREL_ATTITUDE_FAULT_NOT_CONFIGURED: KestrelFault = 8;

// ---------------------------------------------------------------------------------------
// QP diagnostics codes and bit masks.

/// QP status: optimal.
pub const KESTREL_QP_STATUS_OPTIMAL: u32 = 1;
/// QP status: iteration cap reached.
pub const KESTREL_QP_STATUS_MAX_ITERATIONS: u32 = 2;
/// QP status: primal infeasible.
pub const KESTREL_QP_STATUS_PRIMAL_INFEASIBLE: u32 = 3;
/// QP status: numerical error.
pub const KESTREL_QP_STATUS_NUMERICAL_ERROR: u32 = 4;
/// QP status not named by this version.
pub const KESTREL_QP_STATUS_UNKNOWN: u32 = 255;
/// QP method: the dual active set.
pub const KESTREL_QP_SOLVER_ACTIVE_SET: u32 = 1;
/// QP method: the ADMM fallback answered at least one axis.
pub const KESTREL_QP_SOLVER_ADMM: u32 = 2;
/// QP method not named by this version.
pub const KESTREL_QP_SOLVER_UNKNOWN: u32 = 255;

/// `KestrelSetpoint::saturation` bit: the vertical thrust was raised to its floor.
pub const KESTREL_SATURATION_VERTICAL_FLOOR: u32 = 1;
/// `KestrelSetpoint::saturation` bit: the tilt was limited.
pub const KESTREL_SATURATION_TILT: u32 = 2;
/// `KestrelSetpoint::saturation` bit: the thrust was reduced to `max_thrust`.
pub const KESTREL_SATURATION_MAX_THRUST: u32 = 4;
/// `KestrelSetpoint::saturation` bit: the thrust was raised to `min_thrust`.
pub const KESTREL_SATURATION_MIN_THRUST: u32 = 8;

/// `KestrelInnerOutput::rotor_limits` bit: roll and pitch torque were scaled down.
pub const KESTREL_ROTOR_LIMIT_ROLL_PITCH: u32 = 1;
/// `KestrelInnerOutput::rotor_limits` bit: the collective thrust was moved.
pub const KESTREL_ROTOR_LIMIT_THRUST: u32 = 2;
/// `KestrelInnerOutput::rotor_limits` bit: the yaw torque was scaled down.
pub const KESTREL_ROTOR_LIMIT_YAW: u32 = 4;

// ---------------------------------------------------------------------------------------
// Settings.

/// The controller's model of the vehicle. SI units.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct KestrelVehicle {
    /// Mass `m`, kg.
    pub mass: f32,
    /// Gravitational acceleration `g`, m/s².
    pub gravity: f32,
    /// Diagonal inertia `J` (roll, pitch, yaw), kg m².
    pub inertia: [f32; 3],
    /// Roll lever arm of the rotors, m (rotor allocation only).
    pub roll_arm: f32,
    /// Pitch lever arm of the rotors, m (rotor allocation only).
    pub pitch_arm: f32,
    /// Yaw torque per unit rotor thrust, m (rotor allocation only).
    pub yaw_torque_ratio: f32,
}

/// The outer-loop MPC, eq. (8)–(10); per-axis arrays are x, y, z (inertial, z up).
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct KestrelMpcSettings {
    /// Outer period `T_s`, s.
    pub sample_time: f32,
    /// Position weight, 1/m².
    pub position_weight: [f32; 3],
    /// Velocity weight, s²/m².
    pub velocity_weight: [f32; 3],
    /// Acceleration weight, s⁴/m².
    pub acceleration_weight: [f32; 3],
    /// Acceleration-increment weight, s⁴/m².
    pub acceleration_increment_weight: [f32; 3],
    /// Lower acceleration bound, m/s² (≤ 0).
    pub acceleration_min: [f32; 3],
    /// Upper acceleration bound, m/s² (≥ 0).
    pub acceleration_max: [f32; 3],
    /// Jerk limit, m/s³, > 0.
    pub jerk_max: [f32; 3],
    /// Most QP iterations per outer tick over the three axes; 0 = no budget (each axis
    /// runs to its solver's caps).
    pub iteration_budget: u32,
}

/// The flatness mapping's limits, eq. (11)–(13).
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct KestrelFlatnessSettings {
    /// Largest tilt of the thrust axis from vertical, rad, in (0, π/2).
    pub max_tilt: f32,
    /// Smallest total thrust, N.
    pub min_thrust: f32,
    /// Largest total thrust, N.
    pub max_thrust: f32,
    /// Floor of the vertical thrust acceleration `g + a_z`, m/s².
    pub min_vertical_acceleration: f32,
    /// Time constant of the attitude-rate filter, s (0: backward difference).
    pub rate_filter_time_constant: f32,
}

/// The inner-loop attitude law, eq. (14)–(21); per-axis arrays are roll, pitch, yaw.
/// Flags are 0 or 1 (anything else: `KESTREL_STATUS_INVALID_FLAG`).
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct KestrelAttitudeSettings {
    /// Surface slope `Λ`, 1/s.
    pub lambda: [f32; 3],
    /// Reaching gain `K₁`, 1/s.
    pub k1: [f32; 3],
    /// Fixed switching gain `K₂`, rad/s².
    pub k2: [f32; 3],
    /// Boundary-layer width `φ`, rad/s.
    pub boundary_layer: [f32; 3],
    /// 1: adaptive gain (MPC–ASMC); 0: the fixed-gain baseline (MPC–SMC).
    pub adaptation_enabled: u8,
    /// Adaptation rate `ρ₀`.
    pub rho0: [f32; 3],
    /// Adaptation rate `ρ₁`.
    pub rho1: [f32; 3],
    /// Adaptation rate `ρ₂`.
    pub rho2: [f32; 3],
    /// 1: σ-leakage on the adaptive estimates with the rates in `leakage`.
    pub leakage_enabled: u8,
    /// Leakage rate σ, 1/s, > 0 (with `leakage_enabled`).
    pub leakage: [f32; 3],
    /// 1: no adaptation while `|s|` is inside the dead zone `dead_zone` (a noise floor of
    /// the sliding surface); with `leakage_enabled` both act together.
    pub dead_zone_enabled: u8,
    /// Dead-zone half-width, rad/s, in (0, `boundary_layer`] (with `dead_zone_enabled`).
    pub dead_zone: [f32; 3],
    /// 1: project the adaptive estimates onto `[0, upper_bound_a*]`; 0: unbounded (the
    /// paper's law).
    pub upper_bound_enabled: u8,
    /// Upper bound of the estimate `â₀`, rad/s², > 0 (with `upper_bound_enabled`).
    pub upper_bound_a0: [f32; 3],
    /// Upper bound of the estimate `â₁`, > 0 (with `upper_bound_enabled`).
    pub upper_bound_a1: [f32; 3],
    /// Upper bound of the estimate `â₂`, > 0 (with `upper_bound_enabled`).
    pub upper_bound_a2: [f32; 3],
    /// 1: limit each torque to `torque_limit`.
    pub torque_limit_enabled: u8,
    /// Torque limit, N m, > 0 (with `torque_limit_enabled`).
    pub torque_limit: [f32; 3],
    /// Margin from pitch ±π/2 reported as near the singularity, rad.
    pub singularity_margin: f32,
}

/// The offset-free estimator of the outer loop (off by default).
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct KestrelEstimatorSettings {
    /// 1: estimate and compensate a force disturbance; 0: off.
    pub enabled: u8,
    /// Position measurement noise σ, m.
    pub position_std: f32,
    /// Velocity measurement noise σ, m/s.
    pub velocity_std: f32,
    /// Unmodelled acceleration noise σ, m/s².
    pub acceleration_std: f32,
    /// Random-walk rate of the disturbance, m/s² per √s.
    pub disturbance_rate_std: f32,
    /// Largest disturbance estimate per axis, m/s².
    pub disturbance_limit: f32,
    /// 1: read the hover part of the vertical estimate as a mass error and scale the
    /// thrust vector by it (`EstimatorSettings::thrust_scaling`); 0: off.
    pub thrust_scaling: u8,
}

/// Rotor allocation inside the cascade (off by default).
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct KestrelRotorSettings {
    /// 1: allocate four rotor thrusts within the range below; 0: off.
    pub enabled: u8,
    /// Smallest rotor thrust, N.
    pub thrust_min: f32,
    /// Largest rotor thrust, N.
    pub thrust_max: f32,
}

/// The delays the cascade compensates by prediction (none by default).
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct KestrelDelaySettings {
    /// Measurement latency, s, in `[0, T_s]`.
    pub latency: f32,
    /// Motor time constant, s, ≥ 0.
    pub motor_time_constant: f32,
}

/// The inner loop's torque-disturbance observer (`kestrel::TorqueObserver`; off by
/// default).
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct KestrelTorqueObserverSettings {
    /// Observer bandwidth, 1/s, ≥ 0 and at most 0.5 / inner period; 0 turns it off.
    pub bandwidth: f32,
    /// Largest disturbance estimate per axis, rad/s², > 0.
    pub limit: f32,
}

/// Plausibility bounds on the measurements and the reference; all finite and positive.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct KestrelInputBounds {
    /// Largest |position| component, m.
    pub position: f32,
    /// Largest |velocity| component, m/s.
    pub velocity: f32,
    /// Largest |roll| and |pitch|, rad.
    pub angle: f32,
    /// Largest |yaw|, rad.
    pub yaw: f32,
    /// Largest |body rate| component and |yaw rate reference|, rad/s.
    pub rate: f32,
}

/// Everything `kestrel_controller_configure` reads. Fill it with
/// `kestrel_settings_default` and change what differs. Settings the C ABI does not carry
/// (the QP solver caps, the adaptation's initial estimates and upper bound) keep the
/// values of the paper configuration.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct KestrelSettings {
    /// The controller's model of the vehicle.
    pub vehicle: KestrelVehicle,
    /// Outer-loop MPC.
    pub mpc: KestrelMpcSettings,
    /// Flatness mapping.
    pub flatness: KestrelFlatnessSettings,
    /// Inner-loop attitude law.
    pub attitude: KestrelAttitudeSettings,
    /// Inner ticks per outer tick, ≥ 1: the inner period is `mpc.sample_time` divided by
    /// it.
    pub inner_ticks_per_outer: u32,
    /// Offset-free estimator.
    pub estimator: KestrelEstimatorSettings,
    /// Rotor allocation.
    pub rotors: KestrelRotorSettings,
    /// Delay compensation.
    pub delays: KestrelDelaySettings,
    /// Torque-disturbance observer.
    pub torque_observer: KestrelTorqueObserverSettings,
    /// Plausibility bounds.
    pub input_bounds: KestrelInputBounds,
}

// ---------------------------------------------------------------------------------------
// Tick inputs and outputs.

/// The measured state. Inertial frame with z up (m, m/s); Z–Y–X Euler angles roll,
/// pitch, yaw (rad); body rates p, q, r (rad/s).
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct KestrelState {
    /// Position x, y, z, m.
    pub position: [f32; 3],
    /// Velocity, m/s.
    pub velocity: [f32; 3],
    /// Euler attitude φ, θ, ψ, rad.
    pub attitude: [f32; 3],
    /// Body rate p, q, r, rad/s.
    pub body_rate: [f32; 3],
}

/// The reference of an outer tick: positions and velocities at the next
/// `KESTREL_HORIZON` outer samples (`k+1 … k+N`), the desired yaw and yaw rate.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct KestrelReference {
    /// Reference positions, m; row `i` is sample `k + 1 + i`.
    pub position: [[f32; 3]; KESTREL_HORIZON],
    /// Reference velocities, m/s.
    pub velocity: [[f32; 3]; KESTREL_HORIZON],
    /// Desired yaw ψ_d, rad.
    pub yaw: f32,
    /// Desired yaw rate, rad/s.
    pub yaw_rate: f32,
}

/// What the outer tick hands the inner tick: thrust and attitude reference. Copy it from
/// `KestrelOuterOutput::setpoint` to the inner task unchanged.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct KestrelSetpoint {
    /// Hover-relative thrust `U_z = U_T − m g`, N.
    pub hover_relative_thrust: f32,
    /// Total thrust `U_T`, N.
    pub total_thrust: f32,
    /// Roll reference φ_d, rad.
    pub roll: f32,
    /// Pitch reference θ_d, rad.
    pub pitch: f32,
    /// Yaw reference ψ_d, rad.
    pub yaw: f32,
    /// Roll-rate reference, rad/s.
    pub roll_rate: f32,
    /// Pitch-rate reference, rad/s.
    pub pitch_rate: f32,
    /// Yaw-rate reference, rad/s.
    pub yaw_rate: f32,
    /// Acceleration the saturated thrust produces, m/s².
    pub achieved_acceleration: [f32; 3],
    /// `KESTREL_SATURATION_…` bits: which thrust limits applied.
    pub saturation: u32,
}

/// Stage faults of a tick: each a `KESTREL_…_FAULT_…` code or 0.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct KestrelFaults {
    /// `KESTREL_INPUT_FAULT_…`.
    pub input: KestrelFault,
    /// `KESTREL_MPC_FAULT_…`.
    pub mpc: KestrelFault,
    /// `KESTREL_FLATNESS_FAULT_…`.
    pub flatness: KestrelFault,
    /// `KESTREL_ATTITUDE_FAULT_…`.
    pub attitude: KestrelFault,
}

/// QP diagnostics of the last MPC solve.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct KestrelMpcDiagnostics {
    /// `true` when the MPC solved on this tick; the other fields are 0 otherwise.
    pub valid: bool,
    /// `true` when the work budget ran out.
    pub budget_exhausted: bool,
    /// `true` when the solve was warm started.
    pub warm_started: bool,
    /// `KESTREL_QP_STATUS_…` of the applied answer.
    pub status: u32,
    /// `KESTREL_QP_SOLVER_…` of the applied answer.
    pub solver: u32,
    /// Iterations of the answering methods, summed over the axes.
    pub iterations: u32,
    /// Active constraints in the returned working sets.
    pub active_constraints: u32,
    /// Cost of eq. (10).
    pub cost: f32,
}

/// The result of an outer tick.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct KestrelOuterOutput {
    /// The setpoint for the inner tick.
    pub setpoint: KestrelSetpoint,
    /// The MPC's acceleration command `a_c`, m/s².
    pub acceleration: [f32; 3],
    /// The disturbance estimate compensated, m/s² (0 without the estimator).
    pub disturbance: [f32; 3],
    /// QP diagnostics.
    pub mpc: KestrelMpcDiagnostics,
    /// Faults (input, mpc, flatness; attitude is always 0).
    pub faults: KestrelFaults,
}

/// When the inputs of an inner tick were taken, s, on the firmware's clock.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct KestrelInnerTiming {
    /// Measured time since the previous inner tick.
    pub dt: f32,
    /// Now minus the time the measurement was sampled.
    pub measurement_age: f32,
    /// Now minus the time of the outer tick that produced the setpoint.
    pub setpoint_age: f32,
}

/// Attitude-law diagnostics of an inner tick; arrays are roll, pitch, yaw.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct KestrelAttitudeDiagnostics {
    /// Attitude error, wrapped, rad.
    pub attitude_error: [f32; 3],
    /// Body-rate error, rad/s.
    pub body_rate_error: [f32; 3],
    /// Sliding variable `s`, rad/s.
    pub sliding_surface: [f32; 3],
    /// Effective switching gain `K_eff`, rad/s².
    pub effective_gain: [f32; 3],
    /// Torque before the torque limit, N m.
    pub torque_unlimited: [f32; 3],
    /// Measured or desired pitch within the singularity margin.
    pub near_singularity: bool,
}

/// The result of an inner tick: the command to apply.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct KestrelInnerOutput {
    /// Hover-relative thrust `U_z`, N.
    pub thrust: f32,
    /// Total thrust `m g + U_z`, N (`m`, `g` of the configured vehicle).
    pub total_thrust: f32,
    /// Body torques τ_φ, τ_θ, τ_ψ, N m.
    pub torque: [f32; 3],
    /// `true` when rotor allocation is on and `rotor_thrusts` holds its result.
    pub rotors_valid: bool,
    /// Rotor thrusts f0…f3, N (0 without allocation).
    pub rotor_thrusts: [f32; 4],
    /// `KESTREL_ROTOR_LIMIT_…` bits: what the allocation gave up.
    pub rotor_limits: u32,
    /// Attitude-law diagnostics.
    pub attitude: KestrelAttitudeDiagnostics,
    /// Faults (input, attitude; mpc and flatness are always 0).
    pub faults: KestrelFaults,
}
