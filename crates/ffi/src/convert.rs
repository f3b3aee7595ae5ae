//! Between the C structs of [`crate::abi`] and the cascade's types: settings in, ticks in
//! and out, and every Rust error or fault as its integer code.

use kestrel::kestrel_asmc::{AdaptiveEstimates, AsmcError, AsmcSettings, Safeguard, Setting};
use kestrel::kestrel_mpc::{
    EstimatorError, FlatnessError, MpcDiagnostics, MpcError, MpcSettingsError, Saturation, Weight,
};
use kestrel::kestrel_qp::{SolverKind, Status};
use kestrel::{
    CascadeError, CascadeSettings, ControllerKind, Faults, InnerOutput, InputBounds, InputFault,
    OuterOutput, Reference, ReferencePreview, Setpoint, State, Vehicle,
};
use nalgebra::Vector3;

use crate::abi::*;

/// The paper configuration with MPC–ASMC: the defaults of the C settings, and the values
/// of the settings the C struct does not carry.
pub(crate) fn paper() -> CascadeSettings<f32> {
    CascadeSettings::paper(ControllerKind::Asmc)
}

/// Bounds of the adaptive estimates a C caller gets when it turns `upper_bound_enabled` on
/// without choosing them: those of `Adaptation::flight`.
fn default_upper_bound() -> AdaptiveEstimates<f32> {
    AdaptiveEstimates::uniform(50.0, 200.0, 20.0)
}

/// Default dead-zone width with `dead_zone_enabled` (rad/s): the flight preset's.
const DEFAULT_DEAD_ZONE: [f32; 3] = [0.15, 0.15, 0.1];

fn arr(v: &Vector3<f32>) -> [f32; 3] {
    [v.x, v.y, v.z]
}

/// The C settings of the paper configuration (`kestrel_settings_default`).
pub(crate) fn default_settings() -> KestrelSettings {
    c_settings(&paper(), &InputBounds::default())
}

/// The C settings of the flight preset with MPC–ASMC (`kestrel_settings_flight`).
pub(crate) fn flight_settings() -> KestrelSettings {
    c_settings(
        &CascadeSettings::flight(ControllerKind::Asmc),
        &InputBounds::default(),
    )
}

/// `s` and `bounds` as C settings. Exact for every setting the C struct carries; the QP
/// caps and the adaptation's initial estimates are not carried (see [`settings`]).
fn c_settings(s: &CascadeSettings<f32>, bounds: &InputBounds<f32>) -> KestrelSettings {
    let a = &s.attitude;
    let (leakage, dead_zone) = match a.adaptation.safeguard {
        Safeguard::Plain => (None, None),
        Safeguard::Leakage { sigma } => (Some(sigma), None),
        Safeguard::DeadZone { width } => (None, Some(width)),
        Safeguard::DeadZoneLeakage { width, sigma } => (Some(sigma), Some(width)),
    };
    let upper = a.adaptation.upper_bound;
    let bound = upper.unwrap_or_else(default_upper_bound);
    KestrelSettings {
        vehicle: KestrelVehicle {
            mass: s.vehicle.mass,
            gravity: s.vehicle.gravity,
            inertia: arr(&s.vehicle.inertia),
            roll_arm: s.vehicle.roll_arm,
            pitch_arm: s.vehicle.pitch_arm,
            yaw_torque_ratio: s.vehicle.yaw_torque_ratio,
        },
        mpc: KestrelMpcSettings {
            sample_time: s.mpc.sample_time,
            position_weight: s.mpc.position_weight,
            velocity_weight: s.mpc.velocity_weight,
            acceleration_weight: s.mpc.acceleration_weight,
            acceleration_increment_weight: s.mpc.acceleration_increment_weight,
            acceleration_min: s.mpc.acceleration_min,
            acceleration_max: s.mpc.acceleration_max,
            jerk_max: s.mpc.jerk_max,
            iteration_budget: s
                .mpc
                .iteration_budget
                .map_or(0, |b| u32::try_from(b).unwrap_or(u32::MAX)),
        },
        flatness: KestrelFlatnessSettings {
            max_tilt: s.flatness.max_tilt,
            min_thrust: s.flatness.min_thrust,
            max_thrust: s.flatness.max_thrust,
            min_vertical_acceleration: s.flatness.min_vertical_acceleration,
            rate_filter_time_constant: s.flatness.rate_filter_time_constant,
        },
        attitude: KestrelAttitudeSettings {
            lambda: arr(&a.lambda),
            k1: arr(&a.k1),
            k2: arr(&a.k2),
            boundary_layer: arr(&a.boundary_layer),
            adaptation_enabled: u8::from(a.adaptation.enabled),
            rho0: arr(&a.adaptation.rho0),
            rho1: arr(&a.adaptation.rho1),
            rho2: arr(&a.adaptation.rho2),
            leakage_enabled: u8::from(leakage.is_some()),
            leakage: leakage.map_or([0.2; 3], |s| arr(&s)),
            dead_zone_enabled: u8::from(dead_zone.is_some()),
            dead_zone: dead_zone.map_or(DEFAULT_DEAD_ZONE, |w| arr(&w)),
            upper_bound_enabled: u8::from(upper.is_some()),
            upper_bound_a0: arr(&bound.a0),
            upper_bound_a1: arr(&bound.a1),
            upper_bound_a2: arr(&bound.a2),
            torque_limit_enabled: u8::from(a.torque_limit.is_some()),
            torque_limit: a.torque_limit.map_or([0.0; 3], |t| arr(&t)),
            singularity_margin: a.singularity_margin,
        },
        inner_ticks_per_outer: s.inner_ticks_per_outer,
        estimator: KestrelEstimatorSettings {
            enabled: u8::from(s.estimator.enabled),
            position_std: s.estimator.position_std,
            velocity_std: s.estimator.velocity_std,
            acceleration_std: s.estimator.acceleration_std,
            disturbance_rate_std: s.estimator.disturbance_rate_std,
            disturbance_limit: s.estimator.disturbance_limit,
            thrust_scaling: u8::from(s.estimator.thrust_scaling),
        },
        rotors: KestrelRotorSettings {
            enabled: u8::from(s.rotors.enabled),
            thrust_min: s.rotors.thrust_min,
            thrust_max: s.rotors.thrust_max,
        },
        delays: KestrelDelaySettings {
            latency: s.delays.latency,
            motor_time_constant: s.delays.motor_time_constant,
        },
        torque_observer: KestrelTorqueObserverSettings {
            bandwidth: s.torque_observer.bandwidth,
            limit: s.torque_observer.limit,
        },
        input_bounds: KestrelInputBounds {
            position: bounds.position,
            velocity: bounds.velocity,
            angle: bounds.angle,
            yaw: bounds.yaw,
            rate: bounds.rate,
        },
    }
}

fn flag(x: u8) -> Option<bool> {
    match x {
        0 => Some(false),
        1 => Some(true),
        _ => None,
    }
}

/// The cascade's settings and input bounds for `c`; `None` when a flag is neither 0 nor 1.
pub(crate) fn settings(c: &KestrelSettings) -> Option<(CascadeSettings<f32>, InputBounds<f32>)> {
    let mut s = paper();
    let v = &c.vehicle;
    s.vehicle = Vehicle {
        mass: v.mass,
        gravity: v.gravity,
        inertia: Vector3::from(v.inertia),
        roll_arm: v.roll_arm,
        pitch_arm: v.pitch_arm,
        yaw_torque_ratio: v.yaw_torque_ratio,
    };
    let m = &c.mpc;
    s.mpc.sample_time = m.sample_time;
    s.mpc.position_weight = m.position_weight;
    s.mpc.velocity_weight = m.velocity_weight;
    s.mpc.acceleration_weight = m.acceleration_weight;
    s.mpc.acceleration_increment_weight = m.acceleration_increment_weight;
    s.mpc.acceleration_min = m.acceleration_min;
    s.mpc.acceleration_max = m.acceleration_max;
    s.mpc.jerk_max = m.jerk_max;
    s.mpc.iteration_budget = match m.iteration_budget {
        0 => None,
        n => Some(usize::try_from(n).unwrap_or(usize::MAX)),
    };
    let f = &c.flatness;
    // Mass, gravity and sample time of the flatness mapping come from the vehicle and the
    // MPC (the cascade overwrites them).
    s.flatness.max_tilt = f.max_tilt;
    s.flatness.min_thrust = f.min_thrust;
    s.flatness.max_thrust = f.max_thrust;
    s.flatness.min_vertical_acceleration = f.min_vertical_acceleration;
    s.flatness.rate_filter_time_constant = f.rate_filter_time_constant;
    let a = &c.attitude;
    let base = s.attitude;
    s.attitude = AsmcSettings {
        lambda: Vector3::from(a.lambda),
        k1: Vector3::from(a.k1),
        k2: Vector3::from(a.k2),
        boundary_layer: Vector3::from(a.boundary_layer),
        torque_limit: flag(a.torque_limit_enabled)?.then(|| Vector3::from(a.torque_limit)),
        singularity_margin: a.singularity_margin,
        ..base
    };
    s.attitude.adaptation.enabled = flag(a.adaptation_enabled)?;
    s.attitude.adaptation.rho0 = Vector3::from(a.rho0);
    s.attitude.adaptation.rho1 = Vector3::from(a.rho1);
    s.attitude.adaptation.rho2 = Vector3::from(a.rho2);
    let (sigma, width) = (Vector3::from(a.leakage), Vector3::from(a.dead_zone));
    s.attitude.adaptation.safeguard = match (flag(a.leakage_enabled)?, flag(a.dead_zone_enabled)?) {
        (false, false) => Safeguard::Plain,
        (true, false) => Safeguard::Leakage { sigma },
        (false, true) => Safeguard::DeadZone { width },
        (true, true) => Safeguard::DeadZoneLeakage { width, sigma },
    };
    s.attitude.adaptation.upper_bound = flag(a.upper_bound_enabled)?.then(|| AdaptiveEstimates {
        a0: Vector3::from(a.upper_bound_a0),
        a1: Vector3::from(a.upper_bound_a1),
        a2: Vector3::from(a.upper_bound_a2),
    });
    s.inner_ticks_per_outer = c.inner_ticks_per_outer;
    let e = &c.estimator;
    s.estimator.enabled = flag(e.enabled)?;
    s.estimator.position_std = e.position_std;
    s.estimator.velocity_std = e.velocity_std;
    s.estimator.acceleration_std = e.acceleration_std;
    s.estimator.disturbance_rate_std = e.disturbance_rate_std;
    s.estimator.disturbance_limit = e.disturbance_limit;
    s.estimator.thrust_scaling = flag(e.thrust_scaling)?;
    s.rotors.enabled = flag(c.rotors.enabled)?;
    s.rotors.thrust_min = c.rotors.thrust_min;
    s.rotors.thrust_max = c.rotors.thrust_max;
    s.delays.latency = c.delays.latency;
    s.delays.motor_time_constant = c.delays.motor_time_constant;
    s.torque_observer.bandwidth = c.torque_observer.bandwidth;
    s.torque_observer.limit = c.torque_observer.limit;
    let b = &c.input_bounds;
    let bounds = InputBounds {
        position: b.position,
        velocity: b.velocity,
        angle: b.angle,
        yaw: b.yaw,
        rate: b.rate,
    };
    Some((s, bounds))
}

/// The `KESTREL_SETTINGS_…` code of a rejected configuration.
pub(crate) fn settings_error(e: &CascadeError) -> KestrelSettingsError {
    match e {
        CascadeError::ZeroInnerTicks => KESTREL_SETTINGS_ZERO_INNER_TICKS,
        CascadeError::Mpc(e) => match e {
            MpcSettingsError::InvalidSampleTime => KESTREL_SETTINGS_MPC_SAMPLE_TIME,
            MpcSettingsError::InvalidWeight(w) => match w {
                Weight::Position => KESTREL_SETTINGS_MPC_POSITION_WEIGHT,
                Weight::Velocity => KESTREL_SETTINGS_MPC_VELOCITY_WEIGHT,
                Weight::Acceleration => KESTREL_SETTINGS_MPC_ACCELERATION_WEIGHT,
                Weight::AccelerationIncrement => KESTREL_SETTINGS_MPC_ACCELERATION_INCREMENT_WEIGHT,
                _ => KESTREL_SETTINGS_UNKNOWN,
            },
            MpcSettingsError::InvalidAccelerationLimits => KESTREL_SETTINGS_MPC_ACCELERATION_LIMITS,
            MpcSettingsError::InvalidRateLimit => KESTREL_SETTINGS_MPC_JERK_LIMIT,
            MpcSettingsError::InvalidIterationBudget => KESTREL_SETTINGS_MPC_ITERATION_BUDGET,
            MpcSettingsError::HessianNotPositiveDefinite => KESTREL_SETTINGS_MPC_HESSIAN,
            MpcSettingsError::Solver(_) => KESTREL_SETTINGS_QP_SOLVER,
            _ => KESTREL_SETTINGS_UNKNOWN,
        },
        CascadeError::Flatness(e) => match e {
            FlatnessError::InvalidMass => KESTREL_SETTINGS_MASS,
            FlatnessError::InvalidGravity => KESTREL_SETTINGS_GRAVITY,
            FlatnessError::InvalidTiltLimit => KESTREL_SETTINGS_FLATNESS_TILT,
            FlatnessError::InvalidThrustLimits => KESTREL_SETTINGS_FLATNESS_THRUST,
            FlatnessError::InvalidVerticalFloor => KESTREL_SETTINGS_FLATNESS_VERTICAL_FLOOR,
            FlatnessError::InvalidSampleTime => KESTREL_SETTINGS_MPC_SAMPLE_TIME,
            FlatnessError::InvalidFilterTimeConstant => KESTREL_SETTINGS_FLATNESS_FILTER,
            _ => KESTREL_SETTINGS_UNKNOWN,
        },
        CascadeError::InconsistentLimits => KESTREL_SETTINGS_INCONSISTENT_LIMITS,
        CascadeError::Attitude(e) => match e {
            AsmcError::InvalidSetting(s) => match s {
                Setting::Lambda => KESTREL_SETTINGS_ATTITUDE_LAMBDA,
                Setting::K1 => KESTREL_SETTINGS_ATTITUDE_K1,
                Setting::K2 => KESTREL_SETTINGS_ATTITUDE_K2,
                Setting::BoundaryLayer => KESTREL_SETTINGS_ATTITUDE_BOUNDARY_LAYER,
                Setting::Rho0 => KESTREL_SETTINGS_ATTITUDE_RHO0,
                Setting::Rho1 => KESTREL_SETTINGS_ATTITUDE_RHO1,
                Setting::Rho2 => KESTREL_SETTINGS_ATTITUDE_RHO2,
                Setting::Leakage => KESTREL_SETTINGS_ATTITUDE_LEAKAGE,
                Setting::TorqueLimit => KESTREL_SETTINGS_ATTITUDE_TORQUE_LIMIT,
                Setting::DeadZone => KESTREL_SETTINGS_ATTITUDE_DEAD_ZONE,
                Setting::UpperBound => KESTREL_SETTINGS_ATTITUDE_UPPER_BOUND,
                Setting::SingularityMargin => KESTREL_SETTINGS_ATTITUDE_SINGULARITY_MARGIN,
                _ => KESTREL_SETTINGS_ATTITUDE_OTHER,
            },
            AsmcError::InvalidInertia => KESTREL_SETTINGS_INERTIA,
            _ => KESTREL_SETTINGS_UNKNOWN,
        },
        CascadeError::Estimator(e) => match e {
            EstimatorError::InvalidSetting(_) => KESTREL_SETTINGS_ESTIMATOR,
            EstimatorError::InvalidSampleTime => KESTREL_SETTINGS_MPC_SAMPLE_TIME,
            EstimatorError::Gain => KESTREL_SETTINGS_ESTIMATOR_GAIN,
            _ => KESTREL_SETTINGS_UNKNOWN,
        },
        CascadeError::InvalidRotorLimits => KESTREL_SETTINGS_ROTORS,
        CascadeError::InvalidDelays => KESTREL_SETTINGS_DELAYS,
        CascadeError::InvalidTorqueObserver => KESTREL_SETTINGS_TORQUE_OBSERVER,
        CascadeError::InvalidInputBounds(_) => KESTREL_SETTINGS_INPUT_BOUNDS,
        _ => KESTREL_SETTINGS_UNKNOWN,
    }
}

pub(crate) fn state(c: &KestrelState) -> State<f32> {
    State {
        position: Vector3::from(c.position),
        velocity: Vector3::from(c.velocity),
        attitude: Vector3::from(c.attitude),
        body_rate: Vector3::from(c.body_rate),
    }
}

pub(crate) fn reference(c: &KestrelReference) -> Reference<f32, KESTREL_HORIZON> {
    Reference {
        preview: ReferencePreview {
            position: c.position.map(Vector3::from),
            velocity: c.velocity.map(Vector3::from),
        },
        yaw: c.yaw,
        yaw_rate: c.yaw_rate,
    }
}

/// The bit mask of the flags that are set.
fn bits(flags: &[(bool, u32)]) -> u32 {
    flags
        .iter()
        .filter(|(set, _)| *set)
        .fold(0, |mask, (_, bit)| mask | bit)
}

fn saturation_bits(s: &Saturation) -> u32 {
    bits(&[
        (s.vertical_floor, KESTREL_SATURATION_VERTICAL_FLOOR),
        (s.tilt, KESTREL_SATURATION_TILT),
        (s.max_thrust, KESTREL_SATURATION_MAX_THRUST),
        (s.min_thrust, KESTREL_SATURATION_MIN_THRUST),
    ])
}

pub(crate) fn setpoint_out(s: &Setpoint<f32>) -> KestrelSetpoint {
    KestrelSetpoint {
        hover_relative_thrust: s.hover_relative_thrust,
        total_thrust: s.total_thrust,
        roll: s.roll,
        pitch: s.pitch,
        yaw: s.yaw,
        roll_rate: s.roll_rate,
        pitch_rate: s.pitch_rate,
        yaw_rate: s.yaw_rate,
        achieved_acceleration: arr(&s.achieved_acceleration),
        saturation: saturation_bits(&s.saturation),
    }
}

pub(crate) fn setpoint_in(c: &KestrelSetpoint) -> Setpoint<f32> {
    let bit = |b: u32| c.saturation & b != 0;
    Setpoint {
        hover_relative_thrust: c.hover_relative_thrust,
        total_thrust: c.total_thrust,
        roll: c.roll,
        pitch: c.pitch,
        yaw: c.yaw,
        roll_rate: c.roll_rate,
        pitch_rate: c.pitch_rate,
        yaw_rate: c.yaw_rate,
        achieved_acceleration: Vector3::from(c.achieved_acceleration),
        saturation: Saturation {
            vertical_floor: bit(KESTREL_SATURATION_VERTICAL_FLOOR),
            tilt: bit(KESTREL_SATURATION_TILT),
            max_thrust: bit(KESTREL_SATURATION_MAX_THRUST),
            min_thrust: bit(KESTREL_SATURATION_MIN_THRUST),
        },
    }
}

fn input_fault(f: Option<InputFault>) -> KestrelFault {
    match f {
        None => KESTREL_FAULT_NONE,
        Some(InputFault::Position) => KESTREL_INPUT_FAULT_POSITION,
        Some(InputFault::Velocity) => KESTREL_INPUT_FAULT_VELOCITY,
        Some(InputFault::Attitude) => KESTREL_INPUT_FAULT_ATTITUDE,
        Some(InputFault::BodyRate) => KESTREL_INPUT_FAULT_BODY_RATE,
        Some(InputFault::Reference) => KESTREL_INPUT_FAULT_REFERENCE,
        Some(InputFault::StaleMeasurement) => KESTREL_INPUT_FAULT_STALE_MEASUREMENT,
        Some(InputFault::StaleSetpoint) => KESTREL_INPUT_FAULT_STALE_SETPOINT,
        Some(InputFault::TimeStep) => KESTREL_INPUT_FAULT_TIME_STEP,
        Some(_) => KESTREL_FAULT_UNKNOWN,
    }
}

fn mpc_fault(f: Option<MpcError>) -> KestrelFault {
    match f {
        None => KESTREL_FAULT_NONE,
        Some(MpcError::NonFiniteState) => KESTREL_MPC_FAULT_NON_FINITE_STATE,
        Some(MpcError::NonFiniteReference) => KESTREL_MPC_FAULT_NON_FINITE_REFERENCE,
        Some(MpcError::NonFiniteLastAcceleration) => KESTREL_MPC_FAULT_NON_FINITE_LAST_ACCELERATION,
        Some(MpcError::InputOverflow) => KESTREL_MPC_FAULT_INPUT_OVERFLOW,
        Some(MpcError::SolverFailure) => KESTREL_MPC_FAULT_SOLVER_FAILURE,
        Some(MpcError::BudgetExhausted) => KESTREL_MPC_FAULT_BUDGET_EXHAUSTED,
        Some(MpcError::NotConfigured) => KESTREL_MPC_FAULT_NOT_CONFIGURED,
        Some(_) => KESTREL_FAULT_UNKNOWN,
    }
}

fn flatness_fault(f: Option<FlatnessError>) -> KestrelFault {
    match f {
        None => KESTREL_FAULT_NONE,
        Some(FlatnessError::NonFiniteInput) => KESTREL_FLATNESS_FAULT_NON_FINITE_INPUT,
        Some(_) => KESTREL_FAULT_UNKNOWN,
    }
}

fn attitude_fault(f: Option<AsmcError>) -> KestrelFault {
    match f {
        None => KESTREL_FAULT_NONE,
        Some(AsmcError::NonFiniteAttitude) => KESTREL_ATTITUDE_FAULT_NON_FINITE_ATTITUDE,
        Some(AsmcError::NonFiniteBodyRate) => KESTREL_ATTITUDE_FAULT_NON_FINITE_BODY_RATE,
        Some(AsmcError::NonFiniteReference) => KESTREL_ATTITUDE_FAULT_NON_FINITE_REFERENCE,
        Some(AsmcError::NonFiniteTorque) => KESTREL_ATTITUDE_FAULT_NON_FINITE_TORQUE,
        Some(AsmcError::InvalidTimeStep) => KESTREL_ATTITUDE_FAULT_INVALID_TIME_STEP,
        Some(AsmcError::NearSingularity) => KESTREL_ATTITUDE_FAULT_NEAR_SINGULARITY,
        Some(AsmcError::RejectedInput) => KESTREL_ATTITUDE_FAULT_REJECTED_INPUT,
        Some(AsmcError::NotConfigured) => KESTREL_ATTITUDE_FAULT_NOT_CONFIGURED,
        Some(_) => KESTREL_FAULT_UNKNOWN,
    }
}

pub(crate) fn faults(f: &Faults) -> KestrelFaults {
    KestrelFaults {
        input: input_fault(f.input),
        mpc: mpc_fault(f.mpc),
        flatness: flatness_fault(f.flatness),
        attitude: attitude_fault(f.attitude),
    }
}

fn qp_status(s: Status) -> u32 {
    match s {
        Status::Optimal => KESTREL_QP_STATUS_OPTIMAL,
        Status::MaxIterations => KESTREL_QP_STATUS_MAX_ITERATIONS,
        Status::PrimalInfeasible => KESTREL_QP_STATUS_PRIMAL_INFEASIBLE,
        Status::NumericalError => KESTREL_QP_STATUS_NUMERICAL_ERROR,
        _ => KESTREL_QP_STATUS_UNKNOWN,
    }
}

fn qp_solver(s: SolverKind) -> u32 {
    match s {
        SolverKind::ActiveSet => KESTREL_QP_SOLVER_ACTIVE_SET,
        SolverKind::Admm => KESTREL_QP_SOLVER_ADMM,
        _ => KESTREL_QP_SOLVER_UNKNOWN,
    }
}

fn saturating_u32(x: usize) -> u32 {
    u32::try_from(x).unwrap_or(u32::MAX)
}

fn mpc_diagnostics(d: Option<&MpcDiagnostics<f32>>) -> KestrelMpcDiagnostics {
    match d {
        Some(d) => KestrelMpcDiagnostics {
            valid: true,
            budget_exhausted: d.budget_exhausted,
            warm_started: d.warm_started,
            status: qp_status(d.status),
            solver: qp_solver(d.solver),
            iterations: saturating_u32(d.iterations),
            active_constraints: saturating_u32(d.active_constraints),
            cost: d.cost,
        },
        None => KestrelMpcDiagnostics {
            valid: false,
            budget_exhausted: false,
            warm_started: false,
            status: 0,
            solver: 0,
            iterations: 0,
            active_constraints: 0,
            cost: 0.0,
        },
    }
}

pub(crate) fn outer_output(o: &OuterOutput<f32>) -> KestrelOuterOutput {
    KestrelOuterOutput {
        setpoint: setpoint_out(&o.decision.reference),
        acceleration: arr(&o.decision.acceleration),
        disturbance: arr(&o.decision.disturbance),
        mpc: mpc_diagnostics(o.decision.mpc.as_ref()),
        faults: faults(&o.faults),
    }
}

pub(crate) fn inner_output(o: &InnerOutput<f32>, hover_thrust: f32) -> KestrelInnerOutput {
    let d = &o.attitude;
    let (rotors_valid, rotor_thrusts, rotor_limits) = match &o.rotors {
        Some(a) => {
            let l = a.limits;
            let bits = bits(&[
                (l.roll_pitch, KESTREL_ROTOR_LIMIT_ROLL_PITCH),
                (l.thrust, KESTREL_ROTOR_LIMIT_THRUST),
                (l.yaw, KESTREL_ROTOR_LIMIT_YAW),
            ]);
            let t = &a.thrusts;
            (true, [t.x, t.y, t.z, t.w], bits)
        }
        None => (false, [0.0; 4], 0),
    };
    KestrelInnerOutput {
        thrust: o.command.thrust,
        total_thrust: hover_thrust + o.command.thrust,
        torque: arr(&o.command.torque),
        rotors_valid,
        rotor_thrusts,
        rotor_limits,
        attitude: KestrelAttitudeDiagnostics {
            attitude_error: arr(&d.attitude_error),
            body_rate_error: arr(&d.body_rate_error),
            sliding_surface: arr(&d.sliding_surface),
            effective_gain: arr(&d.effective_gain),
            torque_unlimited: arr(&d.torque_unlimited),
            near_singularity: d.near_singularity,
        },
        faults: faults(&o.faults),
    }
}
