//! A mixed-integer quadratic program in one plain form: ½xᵀPx + qᵀx + c over bounded variables,
//! some binary, subject to sparse linear rows.

/// The sense of a linear row.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Sense {
    /// a·x = rhs.
    Eq,
    /// a·x ≤ rhs.
    Le,
    /// a·x ≥ rhs.
    Ge,
}

/// One sparse linear row.
#[derive(Clone, Debug, PartialEq)]
pub struct Row {
    /// Name, for export and messages.
    pub name: String,
    /// (variable index, coefficient), each variable at most once.
    pub terms: Vec<(usize, f64)>,
    /// Equality or inequality.
    pub sense: Sense,
    /// Right-hand side.
    pub rhs: f64,
}

impl Row {
    /// How far the row is from holding when variable j has the value `x(j)`
    /// (0 or less when it holds).
    pub fn violation(&self, x: impl Fn(usize) -> f64) -> f64 {
        let ax: f64 = self.terms.iter().map(|&(j, a)| a * x(j)).sum();
        match self.sense {
            Sense::Eq => (ax - self.rhs).abs(),
            Sense::Le => ax - self.rhs,
            Sense::Ge => self.rhs - ax,
        }
    }
}

/// The problem. Every bound is finite: Big-M rows and the node solver need
/// them so.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct Miqp {
    /// Variable names.
    pub names: Vec<String>,
    /// Lower bounds.
    pub lb: Vec<f64>,
    /// Upper bounds.
    pub ub: Vec<f64>,
    /// Indices of the binary variables (each bound 0 or 1).
    pub binaries: Vec<usize>,
    /// Linear objective q.
    pub q: Vec<f64>,
    /// Upper triangle of P as (row ≤ col, value), merged.
    pub p: Vec<(usize, usize, f64)>,
    /// Constant objective term.
    pub constant: f64,
    /// The linear rows.
    pub rows: Vec<Row>,
    /// Set when presolve proved the problem infeasible without solving it.
    pub infeasible: Option<String>,
    /// Per variable, whether its (lower, upper) bound is lazy: implied by the
    /// rows (a reachable box implied by the rate limits) or expected
    /// inactive. A lazy bound is part of the problem (and exported), but the
    /// node solver leaves it out, checks the solution against it, and solves
    /// again with it only if it is violated; so the result is exact either way.
    pub lazy: Vec<(bool, bool)>,
}

impl Miqp {
    /// Number of variables.
    pub fn n_vars(&self) -> usize {
        self.names.len()
    }

    /// Adds a variable and returns its index.
    pub fn add_var(&mut self, name: impl Into<String>, lb: f64, ub: f64, binary: bool) -> usize {
        self.names.push(name.into());
        self.lb.push(lb);
        self.ub.push(ub);
        self.q.push(0.0);
        self.lazy.push((false, false));
        let i = self.names.len() - 1;
        if binary {
            self.binaries.push(i);
        }
        i
    }

    /// Marks variable `j`'s lower and/or upper bound as lazy (see [`Miqp::lazy`]).
    /// A `j` past the variables grows `lazy` to it, which [`Miqp::check`]
    /// then refuses by its length, rather than panicking here.
    pub fn set_lazy(&mut self, j: usize, lower: bool, upper: bool) {
        if j >= self.lazy.len() {
            self.lazy.resize(j + 1, (false, false));
        }
        self.lazy[j] = (lower, upper);
    }

    /// Adds a row; terms on the same variable are summed.
    pub fn add_row(&mut self, name: impl Into<String>, terms: &[(usize, f64)], sense: Sense, rhs: f64) {
        let mut merged: Vec<(usize, f64)> = Vec::with_capacity(terms.len());
        for &(j, a) in terms {
            match merged.iter_mut().find(|(k, _)| *k == j) {
                Some(entry) => entry.1 += a,
                None => merged.push((j, a)),
            }
        }
        merged.retain(|&(_, a)| a != 0.0);
        self.rows.push(Row {
            name: name.into(),
            terms: merged,
            sense,
            rhs,
        });
    }

    /// Adds `value` to P[i][j] and P[j][i] (one upper-triangle entry; a
    /// diagonal entry is added once).
    pub fn add_p(&mut self, i: usize, j: usize, value: f64) {
        let (r, c) = if i <= j { (i, j) } else { (j, i) };
        match self.p.iter_mut().find(|(a, b, _)| *a == r && *b == c) {
            Some(entry) => entry.2 += value,
            None => self.p.push((r, c, value)),
        }
    }

    /// Adds w (x_i − x_j − d)² to the objective (j = None: w (x_i − d)²).
    /// An index past the variables leaves its P entry, which
    /// [`Miqp::check`] then refuses by index, rather than panicking here.
    pub fn add_square(&mut self, w: f64, i: usize, j: Option<usize>, d: f64) {
        self.add_p(i, i, 2.0 * w);
        if let Some(q) = self.q.get_mut(i) {
            *q -= 2.0 * w * d;
        }
        if let Some(j) = j {
            self.add_p(j, j, 2.0 * w);
            self.add_p(i, j, -2.0 * w);
            if let Some(q) = self.q.get_mut(j) {
                *q += 2.0 * w * d;
            }
        }
        self.constant += w * d * d;
    }

    /// ½xᵀPx + qᵀx + c; NaN when `x` is not one value per variable or the
    /// problem indexes past it (a problem [`Miqp::check`] refuses).
    pub fn objective(&self, x: &[f64]) -> f64 {
        if x.len() != self.n_vars() || x.len() != self.q.len() {
            return f64::NAN;
        }
        let x = |i: usize| x.get(i).copied().unwrap_or(f64::NAN);
        let mut v = self.constant;
        for (i, qi) in self.q.iter().enumerate() {
            v += qi * x(i);
        }
        for &(i, j, p) in &self.p {
            v += if i == j { 0.5 * p * x(i) * x(i) } else { p * x(i) * x(j) };
        }
        v
    }

    /// The largest violation of any row or bound at `x` (0 when feasible);
    /// infinite when `x` is not one value per variable or a row indexes
    /// past it.
    pub fn max_violation(&self, x: &[f64]) -> f64 {
        if x.len() != self.n_vars() || x.len() != self.lb.len() || x.len() != self.ub.len() {
            return f64::INFINITY;
        }
        let mut worst = 0.0_f64;
        for (i, &xi) in x.iter().enumerate() {
            worst = worst.max(self.lb[i] - xi).max(xi - self.ub[i]);
        }
        for row in &self.rows {
            if row.terms.iter().any(|(j, _)| *j >= x.len()) {
                return f64::INFINITY;
            }
            worst = worst.max(row.violation(|j| x[j]));
        }
        worst
    }

    /// Checks the problem is well formed: one bound, cost and laziness per
    /// variable, finite data, lb ≤ ub, binaries bounded by 0 or 1, indices in range,
    /// no variable twice in a row or P entry twice, and a P that passes the
    /// necessary tests of convexity (a non-negative diagonal and every 2 × 2
    /// principal minor P_ii P_jj − P_ij² ≥ 0). Those tests are not sufficient; a
    /// full one would cost a factorization per solve, and the node solvers
    /// assume P positive semidefinite.
    pub fn check(&self) -> Result<(), String> {
        let n = self.n_vars();
        for (what, len) in [
            ("lb", self.lb.len()),
            ("ub", self.ub.len()),
            ("q", self.q.len()),
            ("lazy", self.lazy.len()),
        ] {
            if len != n {
                return Err(format!("`{what}` has {len} entries for the {n} variables"));
            }
        }
        for i in 0..n {
            if !(self.lb[i].is_finite() && self.ub[i].is_finite() && self.lb[i] <= self.ub[i]) {
                return Err(format!(
                    "variable `{}` has bounds [{}, {}]",
                    self.names[i], self.lb[i], self.ub[i]
                ));
            }
            if !self.q[i].is_finite() {
                return Err(format!(
                    "variable `{}` has objective coefficient {}",
                    self.names[i], self.q[i]
                ));
            }
        }
        for &b in &self.binaries {
            if b >= n {
                return Err(format!("binary index {b} is not one of the {n} variables"));
            }
            // A binary's bounds are 0 or 1 each: between them the branch
            // and bound would fix it to a value outside them.
            if ![self.lb[b], self.ub[b]].iter().all(|v| *v == 0.0 || *v == 1.0) {
                return Err(format!(
                    "binary `{}` has bounds [{}, {}]",
                    self.names[b], self.lb[b], self.ub[b]
                ));
            }
        }
        // The row each variable was last seen in, to find one named twice.
        let mut seen_in = vec![usize::MAX; n];
        for (r, row) in self.rows.iter().enumerate() {
            if !row.rhs.is_finite() || row.terms.iter().any(|(j, a)| !a.is_finite() || *j >= n) {
                return Err(format!(
                    "row `{}` has a non-finite coefficient or a bad index",
                    row.name
                ));
            }
            for &(j, _) in &row.terms {
                if seen_in[j] == r {
                    return Err(format!(
                        "row `{}` has variable `{}` twice; sum its terms (Miqp::add_row does)",
                        row.name, self.names[j]
                    ));
                }
                seen_in[j] = r;
            }
        }
        if self.p.iter().any(|(i, j, v)| !v.is_finite() || i > j || *j >= n) || !self.constant.is_finite() {
            return Err(
                "the quadratic objective is not finite, not upper-triangular or indexes past the variables".into(),
            );
        }
        let mut entries: Vec<(usize, usize)> = self.p.iter().map(|&(i, j, _)| (i, j)).collect();
        entries.sort_unstable();
        if let Some(w) = entries.windows(2).find(|w| w[0] == w[1]) {
            let (i, j) = w[0];
            return Err(format!(
                "P[{}][{}] (`{}`, `{}`) is given twice; merge it (Miqp::add_p does)",
                i, j, self.names[i], self.names[j]
            ));
        }
        let mut diagonal = vec![0.0; n];
        for &(i, j, v) in &self.p {
            if i == j {
                diagonal[i] = v;
            }
        }
        if let Some(i) = diagonal.iter().position(|&d| d < 0.0) {
            return Err(format!(
                "P[{i}][{i}] = {} (`{}`) is negative, so the objective is not convex",
                diagonal[i], self.names[i]
            ));
        }
        for &(i, j, v) in &self.p {
            let product = diagonal[i] * diagonal[j];
            // Relative slack: a sum of squares such as w (x_i − x_j)² gives a minor of exactly 0.
            if i != j && v * v - product > 1e-9 * product.max(v * v) {
                return Err(format!(
                    "P's 2 × 2 minor on `{}` and `{}` is {} < 0 (P_ij = {v}), so the objective is not convex",
                    self.names[i],
                    self.names[j],
                    product - v * v
                ));
            }
        }
        Ok(())
    }
}
