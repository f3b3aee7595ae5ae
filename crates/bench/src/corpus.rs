//! The seeded QP corpus: classes a–e for the soft and the stiff weighting.

use kestrel_mpc::{MpcSettings, PaperMpc, ReferencePreview, TranslationalState};
use kestrel_qp::{ActiveSetSettings, ActiveSetSolver, Activity, Bounds, QpSolver};
use nalgebra::{SMatrix, SVector, Vector3};
use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::{Rng, SeedableRng};

use crate::closed_loop::{ClosedLoopRun, run_paper_scenario};
use crate::error::BenchError;

/// The paper's horizon `N = 20`.
pub const HORIZON: usize = kestrel_mpc::PAPER_HORIZON;
/// Decision variables (and rate rows) of the condensed QP, `3N = 60`.
pub const NV: usize = 3 * HORIZON;

/// The constant Hessian or rate matrix of the condensed QP.
pub type Matrix = SMatrix<f64, NV, NV>;
/// A vector of the condensed QP.
pub type Vector = SVector<f64, NV>;

/// The MPC weighting a corpus is generated for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Weighting {
    /// `q_p = 10` (the default tuning).
    Soft,
    /// `q_p = 100`: nearly bang-bang, many constraints active.
    Stiff,
}

impl Weighting {
    /// Both, soft first.
    pub const ALL: [Self; 2] = [Self::Soft, Self::Stiff];

    /// `soft` or `stiff`.
    pub fn id(self) -> &'static str {
        match self {
            Self::Soft => "soft",
            Self::Stiff => "stiff",
        }
    }

    /// The position weight `q_p` (1/m², all axes).
    pub fn position_weight(self) -> f64 {
        match self {
            Self::Soft => 10.0,
            Self::Stiff => 100.0,
        }
    }

    /// The MPC settings: defaults with this `q_p` on every axis.
    pub fn mpc_settings<T: nalgebra::RealField + Copy>(self) -> MpcSettings<T> {
        MpcSettings {
            position_weight: [nalgebra::convert(self.position_weight()); 3],
            ..MpcSettings::default()
        }
    }
}

/// A class of the corpus.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Class {
    /// a: hover, nothing active.
    Hover,
    /// b: a 0.5 m step from rest, rate limits active.
    Step,
    /// c: 2–5 m steps with velocity error, 30–55 constraints active.
    Hard,
    /// d: random states, last inputs and references.
    Random,
    /// e: every QP of a closed-loop run of the paper scenario, in order.
    ClosedLoop,
}

impl Class {
    /// All classes, a to e.
    pub const ALL: [Self; 5] = [
        Self::Hover,
        Self::Step,
        Self::Hard,
        Self::Random,
        Self::ClosedLoop,
    ];

    /// The letter of the class.
    pub fn id(self) -> &'static str {
        match self {
            Self::Hover => "a",
            Self::Step => "b",
            Self::Hard => "c",
            Self::Random => "d",
            Self::ClosedLoop => "e",
        }
    }

    /// A short description.
    pub fn describe(self) -> &'static str {
        match self {
            Self::Hover => "hover, nothing active",
            Self::Step => "0.5 m step, rate limits active",
            Self::Hard => "2-5 m steps with velocity error, 30-55 active",
            Self::Random => "random states and references",
            Self::ClosedLoop => "closed-loop paper scenario, in order",
        }
    }
}

/// Sizes and seed of a corpus.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CorpusConfig {
    /// Seed of every random draw. Default 7.
    pub seed: u64,
    /// Instances of class a. Default 100.
    pub hover: usize,
    /// Instances of class b. Default 100.
    pub step: usize,
    /// Instances of class c. Default 200.
    pub hard: usize,
    /// Instances of class d. Default 1000.
    pub random: usize,
    /// Simulated time of the class e run, s; `None`: the whole 75 s scenario. Default `None`.
    pub closed_loop_duration: Option<f64>,
}

impl Default for CorpusConfig {
    fn default() -> Self {
        Self {
            seed: 7,
            hover: 100,
            step: 100,
            hard: 200,
            random: 1000,
            closed_loop_duration: None,
        }
    }
}

impl CorpusConfig {
    /// A small corpus for smoke runs and tests (10/10/10/20 instances, 2 s closed loop).
    pub fn small(seed: u64) -> Self {
        Self {
            seed,
            hover: 10,
            step: 10,
            hard: 10,
            random: 20,
            closed_loop_duration: Some(2.0),
        }
    }
}

/// One QP of the corpus: the MPC inputs and the QP they give.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Instance {
    /// Its class.
    pub class: Class,
    /// Position within its class (class e: the outer tick).
    pub index: usize,
    /// Measured translational state.
    pub state: TranslationalState<f64>,
    /// Reference preview `k+1 … k+N`.
    pub preview: ReferencePreview<f64, HORIZON>,
    /// Last applied acceleration `u_prev`, m/s².
    pub last_acceleration: Vector3<f64>,
    /// Linear term `f` of the QP.
    pub linear: Vector,
    /// Box and rate-row bounds.
    pub bounds: Bounds<f64, NV, NV>,
    /// Constraints active at the optimum (dense active set, cold).
    pub active_constraints: usize,
    /// Rate rows active at the optimum.
    pub active_rate_rows: usize,
}

/// A corpus for one weighting.
#[derive(Debug, Clone)]
pub struct Corpus {
    /// The weighting.
    pub weighting: Weighting,
    /// The configuration it was generated with.
    pub config: CorpusConfig,
    /// The MPC whose condensed QPs these are (for `H`, `A` and forming `f`).
    pub mpc: Box<PaperMpc<f64>>,
    /// `H` (constant).
    pub hessian: Matrix,
    /// `A`, the rate rows (constant).
    pub rate_matrix: Matrix,
    /// All instances, grouped by class in the order a–e.
    pub instances: Vec<Instance>,
    /// The closed-loop run behind class e.
    pub closed_loop: ClosedLoopRun,
}

/// Uniform draws from a seeded ChaCha8 stream.
#[derive(Debug)]
struct Draw(ChaCha8Rng);

impl Draw {
    fn new(seed: u64, weighting: Weighting, class: Class) -> Self {
        let stream = (weighting as u64) << 8 | class as u64;
        Self(ChaCha8Rng::seed_from_u64(
            seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ stream,
        ))
    }

    /// Uniform in `[lo, hi)`.
    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        let unit = (self.0.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64);
        lo + (hi - lo) * unit
    }

    fn vector(&mut self, lo: f64, hi: f64) -> Vector3<f64> {
        Vector3::new(
            self.uniform(lo, hi),
            self.uniform(lo, hi),
            self.uniform(lo, hi),
        )
    }

    /// A uniformly distributed unit vector.
    fn direction(&mut self) -> Vector3<f64> {
        loop {
            let v = self.vector(-1.0, 1.0);
            let n = v.norm();
            if n > 0.1 && n <= 1.0 {
                return v / n;
            }
        }
    }
}

/// Builds instances of one class by drawing candidates until `wanted` meet `accept`.
struct ClassBuilder<'a> {
    mpc: &'a PaperMpc<f64>,
    solver: ActiveSetSolver<f64, NV, NV>,
}

impl ClassBuilder<'_> {
    fn instance(
        &mut self,
        class: Class,
        index: usize,
        state: TranslationalState<f64>,
        preview: ReferencePreview<f64, HORIZON>,
        last_acceleration: Vector3<f64>,
    ) -> Result<Instance, BenchError> {
        let qp = self
            .mpc
            .condensed_qp::<NV>(&state, &last_acceleration, &preview)?;
        let b = qp.bounds;
        let bounds = Bounds::new(b.lower, b.upper, b.row_lower, b.row_upper);
        let solution = self.solver.solve(&qp.linear, &bounds, None)?;
        let ws = &solution.certificate.working_set;
        Ok(Instance {
            class,
            index,
            state,
            preview,
            last_acceleration,
            linear: qp.linear,
            bounds,
            active_constraints: ws.len(),
            active_rate_rows: ws.rows.iter().filter(|a| **a != Activity::Inactive).count(),
        })
    }

    fn fill(
        &mut self,
        class: Class,
        wanted: usize,
        draw: &mut Draw,
        out: &mut Vec<Instance>,
        mut candidate: impl FnMut(
            &mut Draw,
        ) -> (
            TranslationalState<f64>,
            ReferencePreview<f64, HORIZON>,
            Vector3<f64>,
        ),
        accept: impl Fn(&Instance) -> bool,
    ) -> Result<(), BenchError> {
        let mut found = 0;
        // Bounded: at most 100 candidates per wanted instance.
        for _ in 0..wanted.saturating_mul(100) {
            if found == wanted {
                break;
            }
            let (state, preview, last) = candidate(draw);
            let instance = self.instance(class, found, state, preview, last)?;
            if accept(&instance) {
                out.push(instance);
                found += 1;
            }
        }
        if found < wanted {
            return Err(BenchError::Underfilled {
                class: class.id(),
                found,
                wanted,
            });
        }
        Ok(())
    }
}

/// A reference moving with constant acceleration from `start`: the preview samples
/// `t_i = (i + 1) T_s`.
fn parabola(
    start: Vector3<f64>,
    velocity: Vector3<f64>,
    acceleration: Vector3<f64>,
    ts: f64,
) -> ReferencePreview<f64, HORIZON> {
    ReferencePreview::from_fn(|i| {
        let t = ts * (i + 1) as f64;
        (
            start + velocity * t + acceleration * (0.5 * t * t),
            velocity + acceleration * t,
        )
    })
}

impl Corpus {
    /// Generates the corpus of `weighting`: classes a–d from seeded draws, class e from the
    /// closed-loop run.
    ///
    /// # Errors
    /// [`BenchError::Underfilled`] if a class definition cannot be met within a bounded
    /// number of draws, or the errors of the MPC, the solver and the closed loop.
    pub fn generate(weighting: Weighting, config: &CorpusConfig) -> Result<Self, BenchError> {
        let mpc = Box::new(PaperMpc::<f64>::new(weighting.mpc_settings())?);
        let hessian = mpc.hessian();
        let rate_matrix = mpc.rate_matrix();
        let ts = mpc.settings().sample_time;
        let solver = ActiveSetSolver::new(&hessian, &rate_matrix, ActiveSetSettings::default())?;
        let mut builder = ClassBuilder { mpc: &mpc, solver };
        let mut instances = Vec::new();
        let seed = config.seed;

        // a: on the reference within 2 cm and 2 cm/s, last input within 0.05 m/s².
        let mut draw = Draw::new(seed, weighting, Class::Hover);
        builder.fill(
            Class::Hover,
            config.hover,
            &mut draw,
            &mut instances,
            |d| {
                let target = d.vector(-2.0, 2.0);
                let state =
                    TranslationalState::new(target + d.vector(-0.02, 0.02), d.vector(-0.02, 0.02));
                (state, ReferencePreview::hold(target), d.vector(-0.05, 0.05))
            },
            |i| i.active_constraints == 0,
        )?;

        // b: 0.5 m from a held reference in a random direction, at rest, u_prev = 0.
        let mut draw = Draw::new(seed, weighting, Class::Step);
        builder.fill(
            Class::Step,
            config.step,
            &mut draw,
            &mut instances,
            |d| {
                let target = d.vector(-2.0, 2.0);
                let state = TranslationalState::new(target - d.direction() * 0.5, Vector3::zeros());
                (state, ReferencePreview::hold(target), Vector3::zeros())
            },
            |i| i.active_rate_rows > 0,
        )?;

        // c: 2–5 m steps in a random direction, velocity error up to 2 m/s per axis, last
        // input anywhere in half the box; kept when 30–55 constraints are active.
        let mut draw = Draw::new(seed, weighting, Class::Hard);
        builder.fill(
            Class::Hard,
            config.hard,
            &mut draw,
            &mut instances,
            |d| {
                let target = d.vector(-2.0, 2.0);
                let distance = d.uniform(2.0, 5.0);
                let state =
                    TranslationalState::new(target - d.direction() * distance, d.vector(-2.0, 2.0));
                (state, ReferencePreview::hold(target), d.vector(-2.0, 2.0))
            },
            |i| (30..=55).contains(&i.active_constraints),
        )?;

        // d: position error up to 3 m and velocity up to 3 m/s per axis, any last input in
        // the box, a reference with random velocity (≤ 2 m/s) and acceleration (≤ 1 m/s²).
        let mut draw = Draw::new(seed, weighting, Class::Random);
        builder.fill(
            Class::Random,
            config.random,
            &mut draw,
            &mut instances,
            |d| {
                let state = TranslationalState::new(d.vector(-3.0, 3.0), d.vector(-3.0, 3.0));
                let preview = parabola(
                    d.vector(-0.5, 0.5),
                    d.vector(-2.0, 2.0),
                    d.vector(-1.0, 1.0),
                    ts,
                );
                (state, preview, d.vector(-4.0, 4.0))
            },
            |_| true,
        )?;

        // e: the closed loop, in order.
        let closed_loop = run_paper_scenario(weighting, config.closed_loop_duration)?;
        for (index, tick) in closed_loop.ticks.iter().enumerate() {
            let instance = builder.instance(
                Class::ClosedLoop,
                index,
                tick.translational(),
                tick.preview,
                tick.last_acceleration,
            )?;
            instances.push(instance);
        }
        Ok(Self {
            weighting,
            config: *config,
            mpc,
            hessian,
            rate_matrix,
            instances,
            closed_loop,
        })
    }

    /// The instances of one class, in order.
    pub fn class(&self, class: Class) -> &[Instance] {
        let start = self.instances.partition_point(|i| i.class < class);
        let end = self.instances.partition_point(|i| i.class <= class);
        self.instances.get(start..end).unwrap_or(&[])
    }

    /// Objective `½ xᵀ H x + fᵀ x` of `x` for `instance`.
    pub fn objective(&self, instance: &Instance, x: &Vector) -> f64 {
        0.5 * x.dot(&(self.hessian * x)) + instance.linear.dot(x)
    }

    /// Largest violation of the box and the rate rows at `x` (0 when feasible).
    pub fn violation(&self, instance: &Instance, x: &Vector) -> f64 {
        let b = &instance.bounds;
        let ax = self.rate_matrix * x;
        let mut worst = 0.0_f64;
        for i in 0..NV {
            worst = worst
                .max(b.lower[i] - x[i])
                .max(x[i] - b.upper[i])
                .max(b.row_lower[i] - ax[i])
                .max(ax[i] - b.row_upper[i]);
        }
        worst
    }
}
