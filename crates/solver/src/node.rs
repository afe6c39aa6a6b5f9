//! The node solver: a continuous relaxation under changed variable bounds. Clarabel is the default;
//! the trait leaves room for a faster warm-startable QP.

use crate::miqp::{Miqp, Sense};
use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettings, DefaultSolver, IPSolver, NonnegativeConeT, SolverStatus, ZeroConeT};

/// What a relaxation gave.
#[derive(Clone, Debug, PartialEq)]
pub enum NodeStatus {
    /// Solved to tolerance.
    Solved,
    /// Solved to reduced accuracy (Clarabel `AlmostSolved`): the point is used
    /// but its bound is taken conservatively.
    Inaccurate,
    /// Proved infeasible (Clarabel `PrimalInfeasible`): the node is pruned.
    Infeasible,
    /// Anything else: no solution and no proof, so the node is never pruned
    /// on its account.
    Failed(String),
}

/// A relaxation's result.
#[derive(Clone, Debug, PartialEq)]
pub struct NodeSolution {
    /// Outcome.
    pub status: NodeStatus,
    /// The point (empty unless `Solved` or `Inaccurate`).
    pub x: Vec<f64>,
    /// Objective at `x`, constant included.
    pub objective: f64,
    /// A lower bound on the node's optimum (for pruning).
    pub bound: f64,
    /// Interior-point iterations.
    pub iterations: u32,
}

/// Solves the continuous relaxation of `problem` with the variable bounds
/// replaced by `lb`, `ub` (a variable with `lb == ub` is fixed).
pub trait NodeSolver {
    /// One relaxation.
    fn solve(&mut self, problem: &Miqp, lb: &[f64], ub: &[f64]) -> NodeSolution;
}

/// Clarabel's interior-point method on each node, built from scratch (it has
/// no warm start).
#[derive(Clone, Debug, Default)]
pub struct ClarabelNode {
    /// Clarabel's settings; `verbose` is forced off.
    pub settings: Option<DefaultSettings<f64>>,
}

/// Column-major sparse matrix from (row, col, value) triplets.
fn csc(m: usize, n: usize, mut triplets: Vec<(usize, usize, f64)>) -> CscMatrix<f64> {
    triplets.sort_by_key(|&(r, c, _)| (c, r));
    let mut colptr = vec![0usize; n + 1];
    let mut rowval = Vec::with_capacity(triplets.len());
    let mut nzval = Vec::with_capacity(triplets.len());
    for &(r, c, v) in &triplets {
        colptr[c + 1] += 1;
        rowval.push(r);
        nzval.push(v);
    }
    for c in 0..n {
        colptr[c + 1] += colptr[c];
    }
    CscMatrix::new(m, n, colptr, rowval, nzval)
}

impl NodeSolver for ClarabelNode {
    fn solve(&mut self, problem: &Miqp, lb: &[f64], ub: &[f64]) -> NodeSolution {
        let n = problem.n_vars();
        // Rows Ax + s = b: equalities (zero cone) first, then inequalities and
        // bounds (non-negative cone). A fixed variable is an equality: a pair
        // of opposite inequalities would leave no interior.
        let mut eq: Vec<(Vec<(usize, f64)>, f64)> = Vec::new();
        let mut le: Vec<(Vec<(usize, f64)>, f64)> = Vec::new();
        for row in &problem.rows {
            match row.sense {
                Sense::Eq => eq.push((row.terms.clone(), row.rhs)),
                Sense::Le => le.push((row.terms.clone(), row.rhs)),
                Sense::Ge => le.push((row.terms.iter().map(|&(j, a)| (j, -a)).collect(), -row.rhs)),
            }
        }
        for j in 0..n {
            if lb[j] == ub[j] {
                eq.push((vec![(j, 1.0)], lb[j]));
            } else {
                le.push((vec![(j, 1.0)], ub[j]));
                le.push((vec![(j, -1.0)], -lb[j]));
            }
        }
        let m = eq.len() + le.len();
        let mut triplets = Vec::new();
        let mut b = Vec::with_capacity(m);
        for (r, (terms, rhs)) in eq.iter().chain(&le).enumerate() {
            for &(j, a) in terms {
                triplets.push((r, j, a));
            }
            b.push(*rhs);
        }
        let a = csc(m, n, triplets);
        let p = csc(n, n, problem.p.clone());
        let cones = [ZeroConeT(eq.len()), NonnegativeConeT(le.len())];
        let mut settings = self.settings.clone().unwrap_or_default();
        settings.verbose = false;
        let failed = |why: String| NodeSolution {
            status: NodeStatus::Failed(why),
            x: Vec::new(),
            objective: f64::NAN,
            bound: f64::NEG_INFINITY,
            iterations: 0,
        };
        let mut solver = match DefaultSolver::new(&p, &problem.q, &a, &b, &cones, settings) {
            Ok(s) => s,
            Err(e) => return failed(format!("Clarabel setup: {e}")),
        };
        solver.solve();
        let s = &solver.solution;
        let objective = s.obj_val + problem.constant;
        // The primal and dual objectives bracket the optimum at termination;
        // the smaller is the safe bound.
        let bound = s.obj_val.min(s.obj_val_dual) + problem.constant;
        match s.status {
            SolverStatus::Solved => NodeSolution {
                status: NodeStatus::Solved,
                x: s.x.clone(),
                objective,
                bound,
                iterations: s.iterations,
            },
            SolverStatus::AlmostSolved => NodeSolution {
                status: NodeStatus::Inaccurate,
                x: s.x.clone(),
                objective,
                bound,
                iterations: s.iterations,
            },
            SolverStatus::PrimalInfeasible => NodeSolution {
                status: NodeStatus::Infeasible,
                x: Vec::new(),
                objective: f64::INFINITY,
                bound: f64::INFINITY,
                iterations: s.iterations,
            },
            other => failed(format!("Clarabel status {other:?}")),
        }
    }
}
