//! Free-MPS export of a MIQP, and the reader that proves the export round-trips.
//!
//! Conventions, as Gurobi and SCIP read them: the objective is ½xᵀPx + qᵀx
//! with QUADOBJ listing one triangle of P; binaries sit between
//! `MARKER INTORG` / `INTEND` markers and have explicit bounds [0, 1]; every
//! variable has explicit bounds; the objective constant c is written as the
//! RHS of the objective row with its sign flipped (the offset is −RHS).

use crate::error::SolverError;
use crate::miqp::{Miqp, Sense};
use std::collections::HashMap;
use std::fmt::Write as _;

const OBJ: &str = "obj";

/// A name with whitespace replaced, since MPS fields are whitespace-separated.
fn clean(name: &str) -> String {
    name.chars().map(|c| if c.is_whitespace() { '_' } else { c }).collect()
}

/// The problem as free MPS text.
pub fn write(problem: &Miqp, name: &str) -> String {
    let mut out = String::new();
    let _ = writeln!(out, "NAME {}", clean(name));
    out.push_str("ROWS\n");
    let _ = writeln!(out, " N {OBJ}");
    for row in &problem.rows {
        let s = match row.sense {
            Sense::Eq => "E",
            Sense::Le => "L",
            Sense::Ge => "G",
        };
        let _ = writeln!(out, " {s} {}", clean(&row.name));
    }
    // Column-wise coefficients.
    let mut by_col: Vec<Vec<(usize, f64)>> = vec![Vec::new(); problem.n_vars()];
    for (r, row) in problem.rows.iter().enumerate() {
        for &(j, a) in &row.terms {
            by_col[j].push((r, a));
        }
    }
    let is_binary: Vec<bool> = (0..problem.n_vars()).map(|j| problem.binaries.contains(&j)).collect();
    out.push_str("COLUMNS\n");
    let mut in_marker = false;
    let mut marker = 0;
    for j in 0..problem.n_vars() {
        if is_binary[j] != in_marker {
            let kind = if is_binary[j] { "INTORG" } else { "INTEND" };
            let _ = writeln!(out, "    MARKER{marker} 'MARKER' '{kind}'");
            marker += 1;
            in_marker = is_binary[j];
        }
        let col = clean(&problem.names[j]);
        let _ = writeln!(out, "    {col} {OBJ} {:?}", problem.q[j]);
        for &(r, a) in &by_col[j] {
            let _ = writeln!(out, "    {col} {} {a:?}", clean(&problem.rows[r].name));
        }
    }
    if in_marker {
        let _ = writeln!(out, "    MARKER{marker} 'MARKER' 'INTEND'");
    }
    out.push_str("RHS\n");
    if problem.constant != 0.0 {
        let _ = writeln!(out, "    rhs {OBJ} {:?}", -problem.constant);
    }
    for row in &problem.rows {
        if row.rhs != 0.0 {
            let _ = writeln!(out, "    rhs {} {:?}", clean(&row.name), row.rhs);
        }
    }
    out.push_str("BOUNDS\n");
    for j in 0..problem.n_vars() {
        let col = clean(&problem.names[j]);
        if problem.lb[j] == problem.ub[j] {
            let _ = writeln!(out, " FX bnd {col} {:?}", problem.lb[j]);
        } else {
            let _ = writeln!(out, " LO bnd {col} {:?}", problem.lb[j]);
            let _ = writeln!(out, " UP bnd {col} {:?}", problem.ub[j]);
        }
    }
    if !problem.p.is_empty() {
        out.push_str("QUADOBJ\n");
        let mut p = problem.p.clone();
        p.sort_by_key(|&(i, j, _)| (j, i));
        for (i, j, v) in p {
            let _ = writeln!(
                out,
                "    {} {} {v:?}",
                clean(&problem.names[i]),
                clean(&problem.names[j])
            );
        }
    }
    out.push_str("ENDATA\n");
    out
}

fn bad(line: usize, reason: impl Into<String>) -> SolverError {
    SolverError::Mps {
        line,
        reason: reason.into(),
    }
}

fn number(field: &str, line: usize) -> Result<f64, SolverError> {
    let v = field
        .parse::<f64>()
        .map_err(|_| bad(line, format!("`{field}` is not a number")))?;
    // Rust reads "NaN" and "inf"; a Miqp holds finite data only, and this is
    // the place that can name the line.
    if v.is_finite() {
        Ok(v)
    } else {
        Err(bad(line, format!("`{field}` is not a finite number")))
    }
}

/// Reads free MPS written by [`write`] (and the same subset from elsewhere):
/// ROWS, COLUMNS with integer markers, RHS, BOUNDS (LO, UP, FX, BV) and QUADOBJ.
pub fn read(text: &str) -> Result<Miqp, SolverError> {
    let mut m = Miqp::default();
    let mut rows: HashMap<String, usize> = HashMap::new();
    let mut cols: HashMap<String, usize> = HashMap::new();
    let mut section = "";
    let mut integer = false;
    for (k, raw) in text.lines().enumerate() {
        let line = k + 1;
        if raw.trim().is_empty() || raw.starts_with('*') {
            continue;
        }
        let f: Vec<&str> = raw.split_whitespace().collect();
        if !raw.starts_with(' ') {
            section = f[0];
            if section == "ENDATA" {
                return Ok(m);
            }
            continue;
        }
        match section {
            "ROWS" => {
                let [sense, name] = f[..] else {
                    return Err(bad(line, "a row needs a sense and a name"));
                };
                if name == OBJ {
                    continue;
                }
                let sense = match sense {
                    "E" => Sense::Eq,
                    "L" => Sense::Le,
                    "G" => Sense::Ge,
                    other => return Err(bad(line, format!("unknown row sense `{other}`"))),
                };
                rows.insert(name.to_string(), m.rows.len());
                m.add_row(name, &[], sense, 0.0);
            }
            "COLUMNS" => {
                if f.len() == 3 && f[1] == "'MARKER'" {
                    integer = f[2] == "'INTORG'";
                    continue;
                }
                if f.len() < 3 || f.len().is_multiple_of(2) {
                    return Err(bad(line, "a column entry is a name and (row, value) pairs"));
                }
                let j = match cols.get(f[0]) {
                    Some(&j) => j,
                    None => {
                        let j = m.add_var(f[0], 0.0, 0.0, integer);
                        cols.insert(f[0].to_string(), j);
                        j
                    }
                };
                for pair in f[1..].chunks(2) {
                    let v = number(pair[1], line)?;
                    if pair[0] == OBJ {
                        m.q[j] += v;
                    } else {
                        let r = *rows
                            .get(pair[0])
                            .ok_or_else(|| bad(line, format!("unknown row `{}`", pair[0])))?;
                        if m.rows[r].terms.iter().any(|&(k, _)| k == j) {
                            return Err(bad(
                                line,
                                format!("column `{}` has row `{}` a second time", f[0], pair[0]),
                            ));
                        }
                        m.rows[r].terms.push((j, v));
                    }
                }
            }
            "RHS" => {
                for pair in f[1..].chunks(2) {
                    let [row, value] = pair else {
                        return Err(bad(line, "an RHS entry is (row, value) pairs"));
                    };
                    let v = number(value, line)?;
                    if *row == OBJ {
                        m.constant = -v;
                    } else {
                        let r = *rows
                            .get(*row)
                            .ok_or_else(|| bad(line, format!("unknown row `{row}`")))?;
                        m.rows[r].rhs = v;
                    }
                }
            }
            "BOUNDS" => {
                let (kind, col) = (f[0], f.get(2).copied().unwrap_or(""));
                let j = *cols
                    .get(col)
                    .ok_or_else(|| bad(line, format!("unknown column `{col}`")))?;
                match (kind, f.get(3)) {
                    ("LO", Some(v)) => m.lb[j] = number(v, line)?,
                    ("UP", Some(v)) => m.ub[j] = number(v, line)?,
                    ("FX", Some(v)) => {
                        let v = number(v, line)?;
                        m.lb[j] = v;
                        m.ub[j] = v;
                    }
                    ("BV", _) => {
                        m.lb[j] = 0.0;
                        m.ub[j] = 1.0;
                        if !m.binaries.contains(&j) {
                            m.binaries.push(j);
                        }
                    }
                    _ => return Err(bad(line, format!("unsupported bound `{kind}`"))),
                }
            }
            "QUADOBJ" => {
                let [a, b, v] = f[..] else {
                    return Err(bad(line, "a QUADOBJ entry is two columns and a value"));
                };
                let (i, j) = (
                    *cols.get(a).ok_or_else(|| bad(line, format!("unknown column `{a}`")))?,
                    *cols.get(b).ok_or_else(|| bad(line, format!("unknown column `{b}`")))?,
                );
                m.add_p(i, j, number(v, line)?);
            }
            other => return Err(bad(line, format!("data in unknown section `{other}`"))),
        }
    }
    // Every MPS file ends with ENDATA (the writer's does): without it the
    // text is empty or was cut short, and would read as a smaller problem.
    Err(bad(
        text.lines().count(),
        "no ENDATA line: the file is empty or cut short",
    ))
}
