//! A dense dual active-set node solver (Goldfarb–Idnani) on the relaxation condensed by its
//! equality rows: the MPC's states are substituted out along the dynamics, so a node is a small
//! dense QP in the inputs, slacks and binaries.
//!
//! Why: a closed-loop trial's time is its node relaxations (docs/PERFORMANCE.md), and
//! Clarabel spends most of each on a sparse KKT system about four times the size of the
//! condensed one. The condensing and the Hessian's factor are computed once per problem and
//! shared by every node of its branch and bound; a node only changes which binaries are
//! fixed, which for the dual method is a few more active constraints.
//!
//! Which problems: every equality row must contain a free variable that no earlier equality
//! row contains, with a coefficient not small beside the row's others; the row then defines
//! it (the dynamics `x_{h+1} − A x_h − B u_h = c` define `x_{h+1}`). A problem that is not so, a Hessian that
//! is not positive definite on the condensed variables once regularised, or a node whose
//! iterations fail, is handed to [`ClarabelNode`], so the answer never depends on the shape.

use crate::miqp::{Miqp, Row, Sense};
use crate::node::{ClarabelNode, NodeSolution, NodeSolver, NodeStatus};

/// Curvature added to condensed variables that have almost none (binaries, slacks), about
/// the middle of their box, so the dual method's Hessian is positive definite. The node's
/// bound is lowered by the most the term can add over the node's box, so it stays a valid
/// lower bound.
const REGULARISATION: f64 = 1e-7;
/// Constraint violation tolerated, on rows scaled to unit norm in the condensed variables.
const FEASIBILITY_TOL: f64 = 1e-9;
/// End states kept for warm starts: a dive solves both children of its last node, then
/// goes on from the better.
const STATES_KEPT: usize = 3;

/// The dual active-set node solver, falling back to Clarabel (see the module docs).
#[derive(Clone, Debug, Default)]
pub struct ActiveSetNode {
    cache: Option<Box<Cached>>,
    /// The last few solved nodes' end states, newest first (see [`State`]).
    states: Vec<State>,
    /// Used for what this solver does not handle.
    pub fallback: ClarabelNode,
    /// Relaxations solved here and handed to the fallback.
    pub counts: ActiveSetCounts,
}

/// How many relaxations each solver took.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ActiveSetCounts {
    /// Solved (or proved infeasible) by the active-set method.
    pub active_set: usize,
    /// Handed to Clarabel.
    pub fallback: usize,
    /// Of `active_set`, started from an earlier node's end state.
    pub warm: usize,
}

/// The problem data a cache entry was built from (so a changed problem is never
/// answered from a stale entry).
#[derive(Clone, Debug, PartialEq)]
struct Key {
    lb: Vec<f64>,
    ub: Vec<f64>,
    q: Vec<f64>,
    p: Vec<(usize, usize, f64)>,
    constant: f64,
    rows: Vec<Row>,
}

impl Key {
    fn of(m: &Miqp) -> Self {
        Key {
            lb: m.lb.clone(),
            ub: m.ub.clone(),
            q: m.q.clone(),
            p: m.p.clone(),
            constant: m.constant,
            rows: m.rows.clone(),
        }
    }

    fn matches(&self, m: &Miqp) -> bool {
        self.lb == m.lb
            && self.ub == m.ub
            && self.q == m.q
            && self.p == m.p
            && self.constant == m.constant
            && self.rows == m.rows
    }
}

#[derive(Clone, Debug)]
struct Cached {
    key: Key,
    /// `None` when the problem is not one this solver handles.
    condensed: Option<Condensed>,
}

/// An original variable in the condensed variables y.
#[derive(Clone, Debug)]
enum Var {
    /// Fixed by the problem's own bounds.
    Fixed(f64),
    /// y[k].
    Free(usize),
    /// Defined by an equality row: `expr[k]`.
    Defined(usize),
}

/// A sparse affine expression in y: Σ lin + constant.
#[derive(Clone, Debug, Default)]
struct Expr {
    lin: Vec<(usize, f64)>,
    constant: f64,
}

/// A constraint nᵀy ≥ r with ‖n‖ = 1; r comes per node from `offset` and, for a bound,
/// the node's bound on the original variable.
#[derive(Clone, Debug)]
struct Constraint {
    normal: Vec<(usize, f64)>,
    /// What the constraint came from.
    source: Source,
    /// Whether it is expected inactive (checked once the others hold).
    lazy: bool,
    /// Whether its normal is exactly the previous constraint's negated (the upper
    /// bound after the lower), so a scan can reuse that product.
    negates_previous: bool,
}

#[derive(Clone, Copy, Debug)]
enum Source {
    /// A linear row: r is fixed.
    Row(f64),
    /// Lower bound of original variable j: (lb_j − constant) · scale.
    Lower { var: usize, constant: f64, scale: f64 },
    /// Upper bound: −(ub_j − constant) · scale.
    Upper { var: usize, constant: f64, scale: f64 },
}

#[derive(Clone, Debug)]
struct Condensed {
    vars: Vec<Var>,
    exprs: Vec<Expr>,
    /// The original variable of each y.
    free: Vec<usize>,
    /// Regularisation per y.
    reg: Vec<f64>,
    /// L⁻ᵀ of the regularised Hessian H = LLᵀ, column-major n × n.
    j0: Vec<f64>,
    /// The unconstrained minimiser −H⁻¹g.
    y0: Vec<f64>,
    constraints: Vec<Constraint>,
    /// For each original variable, its (lower, upper) bound constraints.
    bound_of: Vec<Option<(usize, usize)>>,
    /// A row that is violated whatever y is.
    infeasible: bool,
}

fn sparse_dot(a: &[(usize, f64)], y: &[f64]) -> f64 {
    a.iter().map(|&(k, v)| v * y[k]).sum()
}

impl Condensed {
    fn build(m: &Miqp) -> Option<Condensed> {
        let n_all = m.n_vars();
        let mut vars: Vec<Option<Var>> = (0..n_all)
            .map(|j| (m.lb[j] == m.ub[j]).then_some(Var::Fixed(m.lb[j])))
            .collect();
        // Each equality row defines one of the free variables that first appear in it
        // (the largest coefficient: the next state, not an input scaled by dt²/m). Every
        // earlier row then uses only variables defined before it or left free, so the
        // definitions can be substituted in row order.
        let eq: Vec<&Row> = m.rows.iter().filter(|r| r.sense == Sense::Eq).collect();
        let mut first_row: Vec<Option<usize>> = vec![None; n_all];
        for (r, row) in eq.iter().enumerate() {
            for &(j, _) in &row.terms {
                if vars[j].is_none() && first_row[j].is_none() {
                    first_row[j] = Some(r);
                }
            }
        }
        let mut defining: Vec<Option<usize>> = vec![None; n_all];
        let mut pivots = Vec::with_capacity(eq.len());
        for (r, row) in eq.iter().enumerate() {
            let largest = row.terms.iter().fold(0.0_f64, |s, t| s.max(t.1.abs()));
            let (p, a) = row
                .terms
                .iter()
                .copied()
                .filter(|&(j, _)| first_row[j] == Some(r))
                .fold(None, |best: Option<(usize, f64)>, t| match best {
                    Some(b) if b.1.abs() >= t.1.abs() => Some(b),
                    _ => Some(t),
                })?;
            if a.abs() < 1e-3 * largest {
                return None;
            }
            defining[p] = Some(r);
            pivots.push((p, a));
        }
        let mut free = Vec::new();
        for j in 0..n_all {
            if vars[j].is_none() && defining[j].is_none() {
                vars[j] = Some(Var::Free(free.len()));
                free.push(j);
            }
        }
        let n = free.len();
        // Definitions in row order; each may use only what is already known.
        let mut exprs: Vec<Expr> = Vec::new();
        for (row, &(p, a)) in eq.iter().zip(&pivots) {
            let mut dense = vec![0.0; n];
            let mut constant = row.rhs / a;
            for &(j, c) in row.terms.iter().filter(|t| t.0 != p) {
                let c = -c / a;
                match vars[j].as_ref()? {
                    Var::Fixed(v) => constant += c * v,
                    Var::Free(k) => dense[*k] += c,
                    Var::Defined(e) => {
                        let e = &exprs[*e];
                        for &(k, v) in &e.lin {
                            dense[k] += c * v;
                        }
                        constant += c * e.constant;
                    }
                }
            }
            let lin = dense
                .iter()
                .enumerate()
                .filter(|(_, v)| **v != 0.0)
                .map(|(k, v)| (k, *v))
                .collect();
            vars[p] = Some(Var::Defined(exprs.len()));
            exprs.push(Expr { lin, constant });
        }
        let vars: Vec<Var> = vars.into_iter().collect::<Option<_>>()?;
        let expr_of = |j: usize| -> Expr {
            match &vars[j] {
                Var::Fixed(v) => Expr {
                    lin: Vec::new(),
                    constant: *v,
                },
                Var::Free(k) => Expr {
                    lin: vec![(*k, 1.0)],
                    constant: 0.0,
                },
                Var::Defined(e) => exprs[*e].clone(),
            }
        };
        let all: Vec<Expr> = (0..n_all).map(expr_of).collect();
        // Objective in y: ½yᵀHy + gᵀy (+ constant, which the bound does not need).
        let (mut h, mut g) = quadratic_form(&all, &m.p, n);
        for j in 0..n_all {
            for &(k, v) in &all[j].lin {
                g[k] += m.q[j] * v;
            }
        }
        let largest = (0..n).fold(0.0_f64, |s, k| s.max(h[k * n + k]));
        let reg: Vec<f64> = (0..n)
            .map(|k| {
                if h[k * n + k] <= 1e-6 * largest.max(1e-3) {
                    REGULARISATION
                } else {
                    0.0
                }
            })
            .collect();
        // Towards the middle of the box, as an interior-point method's central path
        // would leave such a variable where the objective does not care: pulled to a
        // bound instead, a binary would steer every dive the same way.
        for k in 0..n {
            let j = free[k];
            h[k * n + k] += reg[k];
            g[k] -= reg[k] * 0.5 * (m.lb[j] + m.ub[j]);
        }
        let l = cholesky(&h, n)?;
        let j0 = inverse_transpose_lower(&l, n);
        // y0 = −H⁻¹g = −J0 J0ᵀ g.
        let t: Vec<f64> = (0..n).map(|c| dot(&j0[c * n..(c + 1) * n], &g)).collect();
        let mut y0 = vec![0.0; n];
        for c in 0..n {
            axpy(-t[c], &j0[c * n..(c + 1) * n], &mut y0);
        }
        // Constraints in ≥ form with unit normals.
        let mut constraints = Vec::new();
        let mut infeasible = false;
        for row in m.rows.iter().filter(|r| r.sense != Sense::Eq) {
            let mut dense = vec![0.0; n];
            let mut constant = 0.0;
            for &(j, a) in &row.terms {
                for &(k, v) in &all[j].lin {
                    dense[k] += a * v;
                }
                constant += a * all[j].constant;
            }
            // a·x ≤ b  ⇔  −aᵀy ≥ −(b − c);  a·x ≥ b  ⇔  aᵀy ≥ b − c.
            let sign = if row.sense == Sense::Le { -1.0 } else { 1.0 };
            let norm = dense.iter().map(|v| v * v).sum::<f64>().sqrt();
            let r = sign * (row.rhs - constant);
            if norm <= 1e-12 {
                // 0 ≥ r.
                infeasible |= r > FEASIBILITY_TOL * (1.0 + row.rhs.abs());
                continue;
            }
            let normal = dense
                .iter()
                .enumerate()
                .filter(|(_, v)| **v != 0.0)
                .map(|(k, v)| (k, sign * v / norm))
                .collect();
            constraints.push(Constraint {
                normal,
                source: Source::Row(r / norm),
                lazy: false,
                negates_previous: false,
            });
        }
        let mut bound_of = vec![None; n_all];
        for j in 0..n_all {
            let e = &all[j];
            if matches!(vars[j], Var::Fixed(_)) {
                continue;
            }
            let norm = e.lin.iter().map(|(_, v)| v * v).sum::<f64>().sqrt();
            if norm <= 1e-12 {
                // A defined variable that is a constant: its bounds are rows on nothing.
                infeasible |= e.constant < m.lb[j] - FEASIBILITY_TOL || e.constant > m.ub[j] + FEASIBILITY_TOL;
                continue;
            }
            let scale = 1.0 / norm;
            let lo = constraints.len();
            constraints.push(Constraint {
                normal: e.lin.iter().map(|&(k, v)| (k, v * scale)).collect(),
                source: Source::Lower {
                    var: j,
                    constant: e.constant,
                    scale,
                },
                lazy: m.lazy[j].0,
                negates_previous: false,
            });
            constraints.push(Constraint {
                normal: e.lin.iter().map(|&(k, v)| (k, -v * scale)).collect(),
                source: Source::Upper {
                    var: j,
                    constant: e.constant,
                    scale,
                },
                lazy: m.lazy[j].1,
                negates_previous: true,
            });
            bound_of[j] = Some((lo, lo + 1));
        }
        Some(Condensed {
            vars,
            exprs,
            free,
            reg,
            j0,
            y0,
            constraints,
            bound_of,
            infeasible,
        })
    }

    fn rhs(&self, c: &Constraint, lb: &[f64], ub: &[f64]) -> f64 {
        match c.source {
            Source::Row(r) => r,
            Source::Lower { var, constant, scale } => (lb[var] - constant) * scale,
            Source::Upper { var, constant, scale } => -(ub[var] - constant) * scale,
        }
    }

    fn expand(&self, y: &[f64]) -> Vec<f64> {
        self.vars
            .iter()
            .map(|v| match v {
                Var::Fixed(x) => *x,
                Var::Free(k) => y[*k],
                Var::Defined(e) => self.exprs[*e].constant + sparse_dot(&self.exprs[*e].lin, y),
            })
            .collect()
    }
}

/// ½yᵀHy + gᵀy (less a constant) of the objective's quadratic terms `p`, each variable
/// an affine expression in y; H row-major and symmetric to the bit.
fn quadratic_form(all: &[Expr], p: &[(usize, usize, f64)], n: usize) -> (Vec<f64>, Vec<f64>) {
    let mut h = vec![0.0; n * n];
    let mut g = vec![0.0; n];
    for &(i, j, v) in p {
        let (ei, ej) = (&all[i], &all[j]);
        let w = if i == j { 0.5 * v } else { v };
        // w (eiᵀy + ci)(ejᵀy + cj). Each pair adds the same term to h[a][b] and
        // h[b][a], so the two stay bitwise equal: only the upper one is summed
        // (a diagonal cell takes the term twice, as before), and mirrored below.
        if i == j {
            // A squared state: ei's terms sorted and distinct, so each upper cell
            // takes its pair's two terms in the order the general loop adds them,
            // (w va) vb and then (w vb) va, with no branch or index arithmetic in
            // the way; the same sums to the bit, in the build's costliest loop.
            debug_assert!(ei.lin.windows(2).all(|p| p[0].0 < p[1].0));
            let wl: Vec<f64> = ei.lin.iter().map(|&(_, v)| w * v).collect();
            for (ia, &(a, va)) in ei.lin.iter().enumerate() {
                let wa = wl[ia];
                let row = &mut h[a * n..(a + 1) * n];
                let t = wa * va;
                row[a] += t;
                row[a] += t;
                for (&(b, vb), &wb) in ei.lin[ia + 1..].iter().zip(&wl[ia + 1..]) {
                    row[b] = (row[b] + wa * vb) + wb * va;
                }
                g[a] += wa * ej.constant;
            }
            for (&(b, _), &wb) in ej.lin.iter().zip(&wl) {
                g[b] += wb * ei.constant;
            }
            continue;
        }
        add_product(&mut h, &mut g, ei, ej, w, n);
    }
    mirror(&mut h, n);
    (h, g)
}

/// w (eiᵀy + ci)(ejᵀy + cj) added to the upper triangle of H and to g, term by term.
fn add_product(h: &mut [f64], g: &mut [f64], ei: &Expr, ej: &Expr, w: f64, n: usize) {
    for &(a, va) in &ei.lin {
        for &(b, vb) in &ej.lin {
            let t = w * va * vb;
            let cell = if a <= b { a * n + b } else { b * n + a };
            h[cell] += t;
            if a == b {
                h[cell] += t;
            }
        }
        g[a] += w * va * ej.constant;
    }
    for &(b, vb) in &ej.lin {
        g[b] += w * vb * ei.constant;
    }
}

/// H's lower triangle copied from its upper one.
fn mirror(h: &mut [f64], n: usize) {
    for a in 0..n {
        for b in a + 1..n {
            h[b * n + a] = h[a * n + b];
        }
    }
}

/// Lower Cholesky factor of a row-major symmetric matrix, or `None` if it is not positive
/// definite to working precision.
fn cholesky(a: &[f64], n: usize) -> Option<Vec<f64>> {
    let mut l = vec![0.0; n * n];
    for i in 0..n {
        for j in 0..=i {
            let s = dot(&l[i * n..i * n + j], &l[j * n..j * n + j]);
            if i == j {
                let d = a[i * n + i] - s;
                if !d.is_finite() || d <= 1e-14 * a[i * n + i].abs().max(1e-300) {
                    return None;
                }
                l[i * n + i] = d.sqrt();
            } else {
                l[i * n + j] = (a[i * n + j] - s) / l[j * n + j];
            }
        }
    }
    Some(l)
}

/// L⁻ᵀ (upper triangular), column-major, from a lower-triangular row-major L.
fn inverse_transpose_lower(l: &[f64], n: usize) -> Vec<f64> {
    // Row c of X = L⁻¹ solves xᵀ Lᵀ = e_cᵀ, i.e. L x = e_c read as a column; and
    // column c of L⁻ᵀ is row c of L⁻¹, so X row-major is L⁻ᵀ column-major.
    let mut x = vec![0.0; n * n];
    for c in 0..n {
        // Column c of L⁻¹ (lower: entries c…n), kept in `col`.
        let mut col = vec![0.0; n];
        for i in c..n {
            let s = dot(&l[i * n + c..i * n + i], &col[c..i]);
            let rhs = if i == c { 1.0 } else { 0.0 };
            col[i] = (rhs - s) / l[i * n + i];
        }
        for i in c..n {
            x[i * n + c] = col[i];
        }
    }
    x
}

/// Σ aᵢbᵢ in four lanes (the compiler may not reorder a float sum itself).
fn dot(a: &[f64], b: &[f64]) -> f64 {
    let (ca, cb) = (a.chunks_exact(4), b.chunks_exact(4));
    let tail: f64 = ca.remainder().iter().zip(cb.remainder()).map(|(x, y)| x * y).sum();
    let mut acc = [0.0; 4];
    for (x, y) in ca.zip(cb) {
        for k in 0..4 {
            acc[k] += x[k] * y[k];
        }
    }
    (acc[0] + acc[1]) + (acc[2] + acc[3]) + tail
}

/// y += a x.
fn axpy(a: f64, x: &[f64], y: &mut [f64]) {
    for (yi, xi) in y.iter_mut().zip(x) {
        *yi += a * xi;
    }
}

/// What the dual method ended with.
enum Outcome {
    Optimal(Vec<f64>),
    Infeasible,
    /// Numerical trouble (an iteration limit, lost rank, a non-finite iterate): for the fallback.
    Failed,
}

/// Goldfarb–Idnani on min ½yᵀHy + gᵀy s.t. the node's equalities and inequalities, with
/// J0 = L⁻ᵀ and y0 = −H⁻¹g given.
#[derive(Clone, Debug)]
struct Dual {
    n: usize,
    /// J, column-major: J Jᵀ = H⁻¹, and Jᵀ N = [R; 0] for the active normals N.
    j: Vec<f64>,
    /// R, row-major upper triangular (the first q columns are used).
    r: Vec<f64>,
    /// Active constraints (ids) and their multipliers, in R's column order.
    active: Vec<usize>,
    u: Vec<f64>,
    is_eq: Vec<bool>,
}

impl Dual {
    /// d = Jᵀ n.
    fn jt_times(&self, normal: &[(usize, f64)], d: &mut Vec<f64>) {
        let n = self.n;
        d.clear();
        d.extend((0..n).map(|c| {
            let col = &self.j[c * n..(c + 1) * n];
            normal.iter().map(|&(i, v)| v * col[i]).sum::<f64>()
        }));
    }

    /// z = J₂ d₂ (columns q…n) and r = R⁻¹ d₁.
    fn directions(&self, d: &[f64], z: &mut Vec<f64>, r: &mut Vec<f64>) {
        let (n, q) = (self.n, self.active.len());
        z.clear();
        z.resize(n, 0.0);
        // Four columns a pass: each z[i] takes its terms in the column order the plain
        // column-by-column axpy gives, so the sums are the same to the bit, with a
        // quarter of the passes over z (the method's costliest loop, docs/PERFORMANCE.md).
        let mut c = q;
        while c + 4 <= n {
            let col = |k: usize| &self.j[k * n..(k + 1) * n];
            let (j0, j1, j2, j3) = (col(c), col(c + 1), col(c + 2), col(c + 3));
            let (d0, d1, d2, d3) = (d[c], d[c + 1], d[c + 2], d[c + 3]);
            for ((((zi, a), b), e), f) in z.iter_mut().zip(j0).zip(j1).zip(j2).zip(j3) {
                *zi = (((*zi + d0 * a) + d1 * b) + d2 * e) + d3 * f;
            }
            c += 4;
        }
        for c in c..n {
            axpy(d[c], &self.j[c * n..(c + 1) * n], z);
        }
        r.clear();
        r.resize(q, 0.0);
        for i in (0..q).rev() {
            let s = dot(&self.r[i * n + i + 1..i * n + q], &r[i + 1..q]);
            r[i] = (d[i] - s) / self.r[i * n + i];
        }
    }

    /// A Givens rotation of J's columns a < b (J column-major) by (c, s).
    fn rotate_j(&mut self, a: usize, b: usize, c: f64, s: f64) {
        let n = self.n;
        let (left, right) = self.j.split_at_mut(b * n);
        let (ca, cb) = (&mut left[a * n..(a + 1) * n], &mut right[..n]);
        for (x, y) in ca.iter_mut().zip(cb.iter_mut()) {
            let (u, v) = (*x, *y);
            *x = c * u + s * v;
            *y = -s * u + c * v;
        }
    }

    /// Adds constraint `id`, whose d = Jᵀn was computed before the step.
    fn add(&mut self, id: usize, d: &mut [f64], eq: bool, multiplier: f64) -> bool {
        let (n, q) = (self.n, self.active.len());
        for k in (q + 1..n).rev() {
            let (a, b) = (d[k - 1], d[k]);
            if b == 0.0 {
                continue;
            }
            let h = givens_norm(a, b);
            let (c, s) = (a / h, b / h);
            d[k - 1] = h;
            d[k] = 0.0;
            self.rotate_j(k - 1, k, c, s);
        }
        if d[q].abs() <= 1e-13 * d.iter().fold(0.0_f64, |m, v| m.max(v.abs())).max(1e-300) {
            return false;
        }
        for i in 0..=q {
            self.r[i * n + q] = d[i];
        }
        self.active.push(id);
        self.u.push(multiplier);
        self.is_eq.push(eq);
        true
    }

    /// Drops the active constraint at position `l`, restoring R's triangle.
    fn drop(&mut self, l: usize) {
        let n = self.n;
        let q = self.active.len();
        self.active.remove(l);
        self.u.remove(l);
        self.is_eq.remove(l);
        // Columns l+1…q−1 move one left. R is upper Hessenberg at most, so
        // rows q and below are zero in every used column: moving each of the
        // first q rows' segment is the whole move, and is contiguous, where
        // a column at a time strode through all n rows (15 % of a trial).
        for i in 0..q {
            let row = i * n;
            self.r.copy_within(row + l + 1..row + q, row + l);
            self.r[row + q - 1] = 0.0;
        }
        // R is upper Hessenberg from column l: rotate rows (k, k+1).
        for k in l..q - 1 {
            let (a, b) = (self.r[k * n + k], self.r[(k + 1) * n + k]);
            if b == 0.0 {
                continue;
            }
            let h = givens_norm(a, b);
            let (c, s) = (a / h, b / h);
            for col in k..q - 1 {
                let (x, y) = (self.r[k * n + col], self.r[(k + 1) * n + col]);
                self.r[k * n + col] = c * x + s * y;
                self.r[(k + 1) * n + col] = -s * x + c * y;
            }
            self.r[(k + 1) * n + k] = 0.0;
            self.rotate_j(k, k + 1, c, s);
        }
    }
}

/// √(a² + b²) for a Givens rotation. `f64::hypot` guards against overflow
/// and underflow that the node's entries (a few orders of magnitude about 1)
/// never reach, and took 4.6 % of a trial (docs/PERFORMANCE.md); where the
/// plain form does fall outside the normal range, `hypot` is still used.
fn givens_norm(a: f64, b: f64) -> f64 {
    let h = (a * a + b * b).sqrt();
    if h.is_normal() && h < 1e150 { h } else { a.hypot(b) }
}

/// Where a solved node's dual method ended: a child that only tightens bounds that are
/// not active here can start from it, dual feasible, instead of from the unconstrained
/// minimiser.
#[derive(Clone, Debug)]
struct State {
    lb: Vec<f64>,
    ub: Vec<f64>,
    y: Vec<f64>,
    dual: Dual,
    /// Active, or implied by an active equality.
    skip: Vec<bool>,
}

impl State {
    /// Whether a node with bounds `lb`, `ub` may start here.
    fn admits(&self, cd: &Condensed, lb: &[f64], ub: &[f64]) -> bool {
        (0..lb.len()).all(|j| {
            let (lo_same, hi_same) = (lb[j] == self.lb[j], ub[j] == self.ub[j]);
            if lo_same && hi_same {
                return true;
            }
            if lb[j] < self.lb[j] || ub[j] > self.ub[j] {
                return false;
            }
            match cd.bound_of[j] {
                Some((lo, hi)) => (lo_same || !self.skip[lo]) && (hi_same || !self.skip[hi]),
                None => false,
            }
        })
    }
}

fn dual_solve(
    cd: &Condensed,
    lb: &[f64],
    ub: &[f64],
    fixed: &[(usize, f64)],
    warm: Option<&State>,
) -> (Outcome, u32, Option<State>) {
    let n = cd.free.len();
    let m = cd.constraints.len();
    let rhs: Vec<f64> = cd.constraints.iter().map(|c| cd.rhs(c, lb, ub)).collect();
    let mut iterations = 0u32;
    let limit = 10 * (n + m) as u32 + 100;
    let (mut d, mut z, mut r) = (Vec::with_capacity(n), Vec::with_capacity(n), Vec::with_capacity(n));
    let (mut dual, mut y, mut skip) = match warm {
        Some(w) => (w.dual.clone(), w.y.clone(), w.skip.clone()),
        None => {
            let mut dual = Dual {
                n,
                j: cd.j0.clone(),
                r: vec![0.0; n * n],
                active: Vec::new(),
                u: Vec::new(),
                is_eq: Vec::new(),
            };
            let mut y = cd.y0.clone();
            let mut skip = vec![false; m];
            // Equalities: a fixed variable is its lower-bound constraint held with equality.
            for &(var, _) in fixed {
                let Some((lo, hi)) = cd.bound_of[var] else {
                    continue;
                };
                skip[lo] = true;
                skip[hi] = true;
                let c = &cd.constraints[lo];
                let s = sparse_dot(&c.normal, &y) - rhs[lo];
                dual.jt_times(&c.normal, &mut d);
                dual.directions(&d, &mut z, &mut r);
                let zn = sparse_dot(&c.normal, &z);
                if zn <= 1e-14 * d.iter().map(|v| v * v).sum::<f64>() {
                    // Dependent on the equalities already held.
                    if s.abs() > FEASIBILITY_TOL {
                        return (Outcome::Infeasible, iterations, None);
                    }
                    continue;
                }
                let t = -s / zn;
                for i in 0..n {
                    y[i] += t * z[i];
                }
                // Equality multipliers are free, and the later steps keep them consistent;
                // their value is never used for a drop.
                if !dual.add(lo, &mut d, true, t) {
                    return (Outcome::Failed, iterations, None);
                }
                iterations += 1;
            }
            (dual, y, skip)
        }
    };
    let mut scan_lazy = false;
    // The constraints the last full scan found violated: the next ones to add are
    // looked for among them first, and only when none is still violated are all
    // scanned again. The answer is the same (it ends on a full scan); the scans are
    // what a step costs most otherwise.
    let mut candidates: Vec<usize> = Vec::new();
    loop {
        let violation = |i: usize, y: &[f64]| sparse_dot(&cd.constraints[i].normal, y) - rhs[i];
        let mut worst: Option<(usize, f64)> = None;
        candidates.retain(|&i| {
            if skip[i] {
                return false;
            }
            let s = violation(i, &y);
            if s < -FEASIBILITY_TOL {
                if worst.is_none_or(|(_, w)| s < w) {
                    worst = Some((i, s));
                }
                true
            } else {
                false
            }
        });
        if worst.is_none() {
            // The last product nᵀy computed, and for which constraint: an upper bound's
            // is its lower bound's negated, exactly (negation commutes with rounding).
            let mut last: Option<(usize, f64)> = None;
            for (i, c) in cd.constraints.iter().enumerate() {
                if skip[i] || (c.lazy && !scan_lazy) {
                    continue;
                }
                let product = match last {
                    Some((k, p)) if c.negates_previous && k + 1 == i => -p,
                    _ => sparse_dot(&c.normal, &y),
                };
                last = Some((i, product));
                let s = product - rhs[i];
                if s < -FEASIBILITY_TOL {
                    candidates.push(i);
                    if worst.is_none_or(|(_, w)| s < w) {
                        worst = Some((i, s));
                    }
                }
            }
        }
        let Some((p, _)) = worst else {
            if !scan_lazy {
                scan_lazy = true;
                continue;
            }
            // Active bounds on condensed variables hold exactly (a slack started far out
            // would otherwise keep the rounding of its way back).
            let mut out = y.clone();
            for &id in &dual.active {
                let c = &cd.constraints[id];
                if let (Source::Lower { var, .. } | Source::Upper { var, .. }, [(k, _)]) =
                    (c.source, c.normal.as_slice())
                    && matches!(cd.vars[var], Var::Free(_))
                {
                    out[*k] = if matches!(c.source, Source::Lower { .. }) {
                        lb[var]
                    } else {
                        ub[var]
                    };
                }
            }
            let state = State {
                lb: lb.to_vec(),
                ub: ub.to_vec(),
                y,
                dual,
                skip,
            };
            return (Outcome::Optimal(out), iterations, Some(state));
        };
        let normal = &cd.constraints[p].normal;
        let mut u_p = 0.0;
        loop {
            iterations += 1;
            if iterations > limit {
                return (Outcome::Failed, iterations, None);
            }
            let s = sparse_dot(normal, &y) - rhs[p];
            dual.jt_times(normal, &mut d);
            dual.directions(&d, &mut z, &mut r);
            let zn = sparse_dot(normal, &z);
            let d2: f64 = d[dual.active.len()..].iter().map(|v| v * v).sum();
            let full = if zn > 1e-14 * d.iter().map(|v| v * v).sum::<f64>() && d2 > 0.0 {
                Some(-s / zn)
            } else {
                None
            };
            // The largest dual step that keeps the inequality multipliers non-negative.
            let mut partial: Option<(f64, usize)> = None;
            for (k, &rk) in r.iter().enumerate() {
                if !dual.is_eq[k] && rk > 0.0 {
                    let t = dual.u[k] / rk;
                    if partial.is_none_or(|(b, _)| t < b) {
                        partial = Some((t, k));
                    }
                }
            }
            match (full, partial) {
                (None, None) => return (Outcome::Infeasible, iterations, None),
                (None, Some((t, l))) => {
                    // Dual step only: the constraint is dependent on the active ones.
                    for (k, rk) in r.iter().enumerate() {
                        dual.u[k] -= t * rk;
                    }
                    u_p += t;
                    skip[dual.active[l]] = false;
                    dual.drop(l);
                }
                (Some(t2), partial) => {
                    let (t, drop_at) = match partial {
                        Some((t1, l)) if t1 < t2 => (t1, Some(l)),
                        _ => (t2, None),
                    };
                    for i in 0..n {
                        y[i] += t * z[i];
                    }
                    for (k, rk) in r.iter().enumerate() {
                        dual.u[k] -= t * rk;
                    }
                    u_p += t;
                    match drop_at {
                        None => {
                            if !dual.add(p, &mut d, false, u_p) {
                                return (Outcome::Failed, iterations, None);
                            }
                            skip[p] = true;
                            break;
                        }
                        Some(l) => {
                            skip[dual.active[l]] = false;
                            dual.drop(l);
                        }
                    }
                }
            }
            if !y.iter().all(|v| v.is_finite()) {
                return (Outcome::Failed, iterations, None);
            }
        }
    }
}

impl NodeSolver for ActiveSetNode {
    fn solve(&mut self, problem: &Miqp, lb: &[f64], ub: &[f64]) -> NodeSolution {
        if self.cache.as_ref().is_none_or(|c| !c.key.matches(problem)) {
            self.states.clear();
            self.cache = Some(Box::new(Cached {
                key: Key::of(problem),
                condensed: Condensed::build(problem),
            }));
        }
        let Some(cd) = self.cache.as_ref().and_then(|c| c.condensed.as_ref()) else {
            self.counts.fallback += 1;
            return self.fallback.solve(problem, lb, ub);
        };
        if cd.infeasible {
            self.counts.active_set += 1;
            return infeasible(0);
        }
        // The node may only tighten free variables' bounds; newly fixed ones become equalities.
        let mut fixed = Vec::new();
        for j in 0..problem.n_vars() {
            match cd.vars[j] {
                Var::Fixed(v) if lb[j] != v || ub[j] != v => {
                    self.counts.fallback += 1;
                    return self.fallback.solve(problem, lb, ub);
                }
                Var::Fixed(_) => {}
                _ if lb[j] > ub[j] => {
                    self.counts.active_set += 1;
                    return infeasible(0);
                }
                _ if lb[j] == ub[j] => fixed.push((j, lb[j])),
                _ => {}
            }
        }
        let warm = self.states.iter().position(|s| s.admits(cd, lb, ub));
        let (outcome, iterations, state) = dual_solve(cd, lb, ub, &fixed, warm.map(|k| &self.states[k]));
        if warm.is_some() {
            self.counts.warm += 1;
        }
        if let Some(state) = state {
            self.states.truncate(STATES_KEPT - 1);
            self.states.insert(0, state);
        }
        match outcome {
            Outcome::Optimal(y) => {
                self.counts.active_set += 1;
                let mut x = cd.expand(&y);
                for &(j, v) in &fixed {
                    x[j] = v;
                }
                let objective = problem.objective(&x);
                // The regularised optimum less the most the regularisation adds on the box.
                let (mut added, mut most) = (0.0, 0.0);
                for (k, &e) in cd.reg.iter().enumerate() {
                    if e > 0.0 {
                        let j = cd.free[k];
                        let centre = 0.5 * (problem.lb[j] + problem.ub[j]);
                        added += 0.5 * e * (y[k] - centre).powi(2);
                        most += 0.5 * e * (lb[j] - centre).abs().max((ub[j] - centre).abs()).powi(2);
                    }
                }
                NodeSolution {
                    status: NodeStatus::Solved,
                    x,
                    objective,
                    bound: objective + added - most,
                    iterations,
                }
            }
            Outcome::Infeasible => {
                self.counts.active_set += 1;
                infeasible(iterations)
            }
            Outcome::Failed => {
                self.counts.fallback += 1;
                self.fallback.solve(problem, lb, ub)
            }
        }
    }
}

fn infeasible(iterations: u32) -> NodeSolution {
    NodeSolution {
        status: NodeStatus::Infeasible,
        x: Vec::new(),
        objective: f64::INFINITY,
        bound: f64::INFINITY,
        iterations,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// `quadratic_form` without its fast path for squares: every term through
    /// `add_product`, the order the fast path must keep.
    fn quadratic_form_plain(all: &[Expr], p: &[(usize, usize, f64)], n: usize) -> (Vec<f64>, Vec<f64>) {
        let mut h = vec![0.0; n * n];
        let mut g = vec![0.0; n];
        for &(i, j, v) in p {
            let (ei, ej) = (&all[i], &all[j]);
            let w = if i == j { 0.5 * v } else { v };
            add_product(&mut h, &mut g, ei, ej, w, n);
        }
        mirror(&mut h, n);
        (h, g)
    }

    fn bits(v: &[f64]) -> Vec<u64> {
        v.iter().map(|x| x.to_bits()).collect()
    }

    #[test]
    fn the_quadratic_form_is_the_general_loops_to_the_bit() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        for n in [1, 4, 9, 30] {
            // Sparse sorted expressions, as condensing makes them, and some plain variables.
            let all: Vec<Expr> = (0..2 * n)
                .map(|_| {
                    let mut lin = Vec::new();
                    for k in 0..n {
                        if rng.random_bool(0.6) {
                            lin.push((k, rng.random_range(-3.0..3.0)));
                        }
                    }
                    Expr {
                        lin,
                        constant: rng.random_range(-1.0..1.0),
                    }
                })
                .collect();
            let mut p: Vec<(usize, usize, f64)> = Vec::new();
            for _ in 0..4 * n {
                let i = rng.random_range(0..all.len());
                let j = if rng.random_bool(0.5) {
                    i
                } else {
                    rng.random_range(0..all.len())
                };
                p.push((i, j, rng.random_range(0.0..10.0)));
            }
            let (h, g) = quadratic_form(&all, &p, n);
            let (h0, g0) = quadratic_form_plain(&all, &p, n);
            assert_eq!(bits(&h), bits(&h0), "H, n {n}");
            assert_eq!(bits(&g), bits(&g0), "g, n {n}");
        }
    }

    #[test]
    fn the_directions_are_the_column_by_column_sums_to_the_bit() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        for (n, q) in [(1, 0), (5, 0), (5, 2), (8, 3), (13, 13), (61, 20), (61, 57)] {
            let j: Vec<f64> = (0..n * n).map(|_| rng.random_range(-1.0..1.0)).collect();
            let mut r = vec![0.0; n * n];
            for i in 0..q {
                r[i * n + i] = rng.random_range(0.5..2.0);
                for c in i + 1..q {
                    r[i * n + c] = rng.random_range(-1.0..1.0);
                }
            }
            let dual = Dual {
                n,
                j: j.clone(),
                r: r.clone(),
                active: (0..q).collect(),
                u: vec![0.0; q],
                is_eq: vec![false; q],
            };
            let d: Vec<f64> = (0..n).map(|_| rng.random_range(-1.0..1.0)).collect();
            let (mut z, mut rr) = (Vec::new(), Vec::new());
            dual.directions(&d, &mut z, &mut rr);
            let mut z0 = vec![0.0; n];
            for c in q..n {
                axpy(d[c], &j[c * n..(c + 1) * n], &mut z0);
            }
            assert_eq!(bits(&z), bits(&z0), "z, n {n}, q {q}");
            // And R r = d₁, as the back substitution promises.
            for i in 0..q {
                let back: f64 = (i..q).map(|c| r[i * n + c] * rr[c]).sum();
                assert!((back - d[i]).abs() < 1e-9, "row {i}: {back} against {}", d[i]);
            }
        }
    }
}
