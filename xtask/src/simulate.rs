//! `cargo xtask simulate`: closed-loop trials of the controller in the simulator, with per-trial lines
//! and one JSON summary line.

use crate::scenarios;
use anyhow::{Context, Result, anyhow, bail};
use caster_model::{ParamSet, PointMassWheelParams, Prior};
use caster_trials::{Cell, Draw, Histogram, Method, Outcome, PlantKind, TrialSpec, run_trial};
use std::path::Path;

/// Options of one `simulate` run.
pub struct Options {
    /// Object name.
    pub object: String,
    /// Task id.
    pub task: u32,
    /// Number of trials.
    pub trials: usize,
    /// `model` or `hifi`.
    pub plant: String,
    /// Base seed; trial k uses seed + k.
    pub seed: u64,
    /// Simulated time limit per trial [s] (the paper: 180).
    pub time_limit: f64,
    /// Print every step's mode and planning time.
    pub verbose: bool,
    /// Motion-capture latency [s].
    pub latency: f64,
    /// Success region: position [m] and heading [rad].
    pub region: [f64; 2],
    /// `mpc` (the paper's method) or `lqr` (its baseline).
    pub method: String,
    /// Draw each trial to this SVG (`FILE.k.svg` for trial k when several).
    pub svg: Option<std::path::PathBuf>,
    /// A `cargo xtask learn` output folder (with draws.csv) for the point-mass
    /// model: the planner uses the posterior mean and each `model`-plant
    /// trial a posterior draw. Without it both use the prior means.
    pub posterior: Option<std::path::PathBuf>,
}

/// Posterior draws of `object`'s Φ1 from a `draws.csv` written by `cargo xtask learn`. When
/// the folder has `learn`'s `summary.json`, it must be of that object and model: another
/// object's posterior would plan with the wrong object without a word. With `priors`, a
/// draw outside their support is refused by its line (the trials refuse it too, but by
/// its index among the draws, which a user's own file does not show).
pub(crate) fn read_draws(dir: &Path, object: &str, priors: Option<&[Prior; 7]>) -> Result<Vec<Draw>> {
    let summary = dir.join("summary.json");
    // A folder without a summary is a user's own draws, checked by their
    // columns alone; a summary that is there but unreadable is an error.
    if summary.exists() {
        let text = std::fs::read_to_string(&summary).with_context(|| format!("cannot read {}", summary.display()))?;
        let json: serde_json::Value =
            serde_json::from_str(&text).with_context(|| format!("{} is not JSON", summary.display()))?;
        for (key, want) in [("object", object), ("model", "point-mass")] {
            let got = json.get(key).and_then(|v| v.as_str());
            if got != Some(want) {
                bail!(
                    "{}: `{key}` is {}, but the trials need the point-mass posterior of `{object}`",
                    summary.display(),
                    got.map_or("missing".to_string(), |g| format!("`{g}`"))
                );
            }
        }
    }
    let path = dir.join("draws.csv");
    let text = crate::read_csv(&path)?;
    // Read as the datasets are: a byte-order mark, blank lines and spaces
    // about the names do not count, and line numbers are the file's own.
    let text = text.strip_prefix('\u{feff}').unwrap_or(&text);
    let mut lines = text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty());
    let (header_at, header) = lines.next().ok_or_else(|| anyhow!("{}: empty", path.display()))?;
    let header: Vec<&str> = header.split(',').map(str::trim).collect();
    for (i, name) in header.iter().enumerate() {
        if let Some(first) = header[..i].iter().position(|h| h == name) {
            bail!(
                "{}:{}: column `{name}` appears twice (columns {} and {})",
                path.display(),
                header_at + 1,
                first + 1,
                i + 1
            );
        }
    }
    let names = <PointMassWheelParams as ParamSet<f64, 7>>::NAMES;
    let cols: Vec<usize> = names
        .iter()
        .map(|n| {
            header
                .iter()
                .position(|h| h == n)
                .ok_or_else(|| anyhow!("{}: no column `{n}`", path.display()))
        })
        .collect::<Result<_>>()?;
    let sigma_cols = ["sigma_pos", "sigma_theta"].map(|n| header.iter().position(|h| *h == n));
    // Both noise scales or neither: one alone would be dropped for the
    // default pose noise without a word.
    if let [Some(c), None] | [None, Some(c)] = sigma_cols {
        let other = if header[c] == "sigma_pos" {
            "sigma_theta"
        } else {
            "sigma_pos"
        };
        bail!(
            "{}:{}: column `{}` without `{other}`; the pose noise needs both, or neither for the default",
            path.display(),
            header_at + 1,
            header[c]
        );
    }
    let mut draws = Vec::new();
    for (i, line) in lines {
        let line_no = i + 1;
        let fields: Vec<&str> = line.split(',').map(str::trim).collect();
        if fields.len() != header.len() {
            bail!(
                "{}:{line_no}: {} fields, but the header has {}",
                path.display(),
                fields.len(),
                header.len()
            );
        }
        // Every column index is the header's, and the row has as many fields.
        let value = |c: usize| -> Result<f64> {
            let f = fields[c];
            let v = f
                .parse::<f64>()
                .with_context(|| format!("{}:{line_no}: `{f}` is not a number", path.display()))?;
            if !v.is_finite() {
                bail!("{}:{line_no}: `{}` is {v}", path.display(), header[c]);
            }
            Ok(v)
        };
        let mut a = [0.0; 7];
        for (x, &c) in a.iter_mut().zip(&cols) {
            *x = value(c)?;
        }
        if let Some(priors) = priors {
            for ((&v, &c), prior) in a.iter().zip(&cols).zip(priors) {
                if !prior.supports(v) {
                    bail!(
                        "{}:{line_no}: `{}` = {} is outside its prior's support [{}, {}] in `{object}`'s object file",
                        path.display(),
                        header[c],
                        fields[c],
                        prior.lower,
                        prior.upper
                    );
                }
            }
        }
        let p = PointMassWheelParams::from_array(a);
        p.validate().with_context(|| format!("{}:{line_no}", path.display()))?;
        let sigma = match sigma_cols {
            [Some(a), Some(b)] => {
                let mut s = [0.0; 2];
                for (x, c) in s.iter_mut().zip([a, b]) {
                    *x = value(c)?;
                    if *x < 0.0 {
                        bail!(
                            "{}:{line_no}: `{}` = {x} is negative; a noise scale is at least 0",
                            path.display(),
                            header[c]
                        );
                    }
                }
                Some(s)
            }
            _ => None,
        };
        draws.push(Draw { params: p, sigma });
    }
    if draws.is_empty() {
        bail!("{}: no draws", path.display());
    }
    Ok(draws)
}

/// The Φ1 priors of `object`, to check its draws by line; `None` when the
/// object or its priors are missing or bad, which [`cell`] then names.
pub(crate) fn point_mass_priors(loaded: &scenarios::Loaded, object: &str) -> Option<[Prior; 7]> {
    let spec = loaded.objects.iter().find(|s| s.name == object)?;
    spec.priors.point_mass_wheel().ok()
}

/// The trials' cell of `object` and `task` from a loaded scenario folder,
/// planning with the mean of `draws` (the prior means when `None`).
pub(crate) fn cell(
    loaded: &scenarios::Loaded,
    scenario_dir: &Path,
    object: &str,
    task: u32,
    draws: Option<Vec<Draw>>,
) -> Result<Cell> {
    let spec = loaded
        .objects
        .iter()
        .find(|s| s.name == object)
        .ok_or_else(|| anyhow!("no object `{object}` in {}", scenario_dir.join("objects").display()))?;
    let task = loaded
        .tasks
        .iter()
        .find(|t| t.id == task)
        .ok_or_else(|| anyhow!("no task {task} in {}", scenario_dir.join("tasks.toml").display()))?;
    // The pair must work before any trial runs: a start inside the furniture
    // or a goal the object cannot stand at is the scenario's error, not a
    // trial's failure.
    caster_scenario::validate_task(&loaded.room, &loaded.robot, spec, task)?;
    let config = loaded.controller.for_object(&spec.name)?;
    Cell::new(spec, &loaded.robot, &loaded.room, task, config, draws).with_context(|| {
        format!(
            "the cell of `{object}` in task {} (controller settings from {})",
            task.id, loaded.controller.origin
        )
    })
}

/// Runs the trials and prints the results.
pub fn run(scenario_dir: &Path, o: &Options) -> Result<()> {
    let trial = |seed| -> Result<TrialSpec> {
        Ok(TrialSpec {
            method: Method::parse(&o.method)?,
            plant: PlantKind::parse(&o.plant)?,
            seed,
            time_limit: o.time_limit,
            latency: o.latency,
            region: o.region,
        })
    };
    // The trials' own check, before anything is loaded: `time_limit`,
    // `latency` and `region` are --time-limit, --latency and --region.
    trial(o.seed)?
        .validate()
        .context("the options --time-limit, --latency and --region")?;
    if o.trials == 0 {
        bail!("--trials is 0; a success rate needs at least one trial");
    }
    // Trial k's seed is --seed + k: a sum past u64 would wrap to seed 0 and
    // rerun the first seeds as if they were new.
    if o.seed.checked_add(o.trials as u64 - 1).is_none() {
        bail!(
            "--seed {} with --trials {}: trial k takes seed + k, which passes {}; take a smaller seed",
            o.seed,
            o.trials,
            u64::MAX
        );
    }
    let loaded = scenarios::load(scenario_dir)?;
    let priors = point_mass_priors(&loaded, &o.object);
    let draws = match &o.posterior {
        Some(dir) => Some(read_draws(dir, &o.object, priors.as_ref())?),
        None => None,
    };
    let cell = cell(&loaded, scenario_dir, &o.object, o.task, draws)?;
    // The figures' folder is made before the first trial runs, not after it.
    if let Some(parent) = o.svg.as_deref().and_then(Path::parent) {
        crate::make_folder(parent).context("the option --svg")?;
    }
    let mut outcomes = Vec::new();
    let mut plan = Histogram::default();
    let mut opt = Histogram::default();
    for k in 0..o.trials {
        let seed = o.seed + k as u64;
        let spec = trial(seed)?;
        let mut print = |line: String| report(&line);
        let trace: Option<&mut dyn FnMut(String)> = if o.verbose { Some(&mut print) } else { None };
        let x = run_trial(&cell, &spec, trace)?;
        if let Some(base) = &o.svg {
            let path = if o.trials == 1 {
                base.clone()
            } else {
                base.with_extension(format!("{k}.svg"))
            };
            crate::plot::trial(&path, &cell.room, &cell.spec, cell.poses.object_goal, &x.history)
                .map_err(|e| anyhow!("drawing {}: {e}", path.display()))?;
        }
        report(&format!(
            "trial {k} seed {seed}: {} in {:.1} s, error {:.3} m / {:.3} rad, mode {}, repositions {}, regrasps {}, leg overlap {:.3} m{}{}{}",
            if x.success { "success" } else { "failure" },
            x.time_s,
            x.pos_err,
            x.ori_err,
            x.last_mode,
            x.repositions,
            x.regrasps,
            x.leg_overlap.unwrap_or(f64::NAN),
            x.leg_overlap_mode
                .as_ref()
                .map_or(String::new(), |m| format!(" in {m}")),
            x.collision
                .as_ref()
                .map_or(String::new(), |c| format!(", collision {c}")),
            // Problems that could not be built or solved: a plan missing for a reason, not infeasibility.
            if x.solver_errors > 0 {
                format!(", {} planning errors", x.solver_errors)
            } else {
                String::new()
            }
        ));
        plan.merge(&x.plan);
        opt.merge(&x.opt);
        outcomes.push(x);
    }
    let n = outcomes.len().max(1) as f64;
    let mean = |f: &dyn Fn(&Outcome) -> f64| outcomes.iter().map(f).sum::<f64>() / n;
    let successes = outcomes.iter().filter(|x| x.success).count();
    let json = serde_json::json!({
        "object": o.object, "task": o.task, "method": o.method, "plant": o.plant, "trials": outcomes.len(),
        "successes": successes, "success_rate": successes as f64 / n,
        "collisions": outcomes.iter().filter(|x| x.collision.is_some()).count(),
        "pos_err_mean": mean(&|x| x.pos_err), "ori_err_mean": mean(&|x| x.ori_err), "time_s_mean": mean(&|x| x.time_s),
        "regrasps_mean": mean(&|x| x.regrasps as f64), "repositions_mean": mean(&|x| x.repositions as f64),
        "plan_ms_median": plan.quantile(0.5), "plan_ms_p99": plan.quantile(0.99),
        "opt_ms_median": opt.quantile(0.5), "opt_ms_p99": opt.quantile(0.99),
        "leg_overlap_max": outcomes.iter().filter_map(|x| x.leg_overlap).fold(0.0, f64::max),
    });
    report(&json.to_string());
    Ok(())
}

#[allow(clippy::print_stdout)]
fn report(line: &str) {
    println!("{line}");
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_seed_whose_trials_would_wrap_past_u64_is_refused_before_any_work() {
        let o = |seed, trials| Options {
            object: "walker".into(),
            task: 1,
            trials,
            plant: "model".into(),
            seed,
            time_limit: 180.0,
            verbose: false,
            latency: 0.0,
            region: [0.1, 0.2],
            method: "mpc".into(),
            svg: None,
            posterior: None,
        };
        // No scenarios folder: the refusal comes first, or this would fail
        // on the folder instead.
        let nowhere = Path::new("no-such-folder");
        let err = format!("{:#}", run(nowhere, &o(u64::MAX, 2)).expect_err("refused"));
        assert!(err.contains("--seed 18446744073709551615 with --trials 2"), "{err}");
        let err = format!("{:#}", run(nowhere, &o(u64::MAX, 1)).expect_err("no folder"));
        assert!(
            err.contains("no-such-folder"),
            "one trial at the last seed is fine: {err}"
        );
    }

    #[test]
    fn draws_are_read_as_the_datasets_are_and_a_column_given_twice_is_refused() {
        let dir = std::env::temp_dir().join(format!("caster-draws-test-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("mkdir");
        let header = "m,inertia,x_c,y_c,mu_x,mu_y,theta_mu";
        let row = "3.2,0.2,0.0,0.05,50,12,0.01";
        let write = |text: &str| std::fs::write(dir.join("draws.csv"), text).expect("write");
        // A byte-order mark, spaces about the names, Windows line ends and a trailing blank line.
        write(&format!(
            "\u{feff}{}\r\n{row}\r\n{row}\r\n\r\n",
            header.replace(',', ", ")
        ));
        let draws = read_draws(&dir, "walker", None).expect("read");
        assert_eq!(draws.len(), 2);
        assert_eq!(draws[0].params.mu_x, 50.0);
        write(&format!("{header},m\n{row},9\n"));
        let err = format!("{:#}", read_draws(&dir, "walker", None).expect_err("refused"));
        assert!(err.contains(":1:") && err.contains("`m` appears twice"), "{err}");
        write(&format!("{header}\n{row}\n\n3.2,0.2\n"));
        let err = format!("{:#}", read_draws(&dir, "walker", None).expect_err("refused"));
        assert!(err.contains(":4:") && err.contains("2 fields"), "{err}");
        // A draw outside its prior's support is named by its line, past a
        // blank one, so that the row counts differ from the lines.
        let prior = |lower, upper| Prior {
            mean: 1.0,
            sd: 1.0,
            lower,
            upper,
        };
        let priors = [prior(0.5, 15.0), prior(0.01, 3.0), prior(-1.0, 1.0), prior(-1.0, 1.0)]
            .into_iter()
            .chain([prior(0.0, 200.0); 3])
            .collect::<Vec<_>>()
            .try_into()
            .expect("seven");
        write(&format!("{header}\n{row}\n\n{row}\n{}\n", row.replacen("3.2", "20", 1)));
        assert_eq!(read_draws(&dir, "walker", None).expect("no priors, no check").len(), 3);
        let err = format!("{:#}", read_draws(&dir, "walker", Some(&priors)).expect_err("refused"));
        assert!(
            err.contains(":5:") && err.contains("`m` = 20") && err.contains("[0.5, 15]"),
            "{err}"
        );
        // Cut short in its last column, the row would parse with the number cut.
        write(&format!("{header}\n{row}\n{}", &row[..row.len() - 1]));
        let err = format!("{:#}", read_draws(&dir, "walker", None).expect_err("refused"));
        assert!(err.contains(":3:") && err.contains("cut short"), "{err}");
        // One noise scale without the other.
        write(&format!("{header},sigma_pos\n{row},0.01\n"));
        let err = format!("{:#}", read_draws(&dir, "walker", None).expect_err("refused"));
        assert!(
            err.contains(":1:") && err.contains("`sigma_pos` without `sigma_theta`"),
            "{err}"
        );
        write(&format!("{header},sigma_theta,sigma_pos\n{row},0.01,0.002\n"));
        let both = read_draws(&dir, "walker", None).expect("both");
        assert_eq!(both[0].sigma, Some([0.002, 0.01]));
        // A summary that is there but not text is refused, not taken for
        // absent: its object check would have been skipped.
        write(&format!("{header}\n{row}\n"));
        std::fs::write(dir.join("summary.json"), b"{\"object\": \"walker\xff\"}").expect("write");
        let err = format!("{:#}", read_draws(&dir, "walker", None).expect_err("refused"));
        assert!(err.contains("cannot read") && err.contains("summary.json"), "{err}");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
