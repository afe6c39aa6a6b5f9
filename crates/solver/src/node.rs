//! The node solver: a continuous relaxation under changed variable bounds, and Clarabel's
//! interior-point method for it (the active-set one is in `active_set`).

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
    /// The node solver's iterations (interior-point, or active-set steps).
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
    /// Clarabel's settings (`None`: [`ClarabelNode::default_settings`]);
    /// `verbose` is forced off.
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
        let first = self.solve_rows(problem, lb, ub, false);
        let violated = |x: &[f64]| {
            x.iter().enumerate().any(|(j, &v)| {
                let slack = 1e-7 * (1.0 + v.abs());
                (problem.lazy[j].0 && v < lb[j] - slack) || (problem.lazy[j].1 && v > ub[j] + slack)
            })
        };
        match first.status {
            NodeStatus::Solved | NodeStatus::Inaccurate if violated(&first.x) => {
                let mut second = self.solve_rows(problem, lb, ub, true);
                second.iterations += first.iterations;
                second
            }
            _ => first,
        }
    }
}

impl ClarabelNode {
    /// Clarabel's defaults without iterative refinement of the KKT solves.
    /// On the MPC relaxations refinement chased 1e-13 residuals it did not
    /// need: off, a relaxation took about a third less time in the same number
    /// of interior-point iterations (docs/PERFORMANCE.md). Termination is
    /// judged on residuals Clarabel computes from the iterate itself, so the
    /// statuses, and the bounds the search prunes with, mean what they did.
    pub fn default_settings() -> DefaultSettings<f64> {
        DefaultSettings {
            iterative_refinement_enable: false,
            ..DefaultSettings::default()
        }
    }

    /// One Clarabel solve; lazy bounds become rows only if `all_bounds`.
    fn solve_rows(&self, problem: &Miqp, lb: &[f64], ub: &[f64], all_bounds: bool) -> NodeSolution {
        let n_all = problem.n_vars();
        // Fixed variables are substituted out: fewer columns, and no
        // equality rows that would leave the interior-point method no interior.
        let mut col = vec![usize::MAX; n_all];
        let mut free = Vec::with_capacity(n_all);
        for j in 0..n_all {
            if lb[j] != ub[j] {
                col[j] = free.len();
                free.push(j);
            }
        }
        let n = free.len();
        let value = |j: usize| lb[j];
        // Rows Ax + s = b: equalities (zero cone) first, then inequalities and
        // the bounds that are not lazy (non-negative cone).
        let mut eq: Vec<(Vec<(usize, f64)>, f64)> = Vec::new();
        let mut le: Vec<(Vec<(usize, f64)>, f64)> = Vec::new();
        for row in &problem.rows {
            let mut terms = Vec::with_capacity(row.terms.len());
            let mut rhs = row.rhs;
            for &(j, a) in &row.terms {
                if col[j] == usize::MAX {
                    rhs -= a * value(j);
                } else {
                    terms.push((col[j], a));
                }
            }
            match row.sense {
                Sense::Eq => eq.push((terms, rhs)),
                Sense::Le => le.push((terms, rhs)),
                Sense::Ge => le.push((terms.iter().map(|&(j, a)| (j, -a)).collect(), -rhs)),
            }
        }
        for (c, &j) in free.iter().enumerate() {
            let (lo_lazy, hi_lazy) = problem.lazy[j];
            if all_bounds || !hi_lazy {
                le.push((vec![(c, 1.0)], ub[j]));
            }
            if all_bounds || !lo_lazy {
                le.push((vec![(c, -1.0)], -lb[j]));
            }
        }
        // The objective restricted to the free variables:
        // ½ x_fᵀ P_ff x_f + (q_f + P_fc x_c)ᵀ x_f + const(x_c).
        let mut q: Vec<f64> = free.iter().map(|&j| problem.q[j]).collect();
        let mut constant = problem.constant;
        let mut p_free = Vec::with_capacity(problem.p.len());
        for &(i, j, v) in &problem.p {
            match (col[i] != usize::MAX, col[j] != usize::MAX) {
                (true, true) => p_free.push((col[i], col[j], v)),
                (true, false) => q[col[i]] += v * value(j),
                (false, true) => q[col[j]] += v * value(i),
                (false, false) => {
                    constant += if i == j {
                        0.5 * v * value(i) * value(i)
                    } else {
                        v * value(i) * value(j)
                    }
                }
            }
        }
        for j in 0..n_all {
            if col[j] == usize::MAX {
                constant += problem.q[j] * value(j);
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
        if n == 0 {
            // Everything fixed: feasible iff every row holds.
            let x: Vec<f64> = (0..n_all).map(value).collect();
            let objective = problem.objective(&x);
            let ok = problem.max_violation(&x) <= 1e-9;
            return NodeSolution {
                status: if ok { NodeStatus::Solved } else { NodeStatus::Infeasible },
                x: if ok { x } else { Vec::new() },
                objective: if ok { objective } else { f64::INFINITY },
                bound: if ok { objective } else { f64::INFINITY },
                iterations: 0,
            };
        }
        let a = csc(m, n, triplets);
        let p = csc(n, n, p_free);
        let cones = [ZeroConeT(eq.len()), NonnegativeConeT(le.len())];
        let mut settings = self.settings.clone().unwrap_or_else(Self::default_settings);
        settings.verbose = false;
        let failed = |why: String| NodeSolution {
            status: NodeStatus::Failed(why),
            x: Vec::new(),
            objective: f64::NAN,
            bound: f64::NEG_INFINITY,
            iterations: 0,
        };
        let mut solver = match DefaultSolver::new(&p, &q, &a, &b, &cones, settings) {
            Ok(s) => s,
            Err(e) => return failed(format!("Clarabel setup: {e}")),
        };
        solver.solve();
        let s = &solver.solution;
        let objective = s.obj_val + constant;
        // The primal and dual objectives bracket the optimum at termination;
        // the smaller is the safe bound.
        let bound = s.obj_val.min(s.obj_val_dual) + constant;
        let full = |xf: &[f64]| -> Vec<f64> {
            (0..n_all)
                .map(|j| if col[j] == usize::MAX { value(j) } else { xf[col[j]] })
                .collect()
        };
        match s.status {
            SolverStatus::Solved | SolverStatus::AlmostSolved => NodeSolution {
                status: if s.status == SolverStatus::Solved {
                    NodeStatus::Solved
                } else {
                    NodeStatus::Inaccurate
                },
                x: full(&s.x),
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
