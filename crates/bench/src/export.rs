//! JSON-lines export of a corpus, so any other solver can be run on it.
//!
//! One file per weighting (`soft.jsonl`, `stiff.jsonl`). The first line is the problem
//! record with the constant data; each following line is one instance:
//!
//! ```text
//! {"record":"problem","weighting":"soft","position_weight":10.0,"n":60,"m":60,
//!  "hessian":[[...60...], ...60 rows...],"constraint_matrix":[[...], ...]}
//! {"record":"instance","class":"a","index":0,"f":[...60...],
//!  "lower":[...],"upper":[...],"row_lower":[...],"row_upper":[...],
//!  "state":{...},"last_acceleration":[...],"preview":{...},
//!  "solution":{"x":[...],"objective":...,"status":"optimal","iterations":...,
//!              "active_constraints":...}}
//! ```
//!
//! The QP of every instance is `min ½ xᵀ H x + fᵀ x` subject to `lower ≤ x ≤ upper` and
//! `row_lower ≤ A x ≤ row_upper`, matrices row-major. Numbers are written with the
//! shortest representation that reads back to the same `f64`. The solution is Kestrel's
//! dense active set (cold) in f64.

use std::io::Write;

use kestrel_qp::{ActiveSetSettings, ActiveSetSolver, QpSolver, Status};
use serde::Serialize;

use crate::corpus::{Corpus, HORIZON, Matrix, NV};
use crate::error::BenchError;

#[derive(Serialize)]
struct ProblemRecord<'a> {
    record: &'static str,
    weighting: &'static str,
    position_weight: f64,
    seed: u64,
    n: usize,
    m: usize,
    hessian: Vec<Vec<f64>>,
    constraint_matrix: Vec<Vec<f64>>,
    classes: Vec<ClassCount<'a>>,
}

#[derive(Serialize)]
struct ClassCount<'a> {
    class: &'static str,
    description: &'a str,
    instances: usize,
}

#[derive(Serialize)]
struct StateRecord {
    position: [f64; 3],
    velocity: [f64; 3],
}

#[derive(Serialize)]
struct PreviewRecord {
    position: Vec<[f64; 3]>,
    velocity: Vec<[f64; 3]>,
}

#[derive(Serialize)]
struct SolutionRecord {
    x: Vec<f64>,
    objective: f64,
    status: &'static str,
    iterations: usize,
    active_constraints: usize,
}

#[derive(Serialize)]
struct InstanceRecord {
    record: &'static str,
    class: &'static str,
    index: usize,
    f: Vec<f64>,
    lower: Vec<f64>,
    upper: Vec<f64>,
    row_lower: Vec<f64>,
    row_upper: Vec<f64>,
    state: StateRecord,
    last_acceleration: [f64; 3],
    preview: PreviewRecord,
    solution: SolutionRecord,
}

fn rows(m: &Matrix) -> Vec<Vec<f64>> {
    (0..NV)
        .map(|r| (0..NV).map(|c| m[(r, c)]).collect())
        .collect()
}

fn arr(v: &nalgebra::Vector3<f64>) -> [f64; 3] {
    [v.x, v.y, v.z]
}

/// Writes `corpus` as JSON lines to `out`; returns the number of instance lines.
///
/// # Errors
/// [`BenchError::Io`] on a write error, [`BenchError::Qp`] if the solver rejects the data.
pub fn write_jsonl(corpus: &Corpus, out: &mut impl Write) -> Result<usize, BenchError> {
    let json = |e: serde_json::Error| BenchError::Io(e.to_string());
    let classes = crate::corpus::Class::ALL
        .iter()
        .map(|c| ClassCount {
            class: c.id(),
            description: c.describe(),
            instances: corpus.class(*c).len(),
        })
        .collect();
    let problem = ProblemRecord {
        record: "problem",
        weighting: corpus.weighting.id(),
        position_weight: corpus.weighting.position_weight(),
        seed: corpus.config.seed,
        n: NV,
        m: NV,
        hessian: rows(&corpus.hessian),
        constraint_matrix: rows(&corpus.rate_matrix),
        classes,
    };
    serde_json::to_writer(&mut *out, &problem).map_err(json)?;
    out.write_all(b"\n")?;
    let mut solver = ActiveSetSolver::new(
        &corpus.hessian,
        &corpus.rate_matrix,
        ActiveSetSettings::default(),
    )?;
    for instance in &corpus.instances {
        let solution = *solver.solve(&instance.linear, &instance.bounds, None)?;
        let b = &instance.bounds;
        let record = InstanceRecord {
            record: "instance",
            class: instance.class.id(),
            index: instance.index,
            f: instance.linear.iter().copied().collect(),
            lower: b.lower.iter().copied().collect(),
            upper: b.upper.iter().copied().collect(),
            row_lower: b.row_lower.iter().copied().collect(),
            row_upper: b.row_upper.iter().copied().collect(),
            state: StateRecord {
                position: arr(&instance.state.position),
                velocity: arr(&instance.state.velocity),
            },
            last_acceleration: arr(&instance.last_acceleration),
            preview: PreviewRecord {
                position: (0..HORIZON)
                    .map(|i| arr(&instance.preview.position[i]))
                    .collect(),
                velocity: (0..HORIZON)
                    .map(|i| arr(&instance.preview.velocity[i]))
                    .collect(),
            },
            solution: SolutionRecord {
                x: solution.x.iter().copied().collect(),
                objective: solution.certificate.objective,
                status: match solution.certificate.status {
                    Status::Optimal => "optimal",
                    Status::MaxIterations => "max-iterations",
                    Status::PrimalInfeasible => "infeasible",
                    _ => "numerical-error",
                },
                iterations: solution.certificate.iterations,
                active_constraints: solution.certificate.working_set.len(),
            },
        };
        serde_json::to_writer(&mut *out, &record).map_err(json)?;
        out.write_all(b"\n")?;
    }
    Ok(corpus.instances.len())
}
