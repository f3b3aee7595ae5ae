//! The attitude controller in closed loop with the QDrone2 plant (RK4 at 1 kHz), f32 and f64.
// Test helpers outside `#[test]` functions: failing loudly is their job.

use kestrel_asmc::{
    Adaptation, AsmcSettings, AttitudeController, AttitudeOutput, AttitudeReference,
};
use kestrel_plant::{GeneralizedInput, Quadrotor, State};
use nalgebra::{RealField, Vector3};

const DT: f64 = 1e-3;

fn to_f64<T: RealField + Copy>(x: T) -> f64 {
    nalgebra::convert_unchecked::<T, f64>(x)
}

fn v3<T: RealField + Copy>(v: [f64; 3]) -> Vector3<T> {
    Vector3::new(
        nalgebra::convert(v[0]),
        nalgebra::convert(v[1]),
        nalgebra::convert(v[2]),
    )
}

/// One logged tick: time, attitude error, sliding surface (all f64 for the checks).
struct Sample {
    t: f64,
    attitude_error: [f64; 3],
    surface: [f64; 3],
    effective_gain: [f64; 3],
}

/// Runs the controller against the plant from `start` (rad, at rest) towards a held level
/// attitude, with a constant body torque `disturbance` (N·m) added at the plant input as in
/// eq. (33). Returns the log and every controller output.
fn simulate<T: RealField + Copy>(
    settings: AsmcSettings<T>,
    start: [f64; 3],
    disturbance: [f64; 3],
    duration: f64,
) -> (Vec<Sample>, Vec<AttitudeOutput<T>>) {
    let plant = Quadrotor::<T>::qdrone2();
    let mut ctrl = AttitudeController::new(settings, plant.vehicle().inertia).unwrap();
    let mut state = State::hover_at(Vector3::zeros());
    state.attitude = v3(start);
    let reference = AttitudeReference::hold(Vector3::zeros());
    let d_tau = v3::<T>(disturbance);
    let dt: T = nalgebra::convert(DT);
    let steps = (duration / DT).round() as usize;
    let mut log = Vec::with_capacity(steps);
    let mut outputs = Vec::with_capacity(steps);
    for k in 0..steps {
        let out = ctrl.step(state.attitude, state.body_rate, &reference, dt);
        assert!(out.fault.is_none(), "fault {:?} at tick {k}", out.fault);
        let d = &out.diagnostics;
        log.push(Sample {
            t: k as f64 * DT,
            attitude_error: [0, 1, 2].map(|i| to_f64(d.attitude_error[i])),
            surface: [0, 1, 2].map(|i| to_f64(d.sliding_surface[i])),
            effective_gain: [0, 1, 2].map(|i| to_f64(d.effective_gain[i])),
        });
        // eq. (33): GF_plant = GF_ctrl + dGF (thrust hover-relative, zero here).
        let input = GeneralizedInput {
            thrust: T::zero(),
            torque: out.torque + d_tau,
        };
        plant.step(&mut state, &input, dt).unwrap();
        outputs.push(out);
    }
    (log, outputs)
}

/// From a tilted start, once |s_i| is small against λ_i|e_η,i| the attitude error decays
/// at the rate λ_i of eq. (30).
fn converges_at_lambda_rate<T: RealField + Copy>(start: [f64; 3], tolerance: f64) {
    let settings = AsmcSettings::<T>::asmc();
    let lambda = [0, 1, 2].map(|i| to_f64(settings.lambda[i]));
    let (log, _) = simulate(settings, start, [0.0; 3], 3.0);
    for i in (0..3).filter(|&i| start[i] != 0.0) {
        // "On the surface": |s_i| below 2 % of λ_i |e_η,i| (the reaching phase is over).
        let on = log
            .iter()
            .position(|x| x.surface[i].abs() < 0.02 * lambda[i] * x.attitude_error[i].abs())
            .unwrap_or_else(|| panic!("axis {i} never reached the surface"));
        let t1 = log[on].t;
        let e1 = log[on].attitude_error[i];
        assert!(t1 < 1.5, "axis {i} reached the surface late, t = {t1}");
        // Measure over 0.5 s (a decay by e^{-λ/2}: still far above the numerical floor).
        let later = on + (0.5 / DT) as usize;
        let e2 = log[later].attitude_error[i];
        assert!(
            e1.signum() == e2.signum(),
            "axis {i}: error changed sign, no overshoot expected"
        );
        let rate = (e1.abs() / e2.abs()).ln() / (log[later].t - t1);
        let rel = (rate - lambda[i]).abs() / lambda[i];
        eprintln!("start {start:?} axis {i}: on surface at t = {t1:.3} s, rate {rate:.4} /s");
        assert!(
            rel < tolerance,
            "axis {i}: decay rate {rate:.3} /s vs λ = {} /s (from t = {t1:.3} s, |e| = {e1:.3e})",
            lambda[i]
        );
        // And the error keeps decaying to a small value by the end.
        let last = log.last().unwrap().attitude_error[i].abs();
        assert!(
            last < 1e-3 * start[i].abs(),
            "axis {i}: final |e| = {last:e}"
        );
    }
}

/// Single-axis tilts: the Euler-rate map of eq. (3) is exact (no cross-coupling), so the
/// decay rate must match λ_i closely.
fn single_axis<T: RealField + Copy>() {
    converges_at_lambda_rate::<T>([0.3, 0.0, 0.0], 0.01);
    converges_at_lambda_rate::<T>([0.0, -0.3, 0.0], 0.01);
    converges_at_lambda_rate::<T>([0.0, 0.0, 0.5], 0.01);
}

/// A combined tilt: the body-rate surface and the Euler-angle errors differ by
/// T(η) − I (lumped into Δ̄ in eq. (23)), which shifts the rates by a few per cent.
fn combined<T: RealField + Copy>() {
    converges_at_lambda_rate::<T>([0.3, -0.25, 0.2], 0.12);
}

#[test]
fn tilted_start_converges_at_lambda_rate_f64() {
    single_axis::<f64>();
    combined::<f64>();
}

#[test]
fn tilted_start_converges_at_lambda_rate_f32() {
    single_axis::<f32>();
    combined::<f32>();
}

/// Ultimate bound of eq. (31) under a constant torque disturbance: max |e_η,i| over the last
/// second of the run, against φ_i/λ_i.
fn final_error_and_bound<T: RealField + Copy>(
    settings: AsmcSettings<T>,
    disturbance: [f64; 3],
    duration: f64,
) -> ([f64; 3], [f64; 3], [f64; 3]) {
    let bound = [0, 1, 2].map(|i| to_f64(settings.boundary_layer[i]) / to_f64(settings.lambda[i]));
    let (log, _) = simulate(settings, [0.0; 3], disturbance, duration);
    let tail = &log[log.len() - (1.0 / DT) as usize..];
    let worst = [0, 1, 2].map(|i| {
        tail.iter()
            .map(|x| x.attitude_error[i].abs())
            .fold(0.0, f64::max)
    });
    let gain = log.last().unwrap().effective_gain;
    eprintln!("d = {disturbance:?}: final max |e| {worst:.3?}, φ/λ {bound:.3?}, K_eff {gain:.3?}");
    (worst, bound, gain)
}

/// A disturbance within the fixed authority (|d_i/J_i| < K₁,i φ_i + K₂,i): both SMC and ASMC
/// end inside φ_i/λ_i.
fn bound_holds_within_nominal_authority<T: RealField + Copy>() {
    // |d/J| = 6.8, 7.1, 3.4 rad/s² against K₁φ + K₂ = 10, 10, 6 (defaults).
    let d = [0.12, -0.12, 0.1];
    for settings in [AsmcSettings::<T>::asmc(), AsmcSettings::<T>::smc()] {
        let (worst, bound, _) = final_error_and_bound(settings, d, 4.0);
        for i in 0..3 {
            assert!(
                worst[i] <= bound[i],
                "axis {i}: |e| = {} > φ/λ = {}",
                worst[i],
                bound[i]
            );
            // The disturbance is really felt (the bound is not met trivially at zero error).
            assert!(worst[i] > 0.05 * bound[i], "axis {i}: |e| = {}", worst[i]);
        }
    }
}

#[test]
fn ultimate_bound_eq31_nominal_authority_f64() {
    bound_holds_within_nominal_authority::<f64>();
}

#[test]
fn ultimate_bound_eq31_nominal_authority_f32() {
    bound_holds_within_nominal_authority::<f32>();
}

/// A disturbance beyond the fixed authority: the SMC baseline ends outside φ_i/λ_i, the
/// adaptive law raises K_eff until the boundary layer holds and ends inside it.
fn adaptation_restores_the_bound<T: RealField + Copy>() {
    // |d/J| = 16.9, 16.6 rad/s² on roll and pitch against K₁φ + K₂ = 10 (defaults).
    let d = [0.3, -0.28, 0.0];
    let fast = Adaptation {
        rho0: v3([20.0, 20.0, 20.0]),
        ..Adaptation::paper()
    };
    let asmc = AsmcSettings::<T> {
        adaptation: fast,
        ..AsmcSettings::default()
    };
    let smc = AsmcSettings::<T> {
        adaptation: Adaptation {
            enabled: false,
            ..fast
        },
        ..AsmcSettings::default()
    };
    let (worst_a, bound, gain) = final_error_and_bound(asmc, d, 6.0);
    let (worst_s, _, gain_s) = final_error_and_bound(smc, d, 6.0);
    for i in 0..2 {
        assert!(
            worst_a[i] <= bound[i],
            "ASMC axis {i}: |e| = {} > {}",
            worst_a[i],
            bound[i]
        );
        assert!(
            worst_s[i] > bound[i],
            "SMC axis {i}: |e| = {} <= {}",
            worst_s[i],
            bound[i]
        );
        assert!(
            gain[i] > gain_s[i],
            "axis {i}: K_eff {} vs fixed {}",
            gain[i],
            gain_s[i]
        );
    }
}

#[test]
fn adaptation_restores_the_ultimate_bound_f64() {
    adaptation_restores_the_bound::<f64>();
}

#[test]
fn adaptation_restores_the_ultimate_bound_f32() {
    adaptation_restores_the_bound::<f32>();
}

fn bits<T: RealField + Copy>(v: &Vector3<T>) -> [u64; 3] {
    [0, 1, 2].map(|i| to_f64(v[i]).to_bits())
}

/// SMC is ASMC with all ρ = 0: identical outputs, bit for bit, in closed loop under a
/// disturbance (so that s is far from zero and the adaptation would matter).
fn smc_is_asmc_with_zero_rho<T: RealField + Copy>() {
    let zero_rho = AsmcSettings::<T> {
        adaptation: Adaptation {
            rho0: Vector3::zeros(),
            rho1: Vector3::zeros(),
            rho2: Vector3::zeros(),
            ..Adaptation::paper()
        },
        ..AsmcSettings::default()
    };
    let (_, a) = simulate(zero_rho, [0.2, -0.3, 0.4], [0.1, -0.1, 0.02], 2.0);
    let (_, b) = simulate(
        AsmcSettings::<T>::smc(),
        [0.2, -0.3, 0.4],
        [0.1, -0.1, 0.02],
        2.0,
    );
    assert_eq!(a.len(), b.len());
    for (k, (x, y)) in a.iter().zip(&b).enumerate() {
        let (dx, dy) = (&x.diagnostics, &y.diagnostics);
        for (p, q) in [
            (&x.torque, &y.torque),
            (&dx.torque_unlimited, &dy.torque_unlimited),
            (&dx.sliding_surface, &dy.sliding_surface),
            (&dx.effective_gain, &dy.effective_gain),
            (&dx.attitude_error, &dy.attitude_error),
            (&dx.body_rate_error, &dy.body_rate_error),
        ] {
            assert_eq!(bits(p), bits(q), "tick {k}");
        }
        assert_eq!(x.fault, y.fault);
    }
    // And the paper's ASMC differs from it on the same run (the comparison is not vacuous).
    let (_, c) = simulate(
        AsmcSettings::<T>::asmc(),
        [0.2, -0.3, 0.4],
        [0.1, -0.1, 0.02],
        2.0,
    );
    assert!(
        c.iter()
            .zip(&b)
            .any(|(x, y)| bits(&x.torque) != bits(&y.torque))
    );
}

#[test]
fn smc_equals_asmc_with_zero_rho_bit_for_bit_f64() {
    smc_is_asmc_with_zero_rho::<f64>();
}

#[test]
fn smc_equals_asmc_with_zero_rho_bit_for_bit_f32() {
    smc_is_asmc_with_zero_rho::<f32>();
}
