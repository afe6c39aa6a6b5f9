//! `Scene::route` against a hand-computed detour and against brute force: every leg sampled for
//! clearance with `Obstacle::separation`, and the length against Dijkstra on a fine 16-connected
//! grid of free points.

use caster_solver::{Bounds, Obstacle, Scene};

fn room(obstacles: Vec<Obstacle>) -> Scene {
    Scene {
        walls: Bounds {
            x_lo: 0.0,
            x_hi: 4.0,
            y_lo: 0.0,
            y_hi: 3.0,
        },
        obstacles,
    }
}

fn rect(name: &str, x0: f64, y0: f64, x1: f64, y1: f64) -> Obstacle {
    Obstacle::from_points(name, &[[x0, y0], [x1, y0], [x1, y1], [x0, y1]]).expect("a rectangle")
}

fn length(path: &[[f64; 2]]) -> f64 {
    path.windows(2)
        .map(|w| (w[0][0] - w[1][0]).hypot(w[0][1] - w[1][1]))
        .sum()
}

/// Every point of every leg keeps `clearance` from each obstacle (as
/// separation, the MIQPs' measure) and the walls, to 1e-6.
fn assert_clear(scene: &Scene, path: &[[f64; 2]], clearance: f64) {
    for w in path.windows(2) {
        for k in 0..=200 {
            let t = k as f64 / 200.0;
            let p = [w[0][0] + t * (w[1][0] - w[0][0]), w[0][1] + t * (w[1][1] - w[0][1])];
            assert!(
                scene.clearance(p) >= clearance - 1e-6,
                "{p:?} on {path:?}: {}",
                scene.clearance(p)
            );
        }
    }
}

#[test]
fn with_nothing_in_the_way_the_route_is_the_straight_leg() {
    let scene = room(vec![rect("far", 3.0, 2.5, 3.5, 2.9)]);
    let path = scene.route([0.5, 0.5], [2.5, 1.5], 0.2).expect("a route");
    assert_eq!(path, vec![[0.5, 0.5], [2.5, 1.5]]);
}

#[test]
fn round_a_square_the_route_takes_its_inflated_corners() {
    let scene = room(vec![rect("box", 1.0, 1.0, 2.0, 2.0)]);
    let path = scene.route([0.5, 1.6], [2.5, 1.6], 0.1).expect("a route");
    // Over the top, nearer the start's and goal's height: corners
    // (0.9, 2.1) and (2.1, 2.1).
    let want = 2.0 * 0.4_f64.hypot(0.5) + 1.2;
    assert!(
        (length(&path) - want).abs() < 1e-6,
        "{path:?}: {} vs {want}",
        length(&path)
    );
    assert_eq!(path.len(), 4);
    assert!(
        (path[1][0] - 0.9).abs() < 1e-6 && (path[1][1] - 2.1).abs() < 1e-6,
        "{path:?}"
    );
    assert_clear(&scene, &path, 0.1);
}

#[test]
fn a_goal_walled_in_has_no_route_and_bad_numbers_give_none() {
    // A goal in a pocket closed by two boxes and the walls.
    let scene = room(vec![rect("a", 2.8, 0.0, 3.0, 1.0), rect("b", 2.8, 1.0, 4.0, 1.2)]);
    assert!(scene.route([0.5, 0.5], [3.5, 0.5], 0.05).is_none());
    assert!(scene.route([0.5, 2.5], [3.5, 2.5], 0.05).is_some());
    assert!(scene.route([f64::NAN, 0.5], [1.0, 1.0], 0.1).is_none());
    assert!(scene.route([0.5, 0.5], [1.0, 1.0], -0.1).is_none());
    // Walls moved in past each other.
    assert!(scene.route([0.5, 0.5], [1.0, 1.0], 2.0).is_none());
}

#[test]
fn a_start_inside_the_clearance_leaves_on_its_first_leg() {
    let scene = room(vec![rect("box", 1.0, 1.0, 2.0, 2.0)]);
    // 5 cm from the box's left side, inside a 0.2 m clearance.
    let start = [0.95, 1.5];
    let path = scene.route(start, [2.5, 1.5], 0.2).expect("a route");
    assert_eq!(path[0], start);
    assert_clear(&scene, &path[1..], 0.2);
}

/// Dijkstra on a grid of spacing `h` over the points with the clearance,
/// 16-connected, each edge sampled for the clearance too: a path every
/// point of which is clear, so at least as long as the shortest.
fn grid_length(scene: &Scene, start: [f64; 2], goal: [f64; 2], clearance: f64, h: f64) -> f64 {
    let (nx, ny) = ((4.0 / h) as usize + 1, (3.0 / h) as usize + 1);
    let at = |i: usize, j: usize| [i as f64 * h, j as f64 * h];
    let free = |p: [f64; 2]| scene.clearance(p) >= clearance;
    let id = |i: usize, j: usize| i * ny + j;
    let near = |p: [f64; 2]| ((p[0] / h).round() as usize, (p[1] / h).round() as usize);
    let (s, g) = (near(start), near(goal));
    let mut dist = vec![f64::INFINITY; nx * ny];
    let mut done = vec![false; nx * ny];
    dist[id(s.0, s.1)] = 0.0;
    let steps: Vec<(i64, i64)> = (-2..=2_i64)
        .flat_map(|a| (-2..=2_i64).map(move |b| (a, b)))
        .filter(|&(a, b)| (a, b) != (0, 0) && num_gcd(a.abs(), b.abs()) == 1)
        .collect();
    let mut heap = std::collections::BinaryHeap::new();
    heap.push((std::cmp::Reverse(0_u64), s.0, s.1));
    while let Some((_, i, j)) = heap.pop() {
        if done[id(i, j)] {
            continue;
        }
        done[id(i, j)] = true;
        for &(a, b) in &steps {
            let (u, v) = (i as i64 + a, j as i64 + b);
            if u < 0 || v < 0 || u >= nx as i64 || v >= ny as i64 {
                continue;
            }
            let (u, v) = (u as usize, v as usize);
            let (p, q) = (at(i, j), at(u, v));
            if !(0..=8).all(|k| {
                let t = k as f64 / 8.0;
                free([p[0] + t * (q[0] - p[0]), p[1] + t * (q[1] - p[1])])
            }) {
                continue;
            }
            let d = dist[id(i, j)] + (a as f64).hypot(b as f64) * h;
            if d < dist[id(u, v)] {
                dist[id(u, v)] = d;
                heap.push((std::cmp::Reverse((d * 1e9) as u64), u, v));
            }
        }
    }
    dist[id(g.0, g.1)]
}

fn num_gcd(a: i64, b: i64) -> i64 {
    if b == 0 { a } else { num_gcd(b, a % b) }
}

#[test]
fn among_several_boxes_the_route_is_clear_and_no_longer_than_a_fine_grid_path() {
    // A bed-like block, a table and a cabinet, as in the committed room.
    let scene = room(vec![
        rect("bed", 0.0, 1.2, 1.8, 2.0),
        rect("table", 2.4, 0.8, 2.9, 1.6),
        rect("cabinet", 3.4, 2.2, 4.0, 3.0),
    ]);
    let clearance = 0.2;
    for (start, goal) in [
        ([0.4, 0.5], [0.4, 2.6]),
        ([3.6, 0.4], [1.0, 2.6]),
        ([0.6, 2.5], [3.7, 1.0]),
        ([2.0, 0.4], [3.0, 2.0]),
    ] {
        let path = scene.route(start, goal, clearance).expect("a route");
        assert_eq!((path[0], *path.last().expect("a leg")), (start, goal));
        assert_clear(&scene, &path, clearance);
        // The grid's start and goal are within h/√2 of ours. Its path is
        // clear, so never shorter than the true shortest less the snapping,
        // and with 16 directions at most 1/cos(π/16) ≈ 1.02 times longer
        // than a free straight leg.
        let h = 0.02;
        let grid = grid_length(&scene, start, goal, clearance, h);
        let ours = length(&path);
        assert!(
            ours <= grid + 2.0 * h,
            "{start:?} → {goal:?}: route {ours:.4} against grid {grid:.4}"
        );
        assert!(
            ours >= grid / 1.03 - 2.0 * h,
            "{start:?} → {goal:?}: route {ours:.4} against grid {grid:.4}"
        );
    }
}

#[test]
fn a_start_and_goal_both_in_one_margin_still_go_round_the_obstacle() {
    let scene = room(vec![rect("box", 1.0, 1.0, 2.0, 2.0)]);
    // Either side of the box, each 5 cm from it, inside a 0.2 m clearance.
    let (start, goal) = ([0.95, 1.5], [2.05, 1.5]);
    let path = scene.route(start, goal, 0.2).expect("a route");
    assert!(path.len() > 2, "{path:?} goes through the box");
    assert_clear(&scene, &path, 0.0);
    // Round the inflated corners: at least the box's side plus the two
    // 0.25 m legs out to them and back.
    assert!(length(&path) > 1.2 + 2.0 * 0.25, "{path:?}");
}

#[test]
fn along_walks_a_polyline_by_arc_length() {
    let l_shape = [[0.0, 0.0], [3.0, 0.0], [3.0, 4.0]];
    let at = |l: f64| caster_solver::route::along(&l_shape, l).expect("not empty");
    assert_eq!(at(0.0), [0.0, 0.0]);
    assert_eq!(at(1.5), [1.5, 0.0]);
    assert_eq!(at(3.0), [3.0, 0.0]);
    assert_eq!(at(5.0), [3.0, 2.0]);
    // Past the end: the end.
    assert_eq!(at(10.0), [3.0, 4.0]);
    // A repeated point adds no length.
    let doubled = [[0.0, 0.0], [0.0, 0.0], [0.0, 2.0]];
    assert_eq!(caster_solver::route::along(&doubled, 1.0), Some([0.0, 1.0]));
    assert_eq!(caster_solver::route::along(&[[1.0, 2.0]], 0.5), Some([1.0, 2.0]));
    assert_eq!(caster_solver::route::along(&[], 0.5), None);
}
