//! Values at the edges of the attitude controller's contract: the singularity margin
//! exactly reached, the diagnostics of a fault tick, and the documented flight safeguards.

use core::f64::consts::FRAC_PI_2;

use kestrel_asmc::{
    Adaptation, AdaptiveEstimates, AsmcError, AsmcSettings, AttitudeController, AttitudeReference,
    Safeguard,
};
use nalgebra::Vector3;

fn inertia() -> Vector3<f64> {
    Vector3::new(0.01, 0.012, 0.02)
}

fn level() -> AttitudeReference<f64> {
    AttitudeReference::new(Vector3::zeros(), Vector3::zeros())
}

/// "Within the margin" is strict: a pitch exactly `singularity_margin` from π/2 is not
/// near the singularity, one a hair closer is.
#[test]
fn the_singularity_margin_is_strict() {
    let pitch = 1.0_f64;
    let settings = AsmcSettings {
        // The distance the controller computes for this pitch, bit for bit.
        singularity_margin: (pitch - FRAC_PI_2).abs(),
        ..AsmcSettings::asmc()
    };
    let mut c = AttitudeController::new(settings, inertia()).unwrap();
    let at = c.step(
        Vector3::new(0.0, pitch, 0.0),
        Vector3::zeros(),
        &level(),
        1e-3,
    );
    assert!(!at.diagnostics.near_singularity);
    assert_eq!(at.fault, None);
    let closer = c.step(
        Vector3::new(0.0, pitch + 1e-9, 0.0),
        Vector3::zeros(),
        &level(),
        1e-3,
    );
    assert!(closer.diagnostics.near_singularity);
    assert_eq!(closer.fault, Some(AsmcError::NearSingularity));
    // The desired pitch counts the same way.
    let reference =
        AttitudeReference::new(Vector3::new(0.0, -(pitch + 1e-9), 0.0), Vector3::zeros());
    let desired = c.step(Vector3::zeros(), Vector3::zeros(), &reference, 1e-3);
    assert_eq!(desired.fault, Some(AsmcError::NearSingularity));
}

/// On a fault tick the reported switching gain is still `K₂ + â₀`, the gain the next good
/// tick starts from.
#[test]
fn a_fault_tick_reports_the_gain_it_holds() {
    let settings = AsmcSettings::asmc();
    let mut c = AttitudeController::new(settings, inertia()).unwrap();
    let attitude = Vector3::new(0.2, -0.15, 0.1);
    for _ in 0..500 {
        c.step(attitude, Vector3::new(0.5, 0.3, -0.2), &level(), 1e-3);
    }
    let a0 = c.estimates().a0;
    assert!(a0.min() > 0.0, "the estimates grew: {a0:?}");
    let out = c.step(
        Vector3::new(f64::NAN, 0.0, 0.0),
        Vector3::zeros(),
        &level(),
        1e-3,
    );
    assert_eq!(out.fault, Some(AsmcError::NonFiniteAttitude));
    assert_eq!(out.diagnostics.effective_gain, settings.k2 + a0);
    assert_eq!(c.estimates().a0, a0, "frozen on a fault tick");
}

/// `Adaptation::flight` is the paper's law with the documented safeguards: leakage
/// σ = 0.2 /s and the projection bound â₀ ≤ 50, â₁ ≤ 200, â₂ ≤ 20.
#[test]
fn the_flight_safeguards_are_the_documented_ones() {
    let flight = Adaptation::<f64>::flight();
    let paper = Adaptation::<f64>::paper();
    assert_eq!(
        flight.upper_bound,
        Some(AdaptiveEstimates::uniform(50.0, 200.0, 20.0))
    );
    assert_eq!(
        flight.safeguard,
        Safeguard::Leakage {
            sigma: Vector3::repeat(0.2)
        }
    );
    assert_eq!(
        (flight.rho0, flight.rho1, flight.rho2),
        (paper.rho0, paper.rho1, paper.rho2)
    );
    assert_eq!(flight.initial, paper.initial);
    assert!(flight.enabled && flight.freeze_when_limited);
    // The bound holds in flight: a long, large error drives â₀ to 50 and no further.
    let settings = AsmcSettings {
        adaptation: flight,
        ..AsmcSettings::asmc()
    };
    let mut c = AttitudeController::new(settings, inertia()).unwrap();
    for _ in 0..20_000 {
        c.step(
            Vector3::new(0.5, 0.5, 0.5),
            Vector3::new(3.0, 3.0, 3.0),
            &level(),
            1e-2,
        );
    }
    let e = c.estimates();
    assert!(
        e.a0.max() <= 50.0 && e.a1.max() <= 200.0 && e.a2.max() <= 20.0,
        "{e:?}"
    );
    assert!(e.a0.max() > 49.0, "the bound is reached: {e:?}");
}

/// Each adaptation and limit setting broken alone is rejected, naming its field.
#[test]
fn each_adaptation_setting_broken_alone_is_named() {
    use kestrel_asmc::Setting;
    let base = AsmcSettings::<f64> {
        adaptation: Adaptation::flight(),
        ..AsmcSettings::asmc()
    };
    let with_adaptation = |f: &dyn Fn(&mut Adaptation<f64>)| {
        let mut s = base;
        f(&mut s.adaptation);
        s
    };
    let bound = AdaptiveEstimates::uniform(50.0, 200.0, 20.0);
    let cases: Vec<(AsmcSettings<f64>, Setting)> = vec![
        (
            with_adaptation(&|a| {
                a.upper_bound = Some(AdaptiveEstimates {
                    a1: Vector3::new(1.0, 0.0, 1.0),
                    ..bound
                })
            }),
            Setting::UpperBound,
        ),
        (
            with_adaptation(&|a| {
                a.upper_bound = Some(AdaptiveEstimates {
                    a2: Vector3::new(1.0, 1.0, f64::NAN),
                    ..bound
                })
            }),
            Setting::UpperBound,
        ),
        (
            with_adaptation(&|a| {
                a.initial = AdaptiveEstimates {
                    a1: Vector3::new(0.0, 201.0, 0.0),
                    ..AdaptiveEstimates::zeros()
                }
            }),
            Setting::InitialEstimates,
        ),
        (
            with_adaptation(&|a| {
                a.initial = AdaptiveEstimates {
                    a2: Vector3::new(0.0, 0.0, 21.0),
                    ..AdaptiveEstimates::zeros()
                }
            }),
            Setting::InitialEstimates,
        ),
        (
            with_adaptation(&|a| {
                a.initial = AdaptiveEstimates {
                    a2: Vector3::new(0.0, -1.0, 0.0),
                    ..AdaptiveEstimates::zeros()
                }
            }),
            Setting::InitialEstimates,
        ),
        (
            with_adaptation(&|a| {
                a.safeguard = Safeguard::DeadZoneLeakage {
                    width: Vector3::repeat(0.01),
                    sigma: Vector3::new(0.2, 0.0, 0.2),
                }
            }),
            Setting::Leakage,
        ),
        (
            with_adaptation(&|a| {
                a.safeguard = Safeguard::DeadZoneLeakage {
                    width: Vector3::repeat(10.0),
                    sigma: Vector3::repeat(0.2),
                }
            }),
            Setting::DeadZone,
        ),
        (
            with_adaptation(&|a| {
                a.safeguard = Safeguard::DeadZone {
                    width: Vector3::new(0.01, 0.0, 0.01),
                }
            }),
            Setting::DeadZone,
        ),
        (
            AsmcSettings {
                torque_limit: Some(Vector3::new(1.0, 1.0, 0.0)),
                ..base
            },
            Setting::TorqueLimit,
        ),
        (
            AsmcSettings {
                singularity_margin: FRAC_PI_2,
                ..base
            },
            Setting::SingularityMargin,
        ),
        (
            AsmcSettings {
                singularity_margin: -0.1,
                ..base
            },
            Setting::SingularityMargin,
        ),
    ];
    for (settings, setting) in cases {
        assert_eq!(
            settings.validate(),
            Err(AsmcError::InvalidSetting(setting)),
            "{settings:?}"
        );
        assert_eq!(
            AttitudeController::new(settings, inertia()).err(),
            Some(AsmcError::InvalidSetting(setting))
        );
    }
    // The limits themselves are accepted: a dead zone as wide as the boundary layer, a
    // zero singularity margin, initial estimates at the bound.
    let edge = AsmcSettings {
        singularity_margin: 0.0,
        adaptation: Adaptation {
            initial: bound,
            safeguard: Safeguard::DeadZoneLeakage {
                width: base.boundary_layer,
                sigma: Vector3::repeat(0.2),
            },
            ..Adaptation::flight()
        },
        ..base
    };
    assert_eq!(edge.validate(), Ok(()));
}

/// Inside the dead zone the plain dead zone holds the estimates and the dead zone with
/// leakage only forgets; outside both adapt. An update that would overflow is not
/// committed.
#[test]
fn dead_zone_holds_or_forgets_inside_and_adapts_outside() {
    let initial = AdaptiveEstimates::uniform(1.0, 1.0, 1.0);
    // As wide as it may be: the boundary layer.
    let width = AsmcSettings::<f64>::asmc().boundary_layer;
    let zone = width.min();
    let run = |safeguard: Safeguard<f64>, error: f64| {
        let settings = AsmcSettings {
            adaptation: Adaptation {
                initial,
                safeguard,
                ..Adaptation::paper()
            },
            ..AsmcSettings::asmc()
        };
        let mut c = AttitudeController::new(settings, inertia()).unwrap();
        let mut surface = 0.0_f64;
        for _ in 0..100 {
            let out = c.step(Vector3::repeat(error), Vector3::zeros(), &level(), 1e-3);
            surface = surface.max(out.diagnostics.sliding_surface.amax());
        }
        (c.estimates(), surface)
    };
    let small = 1e-3;
    let dead_zone = Safeguard::DeadZone { width };
    let forgetting = Safeguard::DeadZoneLeakage {
        width,
        sigma: Vector3::repeat(0.05),
    };
    let (held, surface) = run(dead_zone, small);
    assert!(surface < zone, "inside the zone: |s| = {surface}");
    assert_eq!(held, initial);
    let (forgot, _) = run(forgetting, small);
    // 0.1 s of σ = 0.05 /s: a factor e^(−0.005), nothing else.
    let decay = (-0.05_f64 * 0.1).exp();
    assert!((forgot.a0.amax() - decay).abs() < 1e-4, "{forgot:?}");
    assert!((forgot.a1.amax() - decay).abs() < 1e-4, "{forgot:?}");
    assert!((forgot.a2.amax() - decay).abs() < 1e-4, "{forgot:?}");
    let large = 0.5;
    for safeguard in [dead_zone, forgetting] {
        let (grown, surface) = run(safeguard, large);
        assert!(surface > width.max(), "outside the zone: |s| = {surface}");
        assert!(grown.a0.min() > 1.0, "{safeguard:?}: {grown:?}");
    }

    // ρ₀ so large that â₀ + dt ρ₀ |s| overflows: the estimate is kept.
    let settings = AsmcSettings {
        adaptation: Adaptation {
            rho0: Vector3::repeat(1e308),
            ..Adaptation::paper()
        },
        ..AsmcSettings::asmc()
    };
    let mut c = AttitudeController::new(settings, inertia()).unwrap();
    let out = c.step(Vector3::repeat(0.5), Vector3::repeat(2.0), &level(), 1.0);
    assert!(out.torque.iter().all(|x| x.is_finite()));
    assert!(c.estimates().a0.iter().all(|x| x.is_finite()));
    assert_eq!(c.estimates().a0, Adaptation::<f64>::paper().initial.a0);
}

/// With `freeze_when_limited`, an axis whose torque the limit cuts does not adapt (the
/// error it sees is not the law's to remove); without it, it does.
#[test]
fn a_limited_torque_freezes_the_adaptation_when_asked() {
    let run = |freeze: bool| {
        let settings = AsmcSettings {
            torque_limit: Some(Vector3::repeat(1e-6)),
            adaptation: Adaptation {
                freeze_when_limited: freeze,
                ..Adaptation::paper()
            },
            ..AsmcSettings::asmc()
        };
        let mut c = AttitudeController::new(settings, inertia()).unwrap();
        for _ in 0..100 {
            let out = c.step(Vector3::repeat(0.3), Vector3::repeat(1.0), &level(), 1e-3);
            assert!(out.torque.amax() <= 1e-6);
        }
        c.estimates()
    };
    assert_eq!(run(true), Adaptation::<f64>::paper().initial);
    let grown = run(false);
    assert!(grown.a0.min() > 0.0, "{grown:?}");
}

/// `hold_adaptation` holds the named axes for one step, the others adapt, and the step
/// after adapts them all again; without `freeze_when_limited` it holds nothing.
#[test]
fn a_held_axis_does_not_adapt_for_one_step() {
    let step = |c: &mut AttitudeController<f64>| {
        c.step(Vector3::repeat(0.3), Vector3::repeat(1.0), &level(), 1e-3);
        c.estimates()
    };
    for freeze in [true, false] {
        let settings = AsmcSettings {
            adaptation: Adaptation {
                freeze_when_limited: freeze,
                ..Adaptation::paper()
            },
            ..AsmcSettings::asmc()
        };
        let mut c = AttitudeController::new(settings, inertia()).unwrap();
        let before = step(&mut c);
        c.hold_adaptation([true, false, true]);
        let held = step(&mut c);
        let pairs = [
            ("a0", before.a0, held.a0),
            ("a1", before.a1, held.a1),
            ("a2", before.a2, held.a2),
        ];
        for (name, b, h) in pairs {
            assert_eq!(b[0] == h[0], freeze, "{name} roll, freeze {freeze}");
            assert_ne!(b[1], h[1], "{name} pitch adapts");
            assert_eq!(b[2] == h[2], freeze, "{name} yaw, freeze {freeze}");
        }
        let next = step(&mut c);
        assert!(
            (0..3).all(|i| next.a0[i] != held.a0[i]),
            "the hold lasts one step: {next:?}"
        );
    }
}

/// The remaining edges: the desired pitch exactly at the margin, a torque that overflows
/// from a finite but absurd body rate, and the first estimate of a bound or an initial
/// value invalid.
#[test]
fn more_edges_of_the_contract() {
    let pitch = 1.0_f64;
    let settings = AsmcSettings {
        singularity_margin: (pitch - FRAC_PI_2).abs(),
        ..AsmcSettings::asmc()
    };
    let mut c = AttitudeController::new(settings, inertia()).unwrap();
    let at_margin = AttitudeReference::new(Vector3::new(0.0, -pitch, 0.0), Vector3::zeros());
    let out = c.step(Vector3::zeros(), Vector3::zeros(), &at_margin, 1e-3);
    assert_eq!(
        out.fault, None,
        "a desired pitch exactly at the margin is not near"
    );
    assert!(!out.diagnostics.near_singularity);

    // ω = 1e200 rad/s: ω × Jω overflows; the fallback is zero torque, nothing adapts.
    let mut c = AttitudeController::new(AsmcSettings::asmc(), inertia()).unwrap();
    let before = c.estimates();
    let out = c.step(Vector3::zeros(), Vector3::repeat(1e200), &level(), 1e-3);
    assert_eq!(out.fault, Some(AsmcError::NonFiniteTorque));
    assert_eq!(out.torque, Vector3::zeros());
    assert_eq!(c.estimates(), before);

    let base = AsmcSettings::<f64>::asmc();
    let bad_bound = AsmcSettings {
        adaptation: Adaptation {
            upper_bound: Some(AdaptiveEstimates::uniform(0.0, 200.0, 20.0)),
            ..Adaptation::paper()
        },
        ..base
    };
    assert_eq!(
        bad_bound.validate(),
        Err(AsmcError::InvalidSetting(kestrel_asmc::Setting::UpperBound))
    );
    let bad_initial = AsmcSettings {
        adaptation: Adaptation {
            initial: AdaptiveEstimates {
                a0: Vector3::new(0.0, -1.0, 0.0),
                ..AdaptiveEstimates::zeros()
            },
            ..Adaptation::paper()
        },
        ..base
    };
    assert_eq!(
        bad_initial.validate(),
        Err(AsmcError::InvalidSetting(
            kestrel_asmc::Setting::InitialEstimates
        ))
    );
    let nan_margin = AsmcSettings {
        singularity_margin: f64::NAN,
        ..base
    };
    assert_eq!(
        nan_margin.validate(),
        Err(AsmcError::InvalidSetting(
            kestrel_asmc::Setting::SingularityMargin
        ))
    );
}

/// A NaN in any per-axis setting is rejected with that setting, whichever axis holds it.
#[test]
fn a_nan_in_any_setting_names_it() {
    use kestrel_asmc::Setting;
    let nan_at = |axis: usize| {
        let mut v = Vector3::repeat(0.1);
        v[axis] = f64::NAN;
        v
    };
    for axis in 0..3 {
        let base = AsmcSettings::<f64>::asmc();
        let a = Adaptation::<f64>::paper();
        let cases = [
            (
                AsmcSettings {
                    lambda: nan_at(axis),
                    ..base
                },
                Setting::Lambda,
            ),
            (
                AsmcSettings {
                    k1: nan_at(axis),
                    ..base
                },
                Setting::K1,
            ),
            (
                AsmcSettings {
                    k2: nan_at(axis),
                    ..base
                },
                Setting::K2,
            ),
            (
                AsmcSettings {
                    boundary_layer: nan_at(axis),
                    ..base
                },
                Setting::BoundaryLayer,
            ),
            (
                AsmcSettings {
                    adaptation: Adaptation {
                        rho0: nan_at(axis),
                        ..a
                    },
                    ..base
                },
                Setting::Rho0,
            ),
            (
                AsmcSettings {
                    adaptation: Adaptation {
                        rho1: nan_at(axis),
                        ..a
                    },
                    ..base
                },
                Setting::Rho1,
            ),
            (
                AsmcSettings {
                    adaptation: Adaptation {
                        rho2: nan_at(axis),
                        ..a
                    },
                    ..base
                },
                Setting::Rho2,
            ),
            (
                AsmcSettings {
                    adaptation: Adaptation {
                        safeguard: Safeguard::Leakage {
                            sigma: nan_at(axis),
                        },
                        ..a
                    },
                    ..base
                },
                Setting::Leakage,
            ),
            (
                AsmcSettings {
                    adaptation: Adaptation {
                        safeguard: Safeguard::DeadZone {
                            width: nan_at(axis) * 0.0,
                        },
                        ..a
                    },
                    ..base
                },
                Setting::DeadZone,
            ),
            (
                AsmcSettings {
                    adaptation: Adaptation {
                        safeguard: Safeguard::DeadZoneLeakage {
                            width: Vector3::repeat(0.01),
                            sigma: nan_at(axis),
                        },
                        ..a
                    },
                    ..base
                },
                Setting::Leakage,
            ),
            (
                AsmcSettings {
                    adaptation: Adaptation {
                        upper_bound: Some(AdaptiveEstimates {
                            a1: nan_at(axis),
                            ..AdaptiveEstimates::uniform(1.0, 1.0, 1.0)
                        }),
                        ..a
                    },
                    ..base
                },
                Setting::UpperBound,
            ),
            (
                AsmcSettings {
                    adaptation: Adaptation {
                        initial: AdaptiveEstimates {
                            a2: nan_at(axis),
                            ..AdaptiveEstimates::zeros()
                        },
                        ..a
                    },
                    ..base
                },
                Setting::InitialEstimates,
            ),
            (
                AsmcSettings {
                    torque_limit: Some(nan_at(axis)),
                    ..base
                },
                Setting::TorqueLimit,
            ),
        ];
        for (settings, setting) in cases {
            assert_eq!(
                settings.validate(),
                Err(AsmcError::InvalidSetting(setting)),
                "axis {axis}: {settings:?}"
            );
        }
    }
}
