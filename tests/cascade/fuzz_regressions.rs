//! Inputs found by the fuzz targets in `fuzz/` (see `cargo xtask fuzz`), replayed as
//! ordinary tests on the stable toolchain. Each test names the target that found the input
//! and states the property it broke; the data is the decoded input, in full precision.

use kestrel::kestrel_qp::{
    ActiveSetSettings, ActiveSetSolver, Activity, Bounds, QpSolver, Status, WorkingSet,
};
use nalgebra::{SMatrix, SVector};

#[test]
fn qp_active_set_huge_cost_entry_on_degenerate_problem() {
    // Found by `qp_active_set` (second solve, warm started). The variables x₁…x₅ are
    // fixed at 0 (l = u = 0), x₀ ∈ [0, 1e30], and four rows are equalities A x = 0.
    let h = SMatrix::<f64, 6, 6>::from_row_slice(&[
        1.9682338376321582,
        0.1376922075765531,
        -0.9294117647058824,
        -0.9294117647058824,
        -0.9294117647058824,
        0.8568287264551049,
        0.1376922075765531,
        1.9902389423786144,
        0.7156847486076144,
        0.7156847486076144,
        0.7156847486076144,
        1.000414573899148,
        -0.9294117647058824,
        0.7156847486076144,
        3.2402676707732576,
        2.135840061514802,
        2.135840061514802,
        0.21393573558209422,
        -0.9294117647058824,
        0.7156847486076144,
        2.135840061514802,
        3.5123015039143572,
        2.4078738946559017,
        0.6978600568174167,
        -0.9294117647058824,
        0.7156847486076144,
        2.135840061514802,
        2.4078738946559017,
        3.784335337055457,
        0.9698938899585162,
        0.8568287264551049,
        1.000414573899148,
        0.21393573558209422,
        0.6978600568174167,
        0.9698938899585162,
        4.495101831766207,
    ]);
    // Debug of an SMatrix<f64, 4, 6> lists columns: a[(j, i)] with column i.
    let cols: [[f64; 4]; 6] = [
        [
            0.5215686274509803,
            0.9695040369088811,
            0.9294117647058824,
            1.0,
        ],
        [
            0.5215686274509803,
            0.9695040369088811,
            0.9294117647058824,
            0.0,
        ],
        [
            0.5215686274509803,
            0.9695040369088811,
            0.9294117647058824,
            0.0,
        ],
        [
            0.5220569161516746,
            0.9704116794348775,
            0.9294117647058824,
            0.0,
        ],
        [
            0.5215686274509803,
            0.9695040369088811,
            -0.9296864271000229,
            0.0,
        ],
        [-1.0, -1.8588235294117648, -0.9294117647058824, 0.0],
    ];
    let a = SMatrix::<f64, 4, 6>::from_fn(|j, i| cols[i][j]);
    let bounds = Bounds::new(
        SVector::<f64, 6>::repeat(-0.0),
        SVector::<f64, 6>::from_column_slice(&[1e30, -0.0, -0.0, -0.0, -0.0, -0.0]),
        SVector::<f64, 4>::repeat(-0.0),
        SVector::<f64, 4>::repeat(-0.0),
    );
    let mut warm = WorkingSet::<6, 4>::empty();
    warm.bounds[1] = Activity::Lower;
    let f = SVector::<f64, 6>::from_column_slice(&[
        92.94117647058823,
        -1e30,
        -62.35294117647059,
        -0.0,
        -0.0,
        -0.0,
    ]);
    // x = 0 satisfies every constraint, so the problem is feasible; x = 0 is in fact the
    // unique point of the equalities x₁ = … = x₅ = 0, A x = 0 with x₀ ≥ 0 pushed to 0, so
    // the answer must be x = 0, certified optimal.
    for w in [None, Some(&warm)] {
        let mut solver = ActiveSetSolver::new(&h, &a, ActiveSetSettings::default()).unwrap();
        let sol = solver.solve(&f, &bounds, w).unwrap();
        let cert = &sol.certificate;
        let warm = w.is_some();
        assert_eq!(cert.status, Status::Optimal, "warm {warm}: {cert:?}");
        assert_eq!(sol.x.amax(), 0.0, "warm {warm}: x = {}", sol.x);
        // Stationarity recomputed from x and the duals: at rounding level for duals that
        // balance |f| = 1e30 (measured 2.6e14, 2.6e-16 of |f|), and the certificate says
        // the same.
        let kkt = kestrel_oracle::kkt(
            &h,
            &a,
            &f,
            &bounds,
            &sol.x,
            &sol.bound_duals,
            &sol.row_duals,
        );
        assert!(
            kkt.stationarity <= 1e-15 * f.amax() && kkt.primal == 0.0,
            "warm {warm}: {kkt:?}"
        );
        assert!(
            (cert.residuals.stationarity - kkt.stationarity).abs() <= 1e-15 * f.amax(),
            "warm {warm}: certificate {:?} vs recomputed {kkt:?}",
            cert.residuals
        );
    }
}

/// Columns of a `SMatrix` as printed by `{:?}` (nalgebra prints column by column).
fn from_columns<const R: usize, const C: usize>(cols: [[f64; R]; C]) -> SMatrix<f64, R, C> {
    SMatrix::from_fn(|r, c| cols[c][r])
}

#[test]
fn qp_active_set_fully_fixed_degenerate_problem_certifies_its_optimum() {
    // Found by `qp_active_set` on an intermediate state of the solver (Optimal with a
    // stationarity residual of 10 on the warm second solve); kept as a regression test.
    let h = from_columns::<6, 6>([
        [
            0.8648062283737025,
            0.8638062283737025,
            0.8638062283737025,
            0.8638062283737025,
            0.8638062283737025,
            0.8638062283737025,
        ],
        [
            0.8638062283737025,
            1.7286124567474048,
            1.727612456747405,
            -0.05136689420561091,
            -0.06560553633217991,
            -0.06560553633217991,
        ],
        [
            0.8638062283737025,
            1.727612456747405,
            2.2340383140511952,
            -0.7067791845776378,
            -0.726355113343117,
            -0.7218856781902084,
        ],
        [
            0.8638062283737025,
            -0.05136689420561091,
            -0.7067791845776378,
            3.5481146311289207,
            3.569121125218227,
            2.9316061755067278,
        ],
        [
            0.8638062283737025,
            -0.06560553633217991,
            -0.726355113343117,
            3.569121125218227,
            4.45622491349481,
            2.844669978772008,
        ],
        [
            0.8638062283737025,
            -0.06560553633217991,
            -0.7218856781902084,
            2.9316061755067278,
            2.844669978772008,
            3.7931244752470157,
        ],
    ]);
    let a = from_columns::<4, 6>([
        [
            0.9922178988326849,
            -1.2373540856031129,
            -0.9907225146868086,
            0.0,
        ],
        [-0.12108033875028612, 0.15099430479447445, -1.0, 1.0],
        [0.994171053635462, -1.239789784533635, -1.0, 0.0],
        [-0.9999694819562066, 1.2470207657336223, -1.0, 0.0],
        [
            -0.42970931563286796,
            0.535872793612753,
            -0.6247196154726482,
            0.0,
        ],
        [
            0.9922178988326849,
            -1.2373540856031129,
            -0.6235294117647059,
            0.0,
        ],
    ]);
    let f1 =
        SVector::<f64, 6>::from_column_slice(&[-0.0, -0.0, -0.0, -0.0, -62.35294117647059, -0.0]);
    let f2 = SVector::<f64, 6>::from_column_slice(&[
        2.7058823529411757,
        2.7058823529411757,
        2.7058823529411757,
        -9.960936903944457,
        -72.35294117647058,
        -10.0,
    ]);
    let mut upper = SVector::<f64, 6>::repeat(-0.0);
    upper[1] = 1e-300;
    let bounds = Bounds::new(
        SVector::repeat(-0.0),
        upper,
        SVector::repeat(-0.0),
        SVector::repeat(-0.0),
    );
    let mut warm = WorkingSet::<6, 4>::empty();
    warm.rows[3] = Activity::Upper;
    // Every variable fixed at 0 (u₁ = 1e-300) and four equality rows at 0: x = 0 is the
    // only feasible point; ten active constraints compete for six slots.
    for (first, w) in [
        (false, None),
        (false, Some(&warm)),
        (true, Some(&warm)),
        (true, None),
    ] {
        let mut solver = ActiveSetSolver::new(&h, &a, ActiveSetSettings::default()).unwrap();
        if first {
            let sol = solver.solve(&f1, &bounds, w).unwrap();
            assert_eq!(sol.certificate.status, Status::Optimal);
        }
        let sol = solver.solve(&f2, &bounds, w).unwrap();
        let cert = &sol.certificate;
        assert_eq!(
            cert.status,
            Status::Optimal,
            "first {first}, warm {}",
            w.is_some()
        );
        assert!(sol.x.amax() < 1e-12, "{}", sol.x);
        assert!(
            cert.residuals.stationarity < 1e-9 && cert.residuals.primal < 1e-12,
            "first {first}, warm {}: {:?}",
            w.is_some(),
            cert.residuals
        );
    }
}

#[test]
fn cascade_huge_and_nan_position_together_is_an_input_fault() {
    // Found by `cascade_step`: a position of [1e30, NaN, 0] on the first (outer) tick. The
    // plausibility bound rejects the 1e30 before the MPC sees the NaN, so the fault is
    // reported as an input fault (the position's) rather than an MPC fault, and a finite
    // hover command follows.
    std::thread::Builder::new()
        .stack_size(64 << 20)
        .spawn(|| {
            use kestrel::{
                CascadeSettings, ControllerKind, PaperFlightController, Reference, State,
            };
            use nalgebra::Vector3;
            let settings = CascadeSettings::<f64>::paper(ControllerKind::Asmc);
            let mut c = PaperFlightController::new(&settings).unwrap();
            let mut state = State::hover_at(Vector3::new(0.0, 0.0, 1.0));
            state.position = Vector3::new(1e30, f64::NAN, 0.0);
            let out = c.step(&state, &Reference::hold(Vector3::new(0.0, 0.0, 1.0), 0.0));
            assert_eq!(
                out.faults.input,
                Some(kestrel::InputFault::Position),
                "{:?}",
                out.faults
            );
            assert_eq!(out.faults.mpc, None, "{:?}", out.faults);
            assert_eq!(out.outer.mpc, None, "the QP must not run on this position");
            assert!(
                out.command.thrust.is_finite() && out.command.torque.iter().all(|x| x.is_finite())
            );
            assert_eq!(out.outer.acceleration, Vector3::zeros());
        })
        .unwrap()
        .join()
        .unwrap_or_else(|p| std::panic::resume_unwind(p));
}

#[test]
fn qp_active_set_row_bound_near_f64_max_is_not_ignored() {
    // Found by `qp_active_set` (raw-data mode). Rows 0-5 are equalities at f64::MAX with
    // ‖A_j‖ ≈ 0.075, which no finite x of this size can meet.
    let h = from_columns::<3, 3>([
        [
            0.09011865042214706,
            0.008135332564398311,
            0.008135332564398311,
        ],
        [
            0.008135332564398311,
            0.0919794731826238,
            0.009996155324875047,
        ],
        [
            0.008135332564398311,
            0.009996155324875047,
            0.09384029594310053,
        ],
    ]);
    let c = -0.04313725490196074;
    let d = 0.003721645520953472;
    let a = from_columns::<7, 3>([
        [c, d, c, c, c, c, 0.0],
        [c, d, c, c, c, c, 0.0],
        [c, d, c, c, c, c, 1.0],
    ]);
    let f = SVector::<f64, 3>::repeat(-4.313725490196074);
    let mut row_lower = SVector::<f64, 7>::repeat(f64::MAX);
    row_lower[6] = -6.862745098039216;
    let bounds = Bounds::new(
        SVector::repeat(-0.4313725490196074),
        SVector::from_column_slice(&[-0.4313725490196074, -0.4313725490196074, f64::MAX]),
        row_lower,
        SVector::repeat(f64::MAX),
    );
    let mut solver = ActiveSetSolver::new(&h, &a, ActiveSetSettings::default()).unwrap();
    let sol = solver.solve(&f, &bounds, None).unwrap();
    let cert = &sol.certificate;
    // A lower side at f64::MAX (≥ 1e30) asks for a value beyond the solver's range: that is
    // an infeasibility, decided before any iteration.
    assert_eq!(cert.status, Status::PrimalInfeasible, "{cert:?}");
    assert_eq!(cert.iterations, 0, "{cert:?}");
}
