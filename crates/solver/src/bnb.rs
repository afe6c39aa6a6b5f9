//! Branch and bound over the binaries: depth-first until an incumbent exists, then best-bound;
//! most-fractional branching; pruning by bound within a relative gap.

use crate::error::SolverError;
use crate::miqp::Miqp;
use crate::node::{NodeSolution, NodeSolver, NodeStatus};
use std::cmp::Ordering;
use std::collections::BinaryHeap;
use std::time::{Duration, Instant};

/// Which fractional binary a node branches on.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Branching {
    /// The one nearest 1/2.
    MostFractional,
    /// The first in variable order: for the MPC problems, the earliest
    /// horizon step, whose choice of obstacle side constrains all later ones.
    Earliest,
}

/// How the search runs; build with [`BnbSettings::new`] and the `with_*`
/// methods, which validate.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BnbSettings {
    gap_rel: f64,
    gap_abs: f64,
    node_limit: usize,
    stall_nodes: Option<usize>,
    time_limit: Duration,
    integrality_tol: f64,
    branching: Branching,
}

impl Default for BnbSettings {
    fn default() -> Self {
        Self::new()
    }
}

impl BnbSettings {
    /// Relative gap 1e-4, absolute gap 1e-9, 20 000 nodes, no stall limit,
    /// 10 s, integrality 1e-5, earliest-fractional branching (measured better than
    /// most-fractional on the MPC problems; see docs/PERFORMANCE.md).
    pub fn new() -> Self {
        BnbSettings {
            gap_rel: 1e-4,
            gap_abs: 1e-9,
            node_limit: 20_000,
            stall_nodes: None,
            time_limit: Duration::from_secs(10),
            integrality_tol: 1e-5,
            branching: Branching::Earliest,
        }
    }

    /// The branching rule.
    pub fn with_branching(mut self, branching: Branching) -> Self {
        self.branching = branching;
        self
    }

    /// The relative optimality gap at which a node is pruned, in [0, 1).
    pub fn with_gap(mut self, rel: f64, abs: f64) -> Result<Self, SolverError> {
        if !(rel.is_finite() && (0.0..1.0).contains(&rel) && abs.is_finite() && abs >= 0.0) {
            return Err(SolverError::Settings(format!(
                "gap must be finite, rel in [0, 1), abs ≥ 0: got {rel}, {abs}"
            )));
        }
        self.gap_rel = rel;
        self.gap_abs = abs;
        Ok(self)
    }

    /// The most relaxations to solve, at least 1.
    pub fn with_node_limit(mut self, nodes: usize) -> Result<Self, SolverError> {
        if nodes == 0 {
            return Err(SolverError::Settings("node limit must be at least 1".into()));
        }
        self.node_limit = nodes;
        Ok(self)
    }

    /// Stop once this many nodes (at least 1) have gone by since the incumbent
    /// last improved (SCIP's `limits/stallnodes`). The search then ends as at
    /// the node limit: `Feasible` with the gap it has, and `Stats::stalled`.
    /// It never stops a search that has no incumbent.
    pub fn with_stall_nodes(mut self, nodes: usize) -> Result<Self, SolverError> {
        if nodes == 0 {
            return Err(SolverError::Settings("stall node limit must be at least 1".into()));
        }
        self.stall_nodes = Some(nodes);
        Ok(self)
    }

    /// The wall-clock limit, positive.
    pub fn with_time_limit(mut self, limit: Duration) -> Result<Self, SolverError> {
        if limit.is_zero() {
            return Err(SolverError::Settings("time limit must be positive".into()));
        }
        self.time_limit = limit;
        Ok(self)
    }

    /// The relative optimality gap.
    pub fn gap_rel(&self) -> f64 {
        self.gap_rel
    }
}

/// How a solve ended.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Status {
    /// The incumbent is optimal within the gap.
    Optimal,
    /// Stopped by a limit (or by relaxations that failed) with an incumbent
    /// whose relative gap to the best bound is `gap` (infinite if a failed
    /// relaxation left part of the tree without a bound).
    Feasible {
        /// (incumbent − bound) / max(|incumbent|, 1).
        gap: f64,
    },
    /// Proved infeasible.
    Infeasible,
    /// Node limit reached without an incumbent.
    NodeLimit,
    /// Time limit reached without an incumbent.
    TimeLimit,
    /// Relaxations failed where it mattered and no incumbent was found.
    NumericalFailure,
}

impl Status {
    /// Whether the solve ended with a solution ([`Status::Optimal`] or
    /// [`Status::Feasible`]); otherwise the plan is empty and its status
    /// says why.
    pub fn has_plan(&self) -> bool {
        matches!(self, Status::Optimal | Status::Feasible { .. })
    }
}

/// What the search did.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Stats {
    /// Nodes taken from the tree (each one relaxation).
    pub nodes: usize,
    /// Relaxations solved, warm start included.
    pub qp_solves: usize,
    /// Node solver iterations over all relaxations (interior-point or active-set).
    pub iterations: u64,
    /// Relaxations that failed (neither solved nor proved infeasible).
    pub failed_relaxations: usize,
    /// Whether the warm start gave the first incumbent.
    pub warm_start_used: bool,
    /// Whether the stall limit ([`BnbSettings::with_stall_nodes`]) ended the search.
    pub stalled: bool,
    /// Time in relaxations.
    pub qp_time: Duration,
    /// Total time.
    pub total_time: Duration,
}

/// The result of [`solve`].
#[derive(Clone, Debug, PartialEq)]
pub struct Solution {
    /// How it ended.
    pub status: Status,
    /// The best point found (binaries exactly 0 or 1), if any.
    pub x: Option<Vec<f64>>,
    /// Its objective (infinite if none).
    pub objective: f64,
    /// The best lower bound proved.
    pub bound: f64,
    /// Statistics.
    pub stats: Stats,
}

struct Node {
    /// (binary variable, fixed value).
    fixed: Vec<(usize, f64)>,
    /// The parent relaxation's bound, or the node's own once solved.
    bound: f64,
    /// Its relaxation, when solved before it was queued (a dive's children).
    solved: Option<NodeSolution>,
}

impl PartialEq for Node {
    fn eq(&self, other: &Self) -> bool {
        self.bound == other.bound
    }
}
impl Eq for Node {}
impl PartialOrd for Node {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}
impl Ord for Node {
    /// Reversed, so the max-heap pops the smallest bound.
    fn cmp(&self, other: &Self) -> Ordering {
        other.bound.total_cmp(&self.bound)
    }
}

/// Solves `problem` to optimality within the gap. `warm` is an assignment of
/// (some) binaries, e.g. the previous MPC solution shifted: it is completed by
/// one relaxation with those binaries fixed, and if that is integral it is
/// the first incumbent. It can only save work: pruning uses the bound, so
/// the optimum found does not depend on it.
pub fn solve(
    problem: &Miqp,
    node_solver: &mut dyn NodeSolver,
    settings: &BnbSettings,
    warm: Option<&[(usize, f64)]>,
) -> Result<Solution, SolverError> {
    let start = Instant::now();
    problem.check().map_err(SolverError::Problem)?;
    let mut stats = Stats::default();
    let mut best: Option<(Vec<f64>, f64)> = None;
    if problem.infeasible.is_some() {
        return Ok(Solution {
            status: Status::Infeasible,
            x: None,
            objective: f64::INFINITY,
            bound: f64::INFINITY,
            stats,
        });
    }
    let tol = settings.integrality_tol;
    let mut rows_of: Vec<Vec<usize>> = vec![Vec::new(); problem.n_vars()];
    for (r, row) in problem.rows.iter().enumerate() {
        for &(j, _) in &row.terms {
            rows_of[j].push(r);
        }
    }
    let is_binary: Vec<bool> = {
        let mut v = vec![false; problem.n_vars()];
        for &b in &problem.binaries {
            v[b] = true;
        }
        v
    };
    let mut relax = |fixed: &[(usize, f64)], stats: &mut Stats| {
        let (mut lb, mut ub) = (problem.lb.clone(), problem.ub.clone());
        for &(j, v) in fixed {
            lb[j] = v;
            ub[j] = v;
        }
        let t = Instant::now();
        let sol = node_solver.solve(problem, &lb, &ub);
        stats.qp_time += t.elapsed();
        stats.qp_solves += 1;
        stats.iterations += u64::from(sol.iterations);
        if matches!(sol.status, NodeStatus::Failed(_)) {
            stats.failed_relaxations += 1;
        }
        sol
    };
    // The binary to branch on, or None if all are integral.
    let fractional = |x: &[f64]| {
        let candidates = problem
            .binaries
            .iter()
            .map(|&b| (b, (x[b] - x[b].round()).abs()))
            .filter(|&(_, f)| f > tol);
        match settings.branching {
            Branching::MostFractional => candidates.max_by(|a, b| a.1.total_cmp(&b.1)).map(|(b, _)| b),
            Branching::Earliest => candidates.min_by_key(|&(b, _)| b).map(|(b, _)| b),
        }
    };
    let rounded = |x: &[f64]| -> Vec<f64> {
        x.iter()
            .enumerate()
            .map(|(i, &v)| if is_binary[i] { v.round() } else { v })
            .collect()
    };

    // The warm start is tried only once the root relaxation turns out
    // fractional: when the root is integral (most MPC steps in open space)
    // it would be one relaxation too many.
    let mut warm_pending = warm.map(|w| {
        w.iter()
            .filter(|(j, _)| is_binary.get(*j) == Some(&true))
            .map(|&(j, v)| (j, v.round().clamp(0.0, 1.0)))
            .collect::<Vec<(usize, f64)>>()
    });
    let threshold = |incumbent: f64| incumbent - settings.gap_abs.max(settings.gap_rel * incumbent.abs());
    let mut depth_first: Vec<Node> = vec![Node {
        fixed: Vec::new(),
        bound: f64::NEG_INFINITY,
        solved: None,
    }];
    let mut best_first: BinaryHeap<Node> = BinaryHeap::new();
    let mut unresolved = false;
    let mut limit: Option<Status> = None;
    // `stats.nodes` when the incumbent last improved.
    let mut improved_at = 0;
    loop {
        // Depth-first while there is no incumbent; best-bound after.
        if best.is_some() && !depth_first.is_empty() {
            best_first.extend(depth_first.drain(..));
        }
        let node = match depth_first.pop().or_else(|| best_first.pop()) {
            Some(n) => n,
            None => break,
        };
        if let Some((_, inc)) = &best
            && node.bound >= threshold(*inc)
        {
            continue;
        }
        let mut node = node;
        let sol = match node.solved.take() {
            Some(sol) => sol,
            None => {
                if stats.nodes >= settings.node_limit {
                    limit = Some(Status::NodeLimit);
                    best_first.push(node);
                    break;
                }
                if best.is_some() && settings.stall_nodes.is_some_and(|k| stats.nodes - improved_at >= k) {
                    limit = Some(Status::NodeLimit);
                    stats.stalled = true;
                    best_first.push(node);
                    break;
                }
                if start.elapsed() >= settings.time_limit {
                    limit = Some(Status::TimeLimit);
                    best_first.push(node);
                    break;
                }
                stats.nodes += 1;
                relax(&node.fixed, &mut stats)
            }
        };
        let unfixed = || {
            problem
                .binaries
                .iter()
                .copied()
                .find(|b| !node.fixed.iter().any(|(j, _)| j == b))
        };
        let (branch_on, bound) = match sol.status {
            NodeStatus::Infeasible => continue,
            NodeStatus::Failed(_) => match unfixed() {
                // No bound here, but the children cover this node, so
                // branching on any free binary loses nothing.
                Some(b) => (b, node.bound),
                None => {
                    unresolved = true;
                    continue;
                }
            },
            NodeStatus::Solved | NodeStatus::Inaccurate => {
                let bound = sol.bound.max(node.bound);
                if let Some((_, inc)) = &best
                    && bound >= threshold(*inc)
                {
                    continue;
                }
                match fractional(&sol.x) {
                    None => {
                        let x = rounded(&sol.x);
                        let obj = problem.objective(&x);
                        if best.as_ref().is_none_or(|(_, inc)| obj < *inc) {
                            best = Some((x, obj));
                            improved_at = stats.nodes;
                        }
                        continue;
                    }
                    Some(b) => (b, bound),
                }
            }
        };
        if let Some(fixed) = warm_pending.take() {
            let sol = relax(&fixed, &mut stats);
            if matches!(sol.status, NodeStatus::Solved | NodeStatus::Inaccurate) && fractional(&sol.x).is_none() {
                let x = rounded(&sol.x);
                let obj = problem.objective(&x);
                if best.as_ref().is_none_or(|(_, inc)| obj < *inc) {
                    best = Some((x, obj));
                    improved_at = stats.nodes;
                    stats.warm_start_used = true;
                }
                if bound >= threshold(obj) {
                    continue;
                }
            }
        }
        // Children: first the value at which the relaxation's point still satisfies
        // more of the rows the binary is in (for a Big-M side: enforce the side the
        // point is outside of), then the one nearer the relaxation's value. The
        // relaxation alone does not say: a binary that costs nothing may sit anywhere
        // its rows allow, and where depends on the node solver.
        let value = sol.x.get(branch_on).copied().unwrap_or(0.5);
        let first = if sol.x.is_empty() {
            if value >= 0.5 { 1.0 } else { 0.0 }
        } else {
            let broken = |v: f64| {
                rows_of[branch_on]
                    .iter()
                    .filter(|&&r| {
                        let row = &problem.rows[r];
                        let x = |j: usize| if j == branch_on { v } else { sol.x[j] };
                        row.violation(x) > 1e-7 * (1.0 + row.rhs.abs())
                    })
                    .count()
            };
            match broken(0.0).cmp(&broken(1.0)) {
                Ordering::Less => 0.0,
                Ordering::Greater => 1.0,
                Ordering::Equal if value >= 0.5 => 1.0,
                Ordering::Equal => 0.0,
            }
        };
        let children = [1.0 - first, first].map(|v| {
            let mut fixed = node.fixed.clone();
            fixed.push((branch_on, v));
            Node {
                fixed,
                bound,
                solved: None,
            }
        });
        if best.is_some() {
            best_first.extend(children);
            continue;
        }
        // Diving with no incumbent: both children are solved now and the better one is
        // taken next. Which side keeps the objective down is what the relaxation's
        // value of the binary only hints at, and a dive down the wrong side ends in a
        // poor first incumbent that best-bound search may take hundreds of nodes to beat.
        let mut children = children;
        for child in &mut children {
            if stats.nodes >= settings.node_limit || start.elapsed() >= settings.time_limit {
                break;
            }
            stats.nodes += 1;
            let sol = relax(&child.fixed, &mut stats);
            if matches!(sol.status, NodeStatus::Solved | NodeStatus::Inaccurate) {
                child.bound = sol.bound.max(bound);
            } else if sol.status == NodeStatus::Infeasible {
                child.bound = f64::INFINITY;
            }
            child.solved = Some(sol);
        }
        let [a, b] = children;
        let (worse, better) = if b.bound <= a.bound { (a, b) } else { (b, a) };
        for child in [worse, better] {
            if child.bound < f64::INFINITY {
                depth_first.push(child);
            }
        }
    }
    stats.total_time = start.elapsed();
    let open_bound = best_first
        .iter()
        .chain(&depth_first)
        .map(|n| n.bound)
        .fold(f64::INFINITY, f64::min);
    Ok(match best {
        Some((x, obj)) => {
            let bound = open_bound.min(obj);
            let status = if limit.is_none() && !unresolved {
                Status::Optimal
            } else {
                let gap = if unresolved {
                    f64::INFINITY
                } else {
                    (obj - bound).max(0.0) / obj.abs().max(1.0)
                };
                if gap <= settings.gap_rel {
                    Status::Optimal
                } else {
                    Status::Feasible { gap }
                }
            };
            Solution {
                status,
                x: Some(x),
                objective: obj,
                bound,
                stats,
            }
        }
        None => {
            let status = match limit {
                Some(s) => s,
                None if unresolved => Status::NumericalFailure,
                None => Status::Infeasible,
            };
            Solution {
                status,
                x: None,
                objective: f64::INFINITY,
                bound: open_bound,
                stats,
            }
        }
    })
}
