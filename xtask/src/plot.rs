//! SVG previews of the datasets: object and robot paths with orientation arrows, and the force over time.

use anyhow::{Context, Result, anyhow};
use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use std::fs;
use std::path::Path;

/// How many trials of the training split each preview shows.
const SHOWN: usize = 4;

struct Rows {
    t: Vec<f64>,
    fx: Vec<f64>,
    fy: Vec<f64>,
    object: Vec<[f64; 3]>,
    robot: Vec<[f64; 3]>,
}

fn read_csv(path: &Path) -> Result<Rows> {
    let text = fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    let mut rows = Rows {
        t: vec![],
        fx: vec![],
        fy: vec![],
        object: vec![],
        robot: vec![],
    };
    for (n, line) in text.lines().enumerate().skip(1) {
        let v: Vec<f64> = line
            .split(',')
            .map(|f| f.parse::<f64>())
            .collect::<Result<_, _>>()
            .with_context(|| format!("{}:{}: not a row of numbers", path.display(), n + 1))?;
        if v.len() != 10 {
            return Err(anyhow!("{}:{}: {} fields, expected 10", path.display(), n + 1, v.len()));
        }
        rows.t.push(v[0]);
        rows.fx.push(v[2]);
        rows.fy.push(v[3]);
        rows.object.push([v[4], v[5], v[6]]);
        rows.robot.push([v[7], v[8], v[9]]);
    }
    Ok(rows)
}

/// Writes `<datasets>/<object>/preview.svg` for every object folder.
pub fn datasets(_scenarios: &Path, dir: &Path) -> Result<()> {
    let mut objects: Vec<_> = fs::read_dir(dir)
        .with_context(|| format!("cannot list {}", dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.join("train").is_dir())
        .collect();
    objects.sort();
    for object in objects {
        let trials = (0..SHOWN)
            .map(|k| read_csv(&object.join("train").join(format!("{k:03}.csv"))))
            .collect::<Result<Vec<_>>>()?;
        let out = object.join("preview.svg");
        let name = object
            .file_name()
            .map_or_else(String::new, |n| n.to_string_lossy().into_owned());
        draw(&out, &name, &trials).map_err(|e| anyhow!("drawing {}: {e}", out.display()))?;
    }
    Ok(())
}

fn draw(out: &Path, name: &str, trials: &[Rows]) -> Result<(), Box<dyn std::error::Error>> {
    let root = SVGBackend::new(out, (1200, 600)).into_drawing_area();
    root.fill(&WHITE)?;
    let (left, right) = root.split_horizontally(600);
    let all = trials.iter().flat_map(|r| r.object.iter().chain(&r.robot));
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for p in all {
        (x0, x1, y0, y1) = (x0.min(p[0]), x1.max(p[0]), y0.min(p[1]), y1.max(p[1]));
    }
    let span = (x1 - x0).max(y1 - y0) / 2.0 + 0.2;
    let (cx, cy) = ((x0 + x1) / 2.0, (y0 + y1) / 2.0);
    let mut paths = ChartBuilder::on(&left)
        .caption(
            format!("{name}: object (solid) and robot (dashed) paths [m]"),
            ("sans-serif", 16),
        )
        .margin(10)
        .x_label_area_size(30)
        .y_label_area_size(40)
        .build_cartesian_2d(cx - span..cx + span, cy - span..cy + span)?;
    paths.configure_mesh().draw()?;
    let mut forces = ChartBuilder::on(&right)
        .caption(
            "force on the leg, world frame: fx (solid), fy (dashed) [N]",
            ("sans-serif", 16),
        )
        .margin(10)
        .x_label_area_size(30)
        .y_label_area_size(40)
        .build_cartesian_2d(
            0.0..trials.iter().flat_map(|r| r.t.last()).fold(1.0_f64, |a, &b| a.max(b)),
            trials
                .iter()
                .flat_map(|r| r.fx.iter().chain(&r.fy))
                .fold(-1.0_f64, |a, &b| a.min(b))
                - 0.5
                ..trials
                    .iter()
                    .flat_map(|r| r.fx.iter().chain(&r.fy))
                    .fold(1.0_f64, |a, &b| a.max(b))
                    + 0.5,
        )?;
    forces.configure_mesh().x_desc("t [s]").draw()?;
    for (i, r) in trials.iter().enumerate() {
        let color = Palette99::pick(i).to_rgba();
        paths.draw_series(LineSeries::new(
            r.object.iter().map(|p| (p[0], p[1])),
            color.stroke_width(2),
        ))?;
        paths.draw_series(DashedLineSeries::new(
            r.robot.iter().map(|p| (p[0], p[1])),
            4,
            4,
            color.stroke_width(1),
        ))?;
        // Orientation arrows every 10 samples: the object frame's +y ("forward").
        for p in r.object.iter().step_by(10) {
            let (s, c) = p[2].sin_cos();
            let tip = (p[0] - 0.12 * s, p[1] + 0.12 * c);
            paths.draw_series(std::iter::once(PathElement::new(
                vec![(p[0], p[1]), tip],
                color.stroke_width(2),
            )))?;
            paths.draw_series(std::iter::once(Circle::new(tip, 2, color.filled())))?;
        }
        forces.draw_series(LineSeries::new(
            r.t.iter().copied().zip(r.fx.iter().copied()),
            color.stroke_width(2),
        ))?;
        forces.draw_series(DashedLineSeries::new(
            r.t.iter().copied().zip(r.fy.iter().copied()),
            4,
            4,
            color.stroke_width(1),
        ))?;
    }
    root.present()?;
    Ok(())
}

/// One control step of a trial: time, true object pose, true robot pose,
/// mode, held leg.
pub use caster_trials::Sample;

type RoomChart<'a> = ChartContext<'a, SVGBackend<'a>, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// An SVG canvas for the room at `scale` pixels per metre, with a margin.
fn room_area<'a>(out: &'a Path, room: &caster_scenario::Room, scale: f64) -> DrawingArea<SVGBackend<'a>, Shift> {
    let w = room.walls;
    let size = (
        ((w.x_max - w.x_min) * scale) as u32 + 80,
        ((w.y_max - w.y_min) * scale) as u32 + 80,
    );
    SVGBackend::new(out, size).into_drawing_area()
}

/// Axes over the room's walls with its obstacles drawn in grey.
fn room_chart<'a>(
    root: &DrawingArea<SVGBackend<'a>, Shift>,
    room: &caster_scenario::Room,
    caption: &str,
    font: u32,
) -> Result<RoomChart<'a>, Box<dyn std::error::Error>> {
    let w = room.walls;
    let mut chart = ChartBuilder::on(root)
        .caption(caption, ("sans-serif", font))
        .margin(10)
        .x_label_area_size(25)
        .y_label_area_size(35)
        .build_cartesian_2d(w.x_min..w.x_max, w.y_min..w.y_max)?;
    chart.configure_mesh().disable_mesh().draw()?;
    for o in &room.obstacles {
        let pts: Vec<(f64, f64)> = o.polygon.iter().map(|p| (p[0], p[1])).collect();
        chart.draw_series(std::iter::once(Polygon::new(pts, RGBColor(200, 200, 200).filled())))?;
    }
    Ok(chart)
}

/// The object's footprint at `pose` in world coordinates, closed.
fn footprint_at(spec: &caster_model::ObjectSpec, pose: [f64; 3]) -> Vec<(f64, f64)> {
    let (s, c) = pose[2].sin_cos();
    let mut v: Vec<(f64, f64)> = spec
        .footprint
        .iter()
        .map(|p| (pose[0] + c * p[0] - s * p[1], pose[1] + s * p[0] + c * p[1]))
        .collect();
    v.push(v[0]);
    v
}

/// Draws one closed-loop trial: the room and its obstacles, the object's
/// footprint every second (the held leg marked), the robot's path, the goal
/// footprint, and a dot where the mode changed.
pub fn trial(
    out: &Path,
    room: &caster_scenario::Room,
    spec: &caster_model::ObjectSpec,
    goal: [f64; 3],
    history: &[Sample],
) -> Result<(), Box<dyn std::error::Error>> {
    let root = room_area(out, room, 160.0);
    root.fill(&WHITE)?;
    let caption = format!(
        "{}: object every second (blue), robot path (red), goal (green)",
        spec.name
    );
    let mut chart = room_chart(&root, room, &caption, 16)?;
    let footprint = |pose| footprint_at(spec, pose);
    chart.draw_series(std::iter::once(PathElement::new(
        footprint(goal),
        GREEN.stroke_width(3),
    )))?;
    let mut next = 0.0;
    for (t, object, _, _, held) in history {
        if *t + 1e-9 >= next {
            chart.draw_series(std::iter::once(PathElement::new(
                footprint(*object),
                BLUE.mix(0.5).stroke_width(1),
            )))?;
            if let Some(leg) = held.and_then(|l| spec.legs.get(l)) {
                let (s, c) = object[2].sin_cos();
                let p = leg.position;
                let at = (object[0] + c * p[0] - s * p[1], object[1] + s * p[0] + c * p[1]);
                chart.draw_series(std::iter::once(Circle::new(at, 3, BLUE.filled())))?;
            }
            next += 1.0;
        }
    }
    chart.draw_series(LineSeries::new(
        history.iter().map(|h| (h.2[0], h.2[1])),
        RED.stroke_width(1),
    ))?;
    for pair in history.windows(2) {
        if pair[0].3 != pair[1].3 {
            chart.draw_series(std::iter::once(Circle::new(
                (pair[1].2[0], pair[1].2[1]),
                4,
                BLACK.filled(),
            )))?;
        }
    }
    root.present()?;
    Ok(())
}

/// Several trials of one task over the room: each one's object path (its
/// footprint at the start and end) and robot path, in its own colour.
pub fn compare(
    out: &Path,
    room: &caster_scenario::Room,
    spec: &caster_model::ObjectSpec,
    goal: [f64; 3],
    runs: &[(&str, &[Sample], bool)],
    title: &str,
) -> Result<(), Box<dyn std::error::Error>> {
    let root = room_area(out, room, 140.0);
    root.fill(&WHITE)?;
    let caption = format!("{title}: object path (solid), robot path (thin), goal (green)");
    let mut chart = room_chart(&root, room, &caption, 15)?;
    let footprint = |pose| footprint_at(spec, pose);
    chart.draw_series(std::iter::once(PathElement::new(
        footprint(goal),
        GREEN.stroke_width(3),
    )))?;
    let colors = [BLUE, RED, MAGENTA, CYAN];
    for (i, (name, history, success)) in runs.iter().enumerate() {
        let c = colors[i % colors.len()];
        let object: Vec<(f64, f64)> = history.iter().map(|h| (h.1[0], h.1[1])).collect();
        let robot: Vec<(f64, f64)> = history.iter().map(|h| (h.2[0], h.2[1])).collect();
        chart.draw_series(std::iter::once(PathElement::new(robot, c.mix(0.4).stroke_width(1))))?;
        chart
            .draw_series(std::iter::once(PathElement::new(object, c.stroke_width(2))))?
            .label(format!("{name}: {}", if *success { "success" } else { "failure" }))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 15, y)], c.stroke_width(2)));
        if let (Some(first), Some(last)) = (history.first(), history.last()) {
            for pose in [first.1, last.1] {
                chart.draw_series(std::iter::once(PathElement::new(
                    footprint(pose),
                    c.mix(0.6).stroke_width(1),
                )))?;
            }
        }
    }
    chart
        .configure_series_labels()
        .border_style(BLACK)
        .background_style(WHITE.mix(0.8))
        .draw()?;
    root.present()?;
    Ok(())
}
