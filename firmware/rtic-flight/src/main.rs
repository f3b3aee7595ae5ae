//! RTIC 2 flight template: the Kestrel cascade as two tasks.
//!
//! | task | priority | rate | does |
//! |---|---|---|---|
//! | `attitude` | 3 (highest) | 1 kHz | reads the state, `InnerLoop::tick_timed` with the latest setpoint and its age, writes the command |
//! | `mpc` | 2 | 50 Hz | `OuterLoop::tick_timed` on the latest state and the reference, publishes the setpoint with its time |
//! | `idle` | 0 | — | spins; reports when the flight is over (demo) |
//!
//! SysTick (the monotonic, priority 0 in hardware terms above every task) wakes both
//! tasks at their release times; the attitude task preempts the MPC task whenever it is
//! due, so an outer tick may last longer than an attitude period (its QP has the whole
//! 20 ms). Priority 1 is left for a firmware's own slow work (telemetry, logging).
//!
//! The setpoint is handed from the MPC task to the attitude task through the shared
//! resource `setpoint`: a [`Stamped`] `Setpoint<f32>` (a few dozen bytes, copied under
//! the resource's lock) with the time of the outer tick that computed it, from which the
//! attitude task computes `setpoint_age`. The attitude task publishes its measurement to
//! the MPC task the same way (`measurement`).
//!
//! The controller lives in a `static` with a `const` initializer
//! (`PaperFlightController::EMPTY`, all zero bytes in `.bss`), is configured in `init`
//! with `reinit`, and split there into its two halves, each owned by one task.
//!
//! What a board replaces: `vehicle.rs` (sensors and motors), the device crate
//! (`mps2-an386-pac`, dispatchers), `clock.rs`'s clock rate; `flight.rs` (the demo flight)
//! and `instrument.rs` (figures, exit) are the demonstration's. See docs/firmware.md.
#![no_std]
#![no_main]
#![deny(unsafe_code)]
#![deny(missing_docs)]

mod clock;
mod flight;
mod instrument;
mod vehicle;

/// A value with the time it refers to.
#[derive(Clone, Copy, Debug)]
pub struct Stamped<T> {
    /// The value.
    pub value: T,
    /// When it was measured or computed.
    pub at: clock::Timestamp,
}

/// The RTIC application.
#[rtic::app(device = mps2_an386_pac, peripherals = false, dispatchers = [TIMER0, TIMER1])]
mod app {
    use core::sync::atomic::Ordering;

    use kestrel::kestrel_mpc::MpcError;
    use kestrel::nalgebra::Vector3;
    use kestrel::{
        CascadeSettings, ControllerKind, InnerLoop, InnerTiming, OuterLoop, PAPER_HORIZON,
        PaperFlightController, Setpoint, State,
    };
    use static_cell::ConstStaticCell;

    use crate::Stamped;
    use crate::clock::{self, Mono, TICK_HZ, Timestamp};
    use crate::flight::{self, Outcome};
    use crate::instrument::{self, Stats};
    use crate::vehicle::SimulatedVehicle;

    /// The cascade, in `.bss` until `init` configures it.
    static CONTROLLER: ConstStaticCell<PaperFlightController<f32>> =
        ConstStaticCell::new(PaperFlightController::<f32>::EMPTY);

    /// The MPC's work budget: QP iterations per outer tick, summed over the axes
    /// (`MpcSettings::iteration_budget`; bounds the outer tick).
    const OUTER_ITERATION_BUDGET: usize = 4;
    /// Attitude period in monotonic ticks (1 ms).
    const INNER_TICKS: u32 = 1;
    /// Outer period in monotonic ticks (20 ms, `T_s`).
    const OUTER_TICKS: u32 = 20;

    /// What the tasks report at the end of the demo flight.
    #[derive(Clone, Copy, Debug, Default)]
    pub struct InnerSummary {
        /// Release latency: SysTick counts from the release instant to the task's start.
        pub latency: Stats,
        /// |start-to-start period − 1 ms|, counts.
        pub jitter: Stats,
        /// `InnerLoop::tick_timed` alone, counts.
        pub tick: Stats,
        /// The whole release (state, tick, plant step, bookkeeping), counts.
        pub task: Stats,
        /// Releases that found the MPC task inside its outer tick.
        pub preempted_outer: u32,
        /// Releases that started or finished after the next release.
        pub missed: u32,
        /// Failed plant-model steps.
        pub plant_failures: u32,
        /// The flight's checks.
        pub outcome: Outcome,
    }

    /// See [`InnerSummary`].
    #[derive(Clone, Copy, Debug, Default)]
    pub struct OuterSummary {
        /// `OuterLoop::tick_timed` without the attitude task's preemptions, counts.
        pub tick: Stats,
        /// Release to publication, preemptions included, counts.
        pub response: Stats,
        /// Outer ticks that finished after their next release.
        pub missed: u32,
        /// Outer ticks whose faults were other than a spent work budget.
        pub faults: u32,
        /// Outer ticks that spent the work budget.
        pub budget_exhausted: u32,
    }

    /// The two summaries.
    #[derive(Clone, Copy, Debug, Default)]
    pub struct Summary {
        inner: Option<InnerSummary>,
        outer: Option<OuterSummary>,
    }

    #[shared]
    struct Shared {
        /// The latest setpoint and the time of the outer tick that computed it.
        setpoint: Stamped<Setpoint<f32>>,
        /// The latest measured state and the time it was sampled.
        measurement: Stamped<State<f32>>,
        /// The tasks' figures (demo).
        summary: Summary,
    }

    #[local]
    struct Local {
        outer: &'static mut OuterLoop<f32, PAPER_HORIZON>,
        inner: &'static mut InnerLoop<f32>,
        vehicle: SimulatedVehicle,
        /// The age limit of the setpoint in the cascade (two outer periods), s.
        setpoint_age_limit: f32,
        sample_time: f32,
    }

    #[init]
    fn init(cx: init::Context) -> (Shared, Local) {
        let mut core = cx.core;
        let mut passed = true;
        let calibration = clock::calibrate(&mut core.SYST);
        instrument::figure("calibration_instructions", calibration.measured);
        if !calibration.is_exact() {
            instrument::failed(format_args!(
                "SysTick calibration: {} instructions measured as {}",
                calibration.instructions, calibration.measured
            ));
            passed = false;
        }
        // The NVIC must hold the priorities RTIC computes from NVIC_PRIO_BITS.
        let bits =
            instrument::nvic_priority_bits(&mut core.NVIC, mps2_an386_pac::Interrupt::UART4TX);
        instrument::figure("nvic_prio_bits", u64::from(bits));
        if bits < mps2_an386_pac::NVIC_PRIO_BITS {
            instrument::failed(format_args!(
                "the NVIC implements {bits} priority bits, the device crate declares {}",
                mps2_an386_pac::NVIC_PRIO_BITS
            ));
            passed = false;
        }

        let mut settings = CascadeSettings::<f32>::paper(ControllerKind::Asmc);
        settings.mpc.iteration_budget = Some(OUTER_ITERATION_BUDGET);
        let controller = CONTROLLER.take();
        if controller.reinit(&settings).is_err() {
            instrument::failed(format_args!("the cascade settings were rejected"));
            passed = false;
        }
        if !passed {
            // Do not arm: the controller is unconfigured or the timing is not trusted.
            instrument::exit(false);
        }
        let dt = controller.inner_period();
        let (outer, inner) = controller.split_mut();
        let hover = Stamped {
            value: *outer.setpoint(),
            at: Timestamp::default(),
        };
        let vehicle = SimulatedVehicle::hovering_at(Vector3::from(flight::START), dt);
        let measurement = Stamped {
            value: vehicle.sample(),
            at: Timestamp::default(),
        };

        Mono::start(core.SYST, clock::SYSCLK_HZ);
        if attitude::spawn().is_err() || mpc::spawn().is_err() {
            instrument::failed(format_args!("the tasks could not be spawned"));
            instrument::exit(false);
        }
        (
            Shared {
                setpoint: hover,
                measurement,
                summary: Summary::default(),
            },
            Local {
                outer,
                inner,
                vehicle,
                setpoint_age_limit: 2.0 * settings.mpc.sample_time,
                sample_time: settings.mpc.sample_time,
            },
        )
    }

    /// Spins, so that QEMU's virtual time is executed instructions only: under `-icount`
    /// with QEMU's default `sleep=on`, a `wfi` here lets the clock run on while the core
    /// sleeps and the attitude task misses periods. (A board may sleep here:
    /// `cortex_m::asm::wfi()`.) Reports the demo flight once both tasks are done.
    #[idle(shared = [summary])]
    fn idle(mut cx: idle::Context) -> ! {
        loop {
            if instrument::INNER_DONE.load(Ordering::Acquire)
                && instrument::OUTER_DONE.load(Ordering::Acquire)
            {
                let summary = cx.shared.summary.lock(|s| *s);
                report(&summary);
            }
            cortex_m::asm::nop();
        }
    }

    /// The attitude loop, every millisecond.
    #[task(priority = 3, local = [inner, vehicle, setpoint_age_limit], shared = [setpoint, measurement, summary])]
    async fn attitude(mut cx: attitude::Context) {
        let mut s = InnerSummary::default();
        let limit = *cx.local.setpoint_age_limit;
        let period = cx.local.inner.period();
        let mut release_tick = clock::tick();
        let mut previous_start: Option<Timestamp> = None;
        loop {
            clock::until_tick(release_tick).await;
            let start = Timestamp::now();
            let release = Timestamp::at_tick(release_tick);
            let next_release = Timestamp::at_tick(release_tick + INNER_TICKS);
            if instrument::OUTER_RUNNING.load(Ordering::Relaxed) {
                s.preempted_outer += 1;
            }
            s.latency.record(start.counts_since(release));
            // The measured period is the adaptation's dt.
            let dt = match previous_start {
                Some(p) => {
                    let counts = start.counts_since(p);
                    s.jitter
                        .record(counts.abs_diff(u64::from(clock::COUNTS_PER_TICK * INNER_TICKS)));
                    start.seconds_since(p)
                }
                None => period,
            };
            previous_start = Some(start);

            // Sensors: the state at this release (a board: the estimator's output and the
            // time of its IMU sample), also handed to the MPC task.
            let measured = Stamped {
                value: cx.local.vehicle.sample(),
                at: release,
            };
            cx.shared.measurement.lock(|m| *m = measured);
            let setpoint = cx.shared.setpoint.lock(|sp| *sp);
            let timing = InnerTiming {
                dt,
                measurement_age: start.seconds_since(measured.at),
                setpoint_age: start.seconds_since(setpoint.at),
            };
            let before = Timestamp::now();
            let out = cx
                .local
                .inner
                .tick_timed(&measured.value, &setpoint.value, &timing);
            let after = Timestamp::now();
            s.tick.record(after.counts_since(before));
            // Motors: a board writes `out.command` (or `out.rotors`) to its ESCs.
            cx.local.vehicle.actuate(&out.command);

            let age_us = start.counts_since(setpoint.at) / u64::from(clock::SYSCLK_HZ / 1_000_000);
            s.outcome
                .observe(release_tick, &out, timing.setpoint_age, limit, age_us);
            if release_tick == flight::STOP_PUBLISHING_AT {
                s.outcome.at_stop(&measured.value);
            }
            let end = Timestamp::now();
            if start >= next_release || end > next_release {
                s.missed += 1;
            }
            s.task.record(end.counts_since(start));
            instrument::add_inner_busy(end.counts_since(start));
            release_tick += INNER_TICKS;
            if release_tick >= flight::END_AT {
                s.outcome.at_end(&cx.local.vehicle.sample());
                s.plant_failures = cx.local.vehicle.failed_steps();
                cx.shared.summary.lock(|sum| sum.inner = Some(s));
                instrument::INNER_DONE.store(true, Ordering::Release);
                return;
            }
        }
    }

    /// The MPC loop, every 20 ms, preempted by the attitude loop.
    #[task(priority = 2, local = [outer, sample_time], shared = [setpoint, measurement, summary])]
    async fn mpc(mut cx: mpc::Context) {
        let mut s = OuterSummary::default();
        let sample_time = *cx.local.sample_time;
        let mut release_tick = clock::tick();
        loop {
            clock::until_tick(release_tick).await;
            let start = Timestamp::now();
            let release = Timestamp::at_tick(release_tick);
            let measured = cx.shared.measurement.lock(|m| *m);
            let t = release_tick as f32 / TICK_HZ as f32;
            let reference = flight::reference(t, sample_time);

            let busy_before = instrument::inner_busy();
            instrument::OUTER_RUNNING.store(true, Ordering::Relaxed);
            let before = Timestamp::now();
            let out = cx.local.outer.tick_timed(
                &measured.value,
                &reference,
                start.seconds_since(measured.at),
            );
            let after = Timestamp::now();
            instrument::OUTER_RUNNING.store(false, Ordering::Relaxed);
            let preempted = instrument::inner_busy().wrapping_sub(busy_before);
            s.tick.record(
                after
                    .counts_since(before)
                    .saturating_sub(u64::from(preempted)),
            );

            if flight::publishing(release_tick) {
                let published = Stamped {
                    value: out.decision.reference,
                    at: start,
                };
                cx.shared.setpoint.lock(|sp| *sp = published);
            }
            let spent = out.faults.mpc == Some(MpcError::BudgetExhausted);
            s.budget_exhausted += u32::from(spent);
            let faults = kestrel::Faults {
                mpc: out.faults.mpc.filter(|_| !spent),
                ..out.faults
            };
            s.faults += u32::from(!faults.is_empty());
            let end = Timestamp::now();
            s.response.record(end.counts_since(release));
            if end > Timestamp::at_tick(release_tick + OUTER_TICKS) {
                s.missed += 1;
            }
            release_tick += OUTER_TICKS;
            if release_tick >= flight::END_AT {
                cx.shared.summary.lock(|sum| sum.outer = Some(s));
                instrument::OUTER_DONE.store(true, Ordering::Release);
                return;
            }
        }
    }

    /// Prints the figures, checks the flight and exits.
    fn report(summary: &Summary) -> ! {
        let (Some(i), Some(o)) = (summary.inner, summary.outer) else {
            instrument::failed(format_args!("a task ended without its summary"));
            instrument::exit(false)
        };
        let ins = clock::instructions;
        instrument::figure("inner_ticks", u64::from(i.task.count));
        instrument::figure("outer_ticks", u64::from(o.tick.count));
        instrument::figure("missed_deadlines", u64::from(i.missed + o.missed));
        instrument::figure(
            "inner_release_latency_instructions_worst",
            ins(i.latency.worst),
        );
        instrument::figure(
            "inner_period_jitter_instructions_worst",
            ins(i.jitter.worst),
        );
        instrument::figure("inner_tick_instructions_worst", ins(i.tick.worst));
        instrument::figure("inner_tick_instructions_mean", ins(i.tick.mean()));
        instrument::figure("inner_task_instructions_worst", ins(i.task.worst));
        instrument::figure("outer_tick_instructions_worst", ins(o.tick.worst));
        instrument::figure("outer_tick_instructions_mean", ins(o.tick.mean()));
        instrument::figure("outer_response_instructions_worst", ins(o.response.worst));
        instrument::figure(
            "inner_releases_preempting_outer",
            u64::from(i.preempted_outer),
        );
        instrument::figure("outer_budget_exhausted", u64::from(o.budget_exhausted));
        let stale_age = i.outcome.first_stale_age_us.unwrap_or(0);
        instrument::figure("stale_setpoint_detect_age_us", stale_age);
        instrument::figure("stale_setpoint_ticks", u64::from(i.outcome.stale_ticks));
        instrument::figure("miss_at_stop_um", u64::from(i.outcome.miss_at_stop_um));
        instrument::figure(
            "drift_after_stop_um",
            u64::from(i.outcome.drift_after_stop_um),
        );
        instrument::figure("tilt_at_end_urad", u64::from(i.outcome.tilt_at_end_urad));
        let stack = instrument::stack_high_water();
        instrument::figure("stack_bytes", stack.unwrap_or(0) as u64);

        let mut passed = true;
        let mut check = |ok: bool, what: core::fmt::Arguments<'_>| {
            if !ok {
                instrument::failed(what);
                passed = false;
            }
        };
        check(
            stack.is_some(),
            format_args!("the stack was used to its end"),
        );
        check(
            i.missed + o.missed == 0,
            format_args!("{} inner and {} outer deadlines missed", i.missed, o.missed),
        );
        check(
            i.preempted_outer > 0,
            format_args!("no attitude release preempted an outer tick"),
        );
        check(
            i.plant_failures == 0,
            format_args!("{} plant-model steps failed", i.plant_failures),
        );
        check(
            o.faults == 0,
            format_args!("{} outer ticks faulted", o.faults),
        );
        check(
            i.outcome.unexpected_faults == 0,
            format_args!(
                "{} attitude ticks with unexpected faults",
                i.outcome.unexpected_faults
            ),
        );
        check(
            i.outcome.miss_at_stop_um < 100_000,
            format_args!(
                "{} um from the goal when the setpoint stopped",
                i.outcome.miss_at_stop_um
            ),
        );
        if flight::DEMO_STALE_SETPOINT {
            // The fault is raised on the first release whose setpoint is older than the
            // limit: within one attitude period (plus the release latency) of it.
            let limit_us = 2 * OUTER_TICKS as u64 * 1_000;
            let latest_us = limit_us
                + INNER_TICKS as u64 * 1_000
                + clock::Timestamp(i.latency.worst).micros()
                + 1;
            check(
                i.outcome
                    .first_stale_age_us
                    .is_some_and(|a| a > limit_us && a <= latest_us),
                format_args!(
                    "StaleSetpoint first raised at age {stale_age} us, expected in ({limit_us}, {latest_us}]"
                ),
            );
            check(
                i.outcome.stale_missed == 0,
                format_args!(
                    "{} ticks with a stale setpoint and no fault",
                    i.outcome.stale_missed
                ),
            );
            check(
                i.outcome.stale_thrust_not_hover == 0,
                format_args!(
                    "{} stale ticks without hover thrust",
                    i.outcome.stale_thrust_not_hover
                ),
            );
            check(
                i.outcome.tilt_at_end_urad < 10_000,
                format_args!(
                    "tilt {} urad at the end: not level",
                    i.outcome.tilt_at_end_urad
                ),
            );
            check(
                i.outcome.drift_after_stop_um < 100_000,
                format_args!(
                    "drifted {} um after the stop",
                    i.outcome.drift_after_stop_um
                ),
            );
        }
        if passed {
            cortex_m_semihosting::hprintln!("rtic-flight: all checks passed");
        }
        instrument::exit(passed)
    }
}
