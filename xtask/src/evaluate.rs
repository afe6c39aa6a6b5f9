//! `cargo xtask evaluate-models`: predict every object's test trajectories with each model's posterior mean, with and
//! without feedback, and write errors.json, a grouped bar chart and trajectory overlays (the paper's figures).

use crate::learn::{self, LearnArgs};
use anyhow::{Context, Result, anyhow, bail};
use caster_learner::{Rollout, SamplerConfig, evaluate, model_cli_name, predict};
use caster_model::{ModelKind, Vec2};
use plotters::prelude::*;
use std::fs;
use std::path::{Path, PathBuf};

/// Feedback period: the prediction is reset to the measured state this often [s] (the paper's 2 s).
const FEEDBACK_S: f64 = 2.0;

/// Where things are and how to learn posteriors that are missing.
pub struct EvalArgs {
    /// The datasets folder.
    pub datasets: PathBuf,
    /// The scenario folder (objects under `objects/`).
    pub scenarios: PathBuf,
    /// results/ root.
    pub results: PathBuf,
    /// Sampler settings for posteriors not yet learned.
    pub sampler: SamplerConfig,
    /// Substeps.
    pub substeps: u32,
    /// Only these objects (every object folder when empty).
    pub objects: Vec<String>,
}

#[allow(clippy::print_stdout)]
fn say(line: &str) {
    println!("{line}");
}

fn mean_sd(v: &[f64]) -> (f64, f64) {
    let m = v.iter().sum::<f64>() / v.len() as f64;
    let var = v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (v.len() as f64 - 1.0).max(1.0);
    (m, var.sqrt())
}

fn posterior_means(path: &Path, spec: &caster_model::ObjectSpec, kind: ModelKind) -> Result<Vec<f64>> {
    let object = spec.name.as_str();
    let text = fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    let v: serde_json::Value =
        serde_json::from_str(&text).with_context(|| format!("{} is not JSON", path.display()))?;
    // A summary copied into the wrong folder would evaluate another posterior under this name.
    for (key, want) in [("object", object), ("model", model_cli_name(kind))] {
        let got = v.get(key).and_then(|g| g.as_str());
        if got != Some(want) {
            bail!(
                "{}: `{key}` is {}, but this folder is `{object}`'s {} posterior",
                path.display(),
                got.map_or("missing".to_string(), |g| format!("`{g}`")),
                model_cli_name(kind)
            );
        }
    }
    let priors = spec
        .priors
        .of(kind)
        .with_context(|| format!("the priors of `{object}`"))?;
    kind.param_names()
        .iter()
        .zip(&priors)
        .map(|(n, p)| {
            let mean = v["params"][n]["mean"]
                .as_f64()
                .ok_or_else(|| anyhow!("{}: no params.{n}.mean", path.display()))?;
            // A mean the sampler could not have drawn is an edited or a
            // foreign file: rolled out, 1e300 kg gave NaN errors, not an error.
            if !p.supports(mean) {
                bail!(
                    "{}: params.{n}.mean = {mean:?} is outside its prior's support [{}, {}] in `{object}`'s object file",
                    path.display(),
                    p.lower,
                    p.upper
                );
            }
            Ok(mean)
        })
        .collect()
}

struct Row {
    object: String,
    model: ModelKind,
    open: (f64, f64),
    feedback: (f64, f64),
}

/// Runs the evaluation over every object folder with a `test/` split.
pub fn run(args: &EvalArgs) -> Result<()> {
    // Before anything is read: it is an option, not a fault of the files.
    if args.substeps == 0 {
        bail!("--substeps must be at least 1");
    }
    let mut objects: Vec<String> = fs::read_dir(&args.datasets)
        .with_context(|| format!("cannot list {}", args.datasets.display()))?
        .filter_map(|e| e.ok())
        .filter(|e| e.path().join("test").is_dir())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    objects.sort();
    if let Some(missing) = args.objects.iter().find(|o| !objects.contains(o)) {
        bail!(
            "no object `{missing}` with a test split in {} (it needs {})",
            args.datasets.display(),
            args.datasets.join(missing).join("test").display()
        );
    }
    if !args.objects.is_empty() {
        objects.retain(|o| args.objects.contains(o));
    }
    let out = args.results.join("models");
    crate::make_folder(&out)?;
    let mut rows = Vec::new();
    let mut overlays: Vec<(String, Vec<Rollout>)> = Vec::new();
    for object in &objects {
        let object_file = args.scenarios.join("objects").join(format!("{object}.toml"));
        let spec = learn::load_object(&object_file)?;
        let legs: Vec<Vec2<f64>> = spec
            .legs
            .iter()
            .map(|l| Vec2::new(l.position[0], l.position[1]))
            .collect();
        let test = learn::load_dir(&args.datasets.join(object).join("test"), spec.legs.len())?;
        for kind in ModelKind::ALL {
            let summary = args
                .results
                .join("learn")
                .join(object)
                .join(model_cli_name(kind))
                .join("summary.json");
            if !summary.exists() && args.sampler.draws == 0 {
                // `--draws 0`: evaluate only the posteriors already learned.
                say(&format!("{} missing: skipped (--draws 0)", summary.display()));
                continue;
            }
            if !summary.exists() {
                say(&format!("{} missing: learning it now", summary.display()));
                learn::run(&LearnArgs {
                    object: object.clone(),
                    model: model_cli_name(kind).into(),
                    sampler: args.sampler,
                    likelihood: learn::Likelihood::default(),
                    substeps: args.substeps,
                    out: args.results.join("learn"),
                    dataset: args.datasets.join(object).join("train"),
                    object_file: object_file.clone(),
                })?;
            }
            let means = posterior_means(&summary, &spec, kind)?;
            let errors = evaluate(kind, &means, &legs, &test, FEEDBACK_S, args.substeps)
                .with_context(|| format!("evaluating the posterior mean of {}", summary.display()))?;
            let open: Vec<f64> = errors.iter().map(|e| e.open_loop).collect();
            let fb: Vec<f64> = errors.iter().map(|e| e.feedback).collect();
            let row = Row {
                object: object.clone(),
                model: kind,
                open: mean_sd(&open),
                feedback: mean_sd(&fb),
            };
            say(&format!(
                "{object:<11} {:<14} final displacement error: no feedback {:.3} ± {:.3} m, feedback every {FEEDBACK_S} s {:.3} ± {:.3} m",
                model_cli_name(kind),
                row.open.0,
                row.open.1,
                row.feedback.0,
                row.feedback.1
            ));
            rows.push(row);
            if kind == ModelKind::PointMassWheel {
                let shown = test
                    .iter()
                    .take(4)
                    .map(|t| predict(kind, &means, &legs, t, FEEDBACK_S, args.substeps))
                    .collect::<Result<Vec<_>, _>>()?;
                overlays.push((object.clone(), shown));
            }
        }
    }
    if rows.is_empty() {
        bail!(
            "no posterior to evaluate: none under {} for the objects with a test split in {}{}",
            args.results.join("learn").display(),
            args.datasets.display(),
            if args.sampler.draws == 0 {
                " (--draws 0 evaluates only posteriors already learned)"
            } else {
                ""
            }
        );
    }
    let json: Vec<serde_json::Value> = rows
        .iter()
        .map(|r| {
            serde_json::json!({
                "object": r.object, "model": model_cli_name(r.model), "trajectories": "test",
                "feedback_period_s": FEEDBACK_S,
                "no_feedback": {"mean": r.open.0, "sd": r.open.1},
                "feedback": {"mean": r.feedback.0, "sd": r.feedback.1},
            })
        })
        .collect();
    let errors = out.join("errors.json");
    fs::write(&errors, serde_json::to_string_pretty(&json)? + "\n")
        .with_context(|| format!("cannot write {}", errors.display()))?;
    bars(&out.join("errors.svg"), &objects, &rows)?;
    overlay(&out.join("trajectories.svg"), &overlays)?;
    say(&format!("wrote {}", out.display()));
    Ok(())
}

fn bars(path: &Path, objects: &[String], rows: &[Row]) -> Result<()> {
    let root = SVGBackend::new(path, (1000, 450)).into_drawing_area();
    root.fill(&WHITE)?;
    let halves = root.split_evenly((1, 2));
    for (h, (title, pick)) in [
        ("without feedback", (|r: &Row| r.open) as fn(&Row) -> (f64, f64)),
        ("with feedback every 2 s", |r: &Row| r.feedback),
    ]
    .into_iter()
    .enumerate()
    {
        let top = rows.iter().map(|r| pick(r).0 + pick(r).1).fold(0.0f64, f64::max) * 1.1;
        let mut chart = ChartBuilder::on(&halves[h])
            .caption(format!("final displacement error, {title} [m]"), ("sans-serif", 14))
            .margin(10)
            .x_label_area_size(30)
            .y_label_area_size(50)
            .build_cartesian_2d(0.0..objects.len() as f64, 0.0..top.max(1e-6))?;
        chart
            .configure_mesh()
            .disable_x_mesh()
            .x_labels(objects.len() * 2 + 1)
            .x_label_formatter(&|x| {
                let i = (*x - 0.5).round();
                if (x - 0.5 - i).abs() < 1e-6 && i >= 0.0 {
                    objects.get(i as usize).cloned().unwrap_or_default()
                } else {
                    String::new()
                }
            })
            .draw()?;
        for (m, kind) in ModelKind::ALL.iter().enumerate() {
            let color = Palette99::pick(m);
            let mine: Vec<(usize, (f64, f64))> = rows
                .iter()
                .filter(|r| r.model == *kind)
                .filter_map(|r| objects.iter().position(|o| *o == r.object).map(|i| (i, pick(r))))
                .collect();
            let x0 = |i: usize| i as f64 + 0.15 + 0.25 * m as f64;
            chart
                .draw_series(
                    mine.iter()
                        .map(|&(i, (v, _))| Rectangle::new([(x0(i), 0.0), (x0(i) + 0.2, v)], color.filled())),
                )?
                .label(model_cli_name(*kind))
                .legend(move |(x, y)| Rectangle::new([(x, y - 5), (x + 10, y + 5)], color.filled()));
            chart.draw_series(mine.iter().map(|&(i, (v, sd))| {
                let x = x0(i) + 0.1;
                PathElement::new(vec![(x, (v - sd).max(0.0)), (x, v + sd)], BLACK)
            }))?;
        }
        chart
            .configure_series_labels()
            .background_style(WHITE)
            .border_style(BLACK)
            .draw()?;
    }
    root.present()?;
    Ok(())
}

fn overlay(path: &Path, overlays: &[(String, Vec<Rollout>)]) -> Result<()> {
    let rows = overlays.len().max(1);
    let root = SVGBackend::new(path, (1200, 300 * rows as u32)).into_drawing_area();
    root.fill(&WHITE)?;
    let cells = root.split_evenly((rows, 4));
    for (r, (object, rollouts)) in overlays.iter().enumerate() {
        for (c, roll) in rollouts.iter().enumerate() {
            let all = roll.actual.iter().chain(&roll.open_loop).chain(&roll.feedback);
            let (mut xl, mut xh, mut yl, mut yh) = (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
            for p in all {
                (xl, xh, yl, yh) = (xl.min(p[0]), xh.max(p[0]), yl.min(p[1]), yh.max(p[1]));
            }
            // Equal axes, so paths keep their shape.
            let span = (xh - xl).max(yh - yl).max(0.05) * 0.55;
            let (cx, cy) = ((xl + xh) / 2.0, (yl + yh) / 2.0);
            let mut chart = ChartBuilder::on(&cells[r * 4 + c])
                .caption(format!("{object} test {c:03}"), ("sans-serif", 12))
                .margin(5)
                .x_label_area_size(20)
                .y_label_area_size(40)
                .build_cartesian_2d(cx - span..cx + span, cy - span..cy + span)?;
            chart.configure_mesh().disable_mesh().draw()?;
            for (series, color, label) in [
                (&roll.actual, GREEN.stroke_width(2), "actual"),
                (&roll.feedback, BLUE.stroke_width(1), "feedback 2 s"),
                (&roll.open_loop, RED.stroke_width(1), "no feedback"),
            ] {
                let s = chart.draw_series(LineSeries::new(series.iter().map(|p| (p[0], p[1])), color))?;
                if r == 0 && c == 0 {
                    s.label(label)
                        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 15, y)], color));
                }
                // Heading arrows every 10 samples.
                chart.draw_series(series.iter().step_by(10).map(|p| {
                    let l = span * 0.08;
                    PathElement::new(
                        vec![(p[0], p[1]), (p[0] - l * p[2].sin(), p[1] + l * p[2].cos())],
                        color,
                    )
                }))?;
            }
            if r == 0 && c == 0 {
                chart
                    .configure_series_labels()
                    .background_style(WHITE)
                    .border_style(BLACK)
                    .draw()?;
            }
        }
    }
    root.present()?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn zero_substeps_are_refused_as_the_option_before_anything_is_read() {
        let nowhere = PathBuf::from("no-such-folder");
        let args = EvalArgs {
            datasets: nowhere.clone(),
            scenarios: nowhere.clone(),
            results: nowhere,
            sampler: SamplerConfig::default(),
            substeps: 0,
            objects: Vec::new(),
        };
        let err = format!("{:#}", run(&args).expect_err("refused"));
        assert_eq!(err, "--substeps must be at least 1");
    }

    #[test]
    fn a_summary_mean_outside_its_prior_is_refused_by_name() {
        let root = crate::workspace_root();
        let spec = learn::load_object(&root.join("scenarios/objects/walker.toml")).expect("walker");
        let kind = ModelKind::PointMassWheel;
        let dir = std::env::temp_dir().join(format!("caster-evaluate-test-{}", std::process::id()));
        fs::create_dir_all(&dir).expect("mkdir");
        let path = dir.join("summary.json");
        let write = |m: f64| {
            let mut params = serde_json::Map::new();
            for (n, p) in kind
                .param_names()
                .iter()
                .zip(spec.priors.point_mass_wheel().expect("priors"))
            {
                let mean = if *n == "m" { m } else { p.mean };
                params.insert((*n).into(), serde_json::json!({ "mean": mean }));
            }
            let json = serde_json::json!({"object": "walker", "model": "point-mass", "params": params});
            fs::write(&path, json.to_string()).expect("write");
        };
        write(3.0);
        assert_eq!(posterior_means(&path, &spec, kind).expect("read")[0], 3.0);
        write(1e300);
        let err = posterior_means(&path, &spec, kind).expect_err("refused").to_string();
        assert!(
            err.contains("params.m.mean = 1e300") && err.contains("support"),
            "{err}"
        );
        let _ = fs::remove_dir_all(&dir);
    }
}
