//! Branch and bound against brute-force enumeration of every binary assignment, on random small MIQPs.

use caster_solver::{ActiveSetNode, BnbSettings, ClarabelNode, Miqp, NodeSolver, NodeStatus, Sense, Status, solve};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// A random convex MIQP: continuous x in a box, binaries v, a positive
/// definite objective over both, and Big-M style rows coupling them (some
/// instances infeasible).
fn instance(r: &mut ChaCha8Rng) -> Miqp {
    let nc = r.random_range(2..6);
    let nb = r.random_range(1..=12);
    let mut m = Miqp::default();
    let xs: Vec<usize> = (0..nc).map(|i| m.add_var(format!("x{i}"), -5.0, 5.0, false)).collect();
    let vs: Vec<usize> = (0..nb).map(|i| m.add_var(format!("v{i}"), 0.0, 1.0, true)).collect();
    let n = nc + nb;
    // P = LᵀL + 0.1 I, upper triangle.
    let l: Vec<Vec<f64>> = (0..n)
        .map(|_| (0..n).map(|_| r.random_range(-1.0..1.0)).collect())
        .collect();
    for i in 0..n {
        for j in i..n {
            let mut v: f64 = (0..n).map(|k| l[k][i] * l[k][j]).sum();
            if i == j {
                v += 0.1;
            }
            m.add_p(i, j, v);
        }
        m.q[i] = r.random_range(-3.0..3.0);
    }
    // Disjunctive rows: a·x ≥ b − M (1 − v).
    for (k, &v) in vs.iter().enumerate() {
        let a: Vec<(usize, f64)> = xs.iter().map(|&x| (x, r.random_range(-1.0..1.0))).collect();
        let b = r.random_range(-2.0..3.0);
        let mut terms = a.clone();
        terms.push((v, -20.0));
        m.add_row(format!("dis{k}"), &terms, Sense::Ge, b - 20.0);
    }
    // Cardinality: between lo and hi binaries on.
    let (lo, hi) = if r.random_bool(0.2) {
        // Σv = 1/2: the relaxation is feasible, no assignment is.
        (0.5, 0.5)
    } else {
        let lo = r.random_range(0..=nb.min(3)) as f64;
        (lo, (lo + r.random_range(0..=2) as f64).min(nb as f64))
    };
    let all: Vec<(usize, f64)> = vs.iter().map(|&v| (v, 1.0)).collect();
    m.add_row("card_lo", &all, Sense::Ge, lo);
    m.add_row("card_hi", &all, Sense::Le, hi);
    m
}

/// The best objective over all 2^k assignments, each solved by Clarabel.
fn brute_force(m: &Miqp) -> Option<(f64, Vec<(usize, f64)>)> {
    let mut node = ClarabelNode::default();
    let k = m.binaries.len();
    let mut best: Option<(f64, Vec<(usize, f64)>)> = None;
    for mask in 0..(1u32 << k) {
        let (mut lb, mut ub) = (m.lb.clone(), m.ub.clone());
        let mut fixed = Vec::new();
        for (bit, &j) in m.binaries.iter().enumerate() {
            let v = f64::from((mask >> bit) & 1);
            lb[j] = v;
            ub[j] = v;
            fixed.push((j, v));
        }
        let sol = node.solve(m, &lb, &ub);
        if sol.status == NodeStatus::Solved && best.as_ref().is_none_or(|(b, _)| sol.objective < *b) {
            best = Some((sol.objective, fixed));
        }
    }
    best
}

#[test]
fn branch_and_bound_matches_brute_force_and_warm_start_only_saves_nodes() {
    let mut r = ChaCha8Rng::seed_from_u64(42);
    let settings = BnbSettings::new().with_gap(1e-9, 1e-12).expect("valid");
    let (mut feasible, mut infeasible) = (0, 0);
    for case in 0..60 {
        let m = instance(&mut r);
        let brute = brute_force(&m);
        let cold = solve(&m, &mut ClarabelNode::default(), &settings, None).expect("well formed");
        match &brute {
            None => {
                infeasible += 1;
                assert_eq!(cold.status, Status::Infeasible, "case {case}");
            }
            Some((best, assignment)) => {
                feasible += 1;
                assert_eq!(cold.status, Status::Optimal, "case {case}");
                let rel = (cold.objective - best).abs() / best.abs().max(1.0);
                assert!(rel < 1e-6, "case {case}: B&B {} vs brute force {best}", cold.objective);
                let x = cold.x.as_ref().expect("a point");
                assert!(
                    m.max_violation(x) < 1e-6,
                    "case {case}: violation {}",
                    m.max_violation(x)
                );
                let warm = solve(&m, &mut ClarabelNode::default(), &settings, Some(assignment)).expect("well formed");
                // The warm start is only tried once the root relaxation is fractional.
                assert!(warm.stats.warm_start_used || cold.stats.nodes == 1, "case {case}");
                assert!(
                    (warm.objective - cold.objective).abs() / best.abs().max(1.0) < 1e-6,
                    "case {case}"
                );
                assert!(
                    warm.stats.nodes <= cold.stats.nodes,
                    "case {case}: warm {} > cold {}",
                    warm.stats.nodes,
                    cold.stats.nodes
                );
            }
        }
    }
    assert!(
        feasible >= 30 && infeasible >= 3,
        "{feasible} feasible and {infeasible} infeasible instances"
    );
}

#[test]
fn branch_and_bound_on_active_set_nodes_matches_brute_force() {
    let mut r = ChaCha8Rng::seed_from_u64(43);
    let settings = BnbSettings::new().with_gap(1e-9, 1e-12).expect("valid");
    let mut warm_nodes = 0;
    for case in 0..60 {
        let m = instance(&mut r);
        let mut node = ActiveSetNode::default();
        let sol = solve(&m, &mut node, &settings, None).expect("well formed");
        assert_eq!(node.counts.fallback, 0, "case {case}");
        warm_nodes += node.counts.warm;
        match brute_force(&m) {
            None => assert_eq!(sol.status, Status::Infeasible, "case {case}"),
            Some((best, _)) => {
                assert_eq!(sol.status, Status::Optimal, "case {case}");
                let rel = (sol.objective - best).abs() / best.abs().max(1.0);
                assert!(rel < 1e-6, "case {case}: B&B {} vs brute force {best}", sol.objective);
                let x = sol.x.as_ref().expect("a point");
                assert!(m.max_violation(x) < 1e-7, "case {case}");
            }
        }
    }
    // The dives' children start from their parent's end state.
    assert!(warm_nodes >= 100, "{warm_nodes} warm-started nodes");
}

#[test]
fn a_stalled_search_keeps_a_feasible_incumbent_and_never_stops_one_without() {
    let mut r = ChaCha8Rng::seed_from_u64(44);
    let exact = BnbSettings::new().with_gap(1e-9, 1e-12).expect("valid");
    let stall = |k| exact.with_stall_nodes(k).expect("valid");
    let (mut stalled, mut infeasible) = (0, 0);
    for case in 0..60 {
        let m = instance(&mut r);
        let full = solve(&m, &mut ClarabelNode::default(), &exact, None).expect("well formed");
        // A stall limit longer than the whole search changes nothing.
        let long = solve(&m, &mut ClarabelNode::default(), &stall(100_000), None).expect("well formed");
        assert_eq!(
            (long.status, long.stats.nodes),
            (full.status, full.stats.nodes),
            "case {case}"
        );
        assert!(!long.stats.stalled, "case {case}");
        let short = solve(&m, &mut ClarabelNode::default(), &stall(1), None).expect("well formed");
        match brute_force(&m) {
            None => {
                // No incumbent ever: the search runs to its proof.
                infeasible += 1;
                assert_eq!(short.status, Status::Infeasible, "case {case}");
                assert!(!short.stats.stalled, "case {case}");
            }
            Some((best, _)) => {
                let x = short.x.as_ref().expect("a stalled search ends on an incumbent");
                assert!(m.max_violation(x) < 1e-6, "case {case}");
                assert!(short.objective >= best - 1e-6 * best.abs().max(1.0), "case {case}");
                assert!(short.bound <= best + 1e-6 * best.abs().max(1.0), "case {case}");
                assert!(short.stats.nodes <= full.stats.nodes, "case {case}");
                if short.stats.stalled {
                    stalled += 1;
                    assert!(
                        matches!(short.status, Status::Feasible { .. } | Status::Optimal),
                        "case {case}: {:?}",
                        short.status
                    );
                } else {
                    assert_eq!(short.status, Status::Optimal, "case {case}");
                }
            }
        }
    }
    assert!(
        stalled >= 5 && infeasible >= 3,
        "{stalled} stalled, {infeasible} infeasible"
    );
}

#[test]
fn limits_are_reported_and_settings_validated() {
    let mut r = ChaCha8Rng::seed_from_u64(7);
    let m = loop {
        let m = instance(&mut r);
        if m.binaries.len() >= 8 && brute_force(&m).is_some() {
            break m;
        }
    };
    let one = BnbSettings::new().with_node_limit(1).expect("valid");
    let sol = solve(&m, &mut ClarabelNode::default(), &one, None).expect("well formed");
    assert!(
        matches!(
            sol.status,
            Status::NodeLimit | Status::Feasible { .. } | Status::Optimal
        ),
        "{:?}",
        sol.status
    );
    assert!(sol.stats.nodes <= 1);
    assert!(BnbSettings::new().with_gap(-1.0, 0.0).is_err());
    assert!(BnbSettings::new().with_gap(f64::NAN, 0.0).is_err());
    assert!(BnbSettings::new().with_node_limit(0).is_err());
    assert!(BnbSettings::new().with_stall_nodes(0).is_err());
    assert!(BnbSettings::new().with_time_limit(std::time::Duration::ZERO).is_err());
    let mut bad = m.clone();
    bad.lb[0] = f64::NEG_INFINITY;
    assert!(solve(&bad, &mut ClarabelNode::default(), &BnbSettings::new(), None).is_err());
}

/// Two continuous variables in [−1, 1] with a cost that is convex; each test
/// below breaks one thing about it.
fn small() -> Miqp {
    let mut m = Miqp::default();
    let x = m.add_var("x", -1.0, 1.0, false);
    let y = m.add_var("y", -1.0, 1.0, false);
    m.add_square(1.0, x, Some(y), 0.5);
    m.add_p(x, x, 0.5);
    m.add_row("cap", &[(x, 1.0), (y, 1.0)], Sense::Le, 1.0);
    m
}

#[test]
fn a_malformed_problem_is_refused_by_name_before_any_node_is_solved() {
    assert!(small().check().is_ok());
    type Break = fn(&mut Miqp);
    let cases: [(&str, Break); 10] = [
        // The builders take an index past the variables without panicking,
        // and the check names what it left.
        ("`lazy` has 6 entries", |m| m.set_lazy(5, true, true)),
        ("indexes past the variables", |m| m.add_square(1.0, 5, None, 0.0)),
        // Between 0 and 1 the branching would fix the binary outside them.
        ("binary `b` has bounds [0.3, 0.7]", |m| {
            m.add_var("b", 0.3, 0.7, true);
        }),
        ("`lb` has 1 entries", |m| m.lb.truncate(1)),
        ("`q` has 1 entries", |m| m.q.truncate(1)),
        ("`lazy` has 3 entries", |m| m.lazy.push((false, false))),
        ("binary index 7", |m| m.binaries.push(7)),
        ("has variable `x` twice", |m| m.rows[0].terms.push((0, 2.0))),
        ("given twice", |m| m.p.push((0, 0, 1.0))),
        ("is negative", |m| {
            m.p.iter_mut().filter(|e| e.0 == 1 && e.1 == 1).for_each(|e| e.2 = -1.0)
        }),
    ];
    for (said, break_it) in cases {
        let mut m = small();
        break_it(&mut m);
        let err = solve(&m, &mut ActiveSetNode::default(), &BnbSettings::default(), None)
            .err()
            .unwrap_or_else(|| panic!("`{said}`: solved"));
        assert!(err.to_string().contains(said), "`{said}`: {err}");
    }
}

#[test]
fn a_point_of_the_wrong_length_is_no_objective_and_violates_everything() {
    let m = small();
    // (x − y − 0.5)² at the origin.
    assert_eq!(m.objective(&[0.0, 0.0]), 0.25);
    assert!(m.objective(&[]).is_nan());
    assert!(m.objective(&[0.0; 5]).is_nan());
    assert_eq!(m.max_violation(&[0.0, 0.0]), 0.0);
    assert_eq!(m.max_violation(&[0.0; 5]), f64::INFINITY);
    assert_eq!(m.max_violation(&[]), f64::INFINITY);
}

#[test]
fn a_cost_that_is_not_convex_is_refused_not_minimised_wrongly() {
    // x² + y² − 4xy has its minimum −2 at (1, 1) on the box, and a saddle at
    // the origin that a solver assuming convexity reports as optimal.
    let mut m = Miqp::default();
    let x = m.add_var("x", -1.0, 1.0, false);
    let y = m.add_var("y", -1.0, 1.0, false);
    m.add_p(x, x, 2.0);
    m.add_p(y, y, 2.0);
    m.add_p(x, y, -4.0);
    let err = m.check().unwrap_err();
    assert!(
        err.contains("minor on `x` and `y`") && err.contains("not convex"),
        "{err}"
    );
    // A sum of squares has minors of exactly 0 and passes.
    let mut sum = Miqp::default();
    let (a, b) = (sum.add_var("a", -1.0, 1.0, false), sum.add_var("b", -1.0, 1.0, false));
    for _ in 0..3 {
        sum.add_square(0.3, a, Some(b), 0.1);
    }
    sum.check().unwrap_or_else(|e| panic!("{e}"));
}
