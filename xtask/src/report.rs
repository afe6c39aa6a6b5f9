//! The reproduction's report: `report.json`, `REPORT.md` and `figures/*.svg` from `trials.jsonl`,
//! the posteriors and the model errors under the output folder.

use crate::reproduce::{
    Options, PAPER_PHYSICAL, PAPER_SIM, Phase, Record, Selection, cell_config, phase_cells, posterior, protocol,
    read_records,
};
use crate::scenarios;
use crate::simulate;
use crate::stats::{mcnemar_exact, wilson95};
use anyhow::{Context, Result, anyhow};
use caster_learner::{at_bound, model_cli_name};
use caster_model::ModelKind;
use caster_trials::{Histogram, Method, Outcome, TrialSpec};
use plotters::prelude::*;
use serde_json::{Value, json};
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::fs;
use std::path::Path;

/// The aggregate of one (phase, object, task, method) cell.
#[derive(Clone, Debug, Default)]
struct Agg {
    trials: usize,
    successes: usize,
    collisions: usize,
    pos_err: f64,
    ori_err: f64,
    time_s: f64,
    time_success_s: f64,
    regrasps: f64,
    repositions: f64,
    /// Trials whose robot body went over `LEG_OVERLAP` into a leg, and
    /// trials recorded before that was measured.
    leg_overlaps: usize,
    unmeasured: usize,
    errors: Vec<(f64, f64)>,
}

/// How deep into a leg it does not hold the robot's body must go for the
/// report to count the trial [m]: the `model` plant lets it pass
/// (docs/sim.md), and a real robot would have shoved the object.
const LEG_OVERLAP: f64 = 0.02;

impl Agg {
    fn add(&mut self, r: &Record) {
        let x = &r.outcome;
        self.trials += 1;
        self.successes += usize::from(x.success);
        self.collisions += usize::from(x.collision.is_some());
        self.pos_err += x.pos_err;
        self.ori_err += x.ori_err;
        self.time_s += x.time_s;
        if x.success {
            self.time_success_s += x.time_s;
        }
        self.regrasps += x.regrasps as f64;
        self.repositions += x.repositions as f64;
        match x.leg_overlap {
            Some(d) => self.leg_overlaps += usize::from(d > LEG_OVERLAP),
            None => self.unmeasured += 1,
        }
        self.errors.push((x.pos_err, x.ori_err));
    }

    /// Trials with the body over 2 cm into a leg; `None` if any trial of
    /// the cell was recorded before it was measured.
    fn leg_overlaps(&self) -> Option<usize> {
        (self.unmeasured == 0).then_some(self.leg_overlaps)
    }

    fn rate(&self) -> f64 {
        100.0 * self.successes as f64 / self.trials.max(1) as f64
    }

    /// The 95 % Wilson interval of the success rate, in percent.
    fn interval(&self) -> Option<(f64, f64)> {
        wilson95(self.successes, self.trials).map(|(lo, hi)| (100.0 * lo, 100.0 * hi))
    }

    fn json(&self) -> Value {
        let n = self.trials.max(1) as f64;
        let ci = |k| wilson95(k, self.trials).map(|(lo, hi)| [lo, hi]);
        json!({
            "trials": self.trials,
            "successes": self.successes,
            "success_rate": self.successes as f64 / n,
            "success_ci95": ci(self.successes),
            "collisions": self.collisions,
            "collision_ci95": ci(self.collisions),
            "pos_err_mean": self.pos_err / n,
            "ori_err_mean": self.ori_err / n,
            "time_s_mean": self.time_s / n,
            "time_s_mean_success": if self.successes > 0 { json!(self.time_success_s / self.successes as f64) } else { Value::Null },
            "regrasps_mean": self.regrasps / n,
            "repositions_mean": self.repositions / n,
            "leg_overlaps": self.leg_overlaps(),
        })
    }
}

type Key = (Phase, String, u32, Method);

/// The trials of a cell that only one method succeeded in, MPC's and LQR's,
/// over the trial indices both ran: trial k of both shares a seed, so the
/// same draw and the same noise.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
struct Paired {
    mpc_only: usize,
    lqr_only: usize,
}

impl Paired {
    fn p_value(&self) -> f64 {
        mcnemar_exact(self.mpc_only, self.lqr_only)
    }

    fn json(&self) -> Value {
        json!({"mpc_only": self.mpc_only, "lqr_only": self.lqr_only, "p_value": self.p_value()})
    }
}

/// Each (phase, object, task)'s [`Paired`] counts from the outcome of every trial.
fn pair_up(
    outcomes: &BTreeMap<(Phase, String, u32, usize), [Option<bool>; 2]>,
) -> BTreeMap<(Phase, String, u32), Paired> {
    let mut pairs: BTreeMap<(Phase, String, u32), Paired> = BTreeMap::new();
    for ((phase, object, task, _), both) in outcomes {
        if let [Some(mpc), Some(lqr)] = *both {
            let p = pairs.entry((*phase, object.clone(), *task)).or_default();
            p.mpc_only += usize::from(mpc && !lqr);
            p.lqr_only += usize::from(lqr && !mpc);
        }
    }
    pairs
}

fn get_agg<'a>(aggs: &'a BTreeMap<Key, Agg>, phase: Phase, object: &str, task: u32, m: Method) -> Option<&'a Agg> {
    aggs.get(&(phase, object.to_string(), task, m))
}

fn paper_rate(object: &str, task: u32) -> Option<f64> {
    PAPER_SIM
        .iter()
        .find(|r| r.0 == object)
        .and_then(|r| r.1.get(task as usize - 1).copied())
}

/// Writes the report from everything recorded under `o.out` for the current configuration.
pub(crate) fn write(
    o: &Options,
    loaded: &scenarios::Loaded,
    sel: &Selection,
    scenario_hash: u64,
    timings: &BTreeMap<&str, f64>,
    pool: &rayon::ThreadPool,
) -> Result<()> {
    let mut records = read_records(&o.out.join("trials.jsonl"))?;
    // trials.jsonl is in the order the trials finished, which the threads
    // decide; sums and scatter plots are taken in the trials' order, so
    // that one configuration gives the same report byte for byte.
    records.sort_by(|a, b| {
        (a.phase, &a.object, a.task, a.method, a.trial).cmp(&(b.phase, &b.object, b.task, b.method, b.trial))
    });
    // Only the trials of the current configuration of each selected cell count.
    let mut configs = BTreeMap::new();
    for phase in [Phase::Sim, Phase::Physical, Phase::Hifi] {
        let (_, n, latency, region, _) = protocol(phase, sel.trials);
        for (object, task) in phase_cells(phase, &sel.objects, &sel.tasks) {
            if let Ok((_, h)) = posterior(&o.out, loaded, &object) {
                let c = cell_config(scenario_hash, h, phase, &format!("{latency} {region:?}"), o.seed);
                configs.insert((phase, object, task), (c, n));
            }
        }
    }
    let mut aggs: BTreeMap<Key, Agg> = BTreeMap::new();
    let mut outcomes = BTreeMap::new();
    let mut planning: BTreeMap<String, (Histogram, Histogram, usize, usize, usize, usize)> = BTreeMap::new();
    for r in &records {
        let Some((config, n)) = configs.get(&(r.phase, r.object.clone(), r.task)) else {
            continue;
        };
        if &r.config != config || r.trial >= *n {
            continue;
        }
        aggs.entry((r.phase, r.object.clone(), r.task, r.method))
            .or_default()
            .add(r);
        let both: &mut [Option<bool>; 2] = outcomes
            .entry((r.phase, r.object.clone(), r.task, r.trial))
            .or_default();
        both[usize::from(r.method == Method::Lqr)] = Some(r.outcome.success);
        if r.phase == Phase::Sim && r.method == Method::Mpc {
            let p = planning.entry(r.object.clone()).or_default();
            p.0.merge(&r.outcome.plan);
            p.1.merge(&r.outcome.opt);
            p.2 += r.outcome.solves;
            p.3 += r.outcome.nodes;
            p.4 += r.outcome.warm_starts;
            p.5 += r.outcome.warm_start_hits;
        }
    }

    let pairs = pair_up(&outcomes);

    let figures = o.out.join("figures");
    crate::make_folder(&figures)?;
    let mut figure_errors = Vec::new();
    let mut note = |what: &str, r: Result<(), Box<dyn std::error::Error>>| {
        if let Err(e) = r {
            figure_errors.push(format!("{what}: {e}"));
        }
    };
    note(
        "success rates",
        success_figure(&figures.join("success_rates.svg"), &aggs, sel),
    );
    for object in &sel.objects {
        note(
            "errors",
            error_scatter(&figures.join(format!("errors_{object}.svg")), object, &aggs, sel),
        );
    }
    if sel.objects.iter().any(|o| o == "walker") {
        for &task in &sel.tasks {
            let path = trajectory_path(&o.out, task);
            let key = configs
                .get(&(Phase::Sim, "walker".to_string(), task))
                .map(|(c, _)| c.as_str());
            note(
                "trajectories",
                trajectory_figure(&path, key, o, loaded, task, pool).map_err(|e| e.to_string().into()),
            );
        }
    }

    // report.json
    let cells = |phase: Phase| -> Value {
        let mut m = serde_json::Map::new();
        for ((p, object, task, method), a) in &aggs {
            if *p != phase {
                continue;
            }
            let obj = m.entry(object.clone()).or_insert_with(|| json!({}));
            let t = obj
                .as_object_mut()
                .map(|o| o.entry(task.to_string()).or_insert_with(|| json!({})))
                .and_then(|t| t.as_object_mut());
            if let Some(t) = t {
                t.insert(method.name().into(), a.json());
                if let Some(p) = pairs.get(&(phase, object.clone(), *task)) {
                    t.insert("paired".into(), p.json());
                }
            }
        }
        Value::Object(m)
    };
    let mut learning = serde_json::Map::new();
    for object in &sel.objects {
        let mut per = serde_json::Map::new();
        for kind in ModelKind::ALL {
            let p = o
                .out
                .join("learn")
                .join(object)
                .join(model_cli_name(kind))
                .join("summary.json");
            if let Ok(text) = fs::read_to_string(&p) {
                let v: Value = serde_json::from_str(&text).with_context(|| format!("{} is not JSON", p.display()))?;
                per.insert(model_cli_name(kind).into(), v);
            }
        }
        learning.insert(object.clone(), Value::Object(per));
    }
    let models: Value = fs::read_to_string(o.out.join("models").join("errors.json"))
        .ok()
        .and_then(|t| serde_json::from_str(&t).ok())
        .unwrap_or(Value::Null);
    let mut planning_json = serde_json::Map::new();
    for (object, (plan, opt, solves, nodes, warm, hits)) in &planning {
        planning_json.insert(
            object.clone(),
            json!({
                "steps": plan.count(), "median": plan.quantile(0.5), "p99": plan.quantile(0.99),
                "opt_steps": opt.count(), "opt_median": opt.quantile(0.5), "opt_p99": opt.quantile(0.99),
                "solves": solves, "nodes_per_solve": *nodes as f64 / (*solves).max(1) as f64,
                "warm_starts": warm, "warm_start_hits": hits,
            }),
        );
    }
    let report = json!({
        "sim": cells(Phase::Sim),
        "hifi": cells(Phase::Hifi),
        "physical": cells(Phase::Physical),
        "learning": learning,
        "models": models,
        "planning_ms": planning_json,
        "paper": {
            "sim": PAPER_SIM.iter().map(|(o, r)| (o.to_string(), json!(r))).collect::<serde_json::Map<_, _>>(),
            "physical": PAPER_PHYSICAL.iter().map(|(t, s, time)| json!({"task": t, "success_rate": s / 100.0, "time_s_mean": time})).collect::<Vec<_>>(),
        },
        "config": {
            "trials": sel.trials, "quick": o.quick, "seed": o.seed, "objects": sel.objects, "tasks": sel.tasks,
            "scenarios_hash": format!("{scenario_hash:016x}"), "time_limit_s": 180.0,
            "phase_wall_s": timings,
        },
    });
    let json_path = o.out.join("report.json");
    fs::write(&json_path, serde_json::to_string_pretty(&report)?)
        .with_context(|| format!("cannot write {}", json_path.display()))?;

    // The priors' bounds, for the learning tables' bound marks: from the
    // object files rather than summary.json, so posteriors cached before the
    // summaries carried them are marked too.
    let mut supports = BTreeMap::new();
    for object in &sel.objects {
        let spec = crate::learn::load_object(&o.scenarios.join("objects").join(format!("{object}.toml")))?;
        supports.insert(object.clone(), prior_supports(&spec)?);
    }
    let md = markdown(o, sel, &aggs, &pairs, &report, &supports, &figure_errors);
    let md_path = o.out.join("REPORT.md");
    fs::write(&md_path, md).with_context(|| format!("cannot write {}", md_path.display()))?;
    check(&json_path, sel, o)?;
    Ok(())
}

/// Fails unless `report.json` parses and holds every selected cell of every phase that ran.
fn check(path: &Path, sel: &Selection, o: &Options) -> Result<()> {
    let text = fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    let v: Value = serde_json::from_str(&text).with_context(|| format!("{} is not JSON", path.display()))?;
    let mut missing = Vec::new();
    for phase in [Phase::Sim, Phase::Physical, Phase::Hifi] {
        if o.only.is_some_and(|p| p != phase) {
            continue;
        }
        let (_, n, _, _, methods) = protocol(phase, sel.trials);
        for (object, task) in phase_cells(phase, &sel.objects, &sel.tasks) {
            for m in methods {
                let cell = &v[phase.name()][&object][task.to_string()][m.name()];
                if cell["trials"].as_u64() != Some(n as u64) {
                    missing.push(format!("{}/{object}/{task}/{}", phase.name(), m.name()));
                }
            }
        }
    }
    if o.only.is_none_or(|p| p == Phase::Learning) {
        for object in &sel.objects {
            for kind in ModelKind::ALL {
                if v["learning"][object][model_cli_name(kind)]["params"].is_null() {
                    missing.push(format!("learning/{object}/{}", model_cli_name(kind)));
                }
            }
        }
    }
    if !missing.is_empty() {
        return Err(anyhow!(
            "{}: {} cells missing or incomplete: {}",
            path.display(),
            missing.len(),
            missing.join(", ")
        ));
    }
    Ok(())
}

/// Each model's Φ supports (lower, upper), in its parameters' order.
type Supports = Vec<(ModelKind, Vec<(f64, f64)>)>;

fn prior_supports(spec: &caster_model::ObjectSpec) -> Result<Supports> {
    ModelKind::ALL
        .into_iter()
        .map(|kind| Ok((kind, spec.priors.of(kind)?.iter().map(|p| (p.lower, p.upper)).collect())))
        .collect()
}

fn markdown(
    o: &Options,
    sel: &Selection,
    aggs: &BTreeMap<Key, Agg>,
    pairs: &BTreeMap<(Phase, String, u32), Paired>,
    report: &Value,
    supports: &BTreeMap<String, Supports>,
    figure_errors: &[String],
) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "# Caster: reproduction of the paper\n");
    let _ = writeln!(
        s,
        "Written by `cargo xtask reproduce{}` with {} trials per cell, base seed {}. Every number below is \
         measured by this run (or read from its cache under `{}`); the paper's numbers are beside ours. \
         Schema of `report.json`: docs/reproduce.md.\n",
        if o.quick { " --quick" } else { "" },
        sel.trials,
        o.seed,
        // Relative to the workspace, so a committed copy names no machine's path.
        o.out.strip_prefix(crate::workspace_root()).unwrap_or(&o.out).display()
    );

    // 1. Learning.
    let _ = writeln!(s, "## 1. Learned parameters\n");
    let _ = writeln!(
        s,
        "Posterior mean and 94% HDI per parameter, with R̂ and bulk/tail ESS. The data come from the \
         contact plant (docs/datasets.md), which is not in any model's family: only mass, inertia and \
         centre of mass have a ground truth to compare with (`datasets/<object>/truth.toml`). An HDI \
         marked *at the lower (upper) bound* is piled against its prior's bound (docs/learner.md): the \
         prior, not the data, ends it there.\n"
    );
    for object in &sel.objects {
        let truth = truth_of(&o.datasets, object);
        for kind in ModelKind::ALL {
            let v = &report["learning"][object][model_cli_name(kind)];
            let Some(params) = v["params"].as_object() else {
                let _ = writeln!(s, "- {object}, {}: not learned in this run.\n", model_cli_name(kind));
                continue;
            };
            let _ = writeln!(
                s,
                "**{object}, {}** ({} chains × {} draws after {} warm-up, {} divergences, {:.0} s)\n",
                model_cli_name(kind),
                v["chains"],
                v["draws"],
                v["tune"],
                v["divergences"],
                v["wall_s"].as_f64().unwrap_or(f64::NAN)
            );
            let _ = writeln!(s, "| parameter | mean | 94% HDI | R̂ | ESS bulk | ESS tail | truth |");
            let _ = writeln!(s, "|---|---|---|---|---|---|---|");
            let support = supports
                .get(object)
                .and_then(|m| m.iter().find(|(k, _)| *k == kind))
                .map(|(_, v)| v);
            for (k, name) in kind.param_names().iter().enumerate() {
                let p = &params[*name];
                let f = |k: &str| p[k].as_f64().unwrap_or(f64::NAN);
                let t = truth.get(*name).map_or("—".to_string(), |t| format!("{t:.3}"));
                // Piled against a prior bound (`cargo xtask learn` warns of it):
                // the HDI says where the prior stopped the data, not where they point.
                let bound = match support.and_then(|v| v.get(k)) {
                    Some(&ends) => at_bound((f("hdi_3"), f("hdi_97")), ends)
                        .map_or(String::new(), |b| format!(" *at the {} bound*", b.name())),
                    None => String::new(),
                };
                let _ = writeln!(
                    s,
                    "| {name} | {:.3} | [{:.3}, {:.3}]{bound} | {:.3} | {:.0} | {:.0} | {t} |",
                    f("mean"),
                    f("hdi_3"),
                    f("hdi_97"),
                    f("r_hat"),
                    f("ess_bulk"),
                    f("ess_tail")
                );
            }
            let _ = writeln!(s);
        }
    }

    // 2. Models.
    let _ = writeln!(s, "## 2. Model comparison\n");
    if report["models"].is_null() {
        let _ = writeln!(s, "Not run (`--only models`).\n");
    } else {
        let _ = writeln!(
            s,
            "Final displacement error on each object's 20 test trajectories, posterior-mean parameters, \
             without feedback and with the state reset to the measurement every 2 s (the paper's figure). \
             Figures: [bar chart](models/errors.svg), overlays in `models/`.\n"
        );
        let _ = writeln!(s, "```json\n{}\n```\n", report["models"]);
    }

    // 3. Simulation.
    let _ = writeln!(s, "## 3. Simulation trials (`model` plant)\n");
    let _ = writeln!(
        s,
        "True parameters drawn from the point-mass posterior per trial, planning with its mean, process \
         and sensor noise; success within 0.1 m and 0.2 rad of the goal in 180 s with no collision. \
         MPC and LQR trial k share a seed (paired).\n\n![success rates](figures/success_rates.svg)\n"
    );
    success_table(&mut s, Phase::Sim, sel, aggs);
    cell_table(&mut s, Phase::Sim, sel, aggs);
    let _ = writeln!(s, "Final errors per object and task (MPC), goal region dashed:\n");
    for object in &sel.objects {
        let _ = writeln!(s, "![{object}](figures/errors_{object}.svg)");
    }
    let _ = writeln!(s);
    if sel.objects.iter().any(|o| o == "walker") {
        let _ = writeln!(s, "MPC against LQR, walker, trial 0 of each task:\n");
        for t in &sel.tasks {
            let _ = writeln!(s, "![task {t}](figures/trajectories_walker_task{t}.svg)");
        }
        let _ = writeln!(s);
    }

    // 4. Physical-style.
    let _ = writeln!(s, "## 4. Physical-style trials (contact plant, 0.1 s mocap latency)\n");
    let _ = writeln!(
        s,
        "The walker, 0.2 m / 0.3 rad goal region, as the paper's physical runs.\n"
    );
    let _ = writeln!(
        s,
        "| task | trials | Caster success | paper | Caster mean time [s] | paper |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|");
    for (task, rate, time) in PAPER_PHYSICAL {
        if let Some(a) = get_agg(aggs, Phase::Physical, "walker", task, Method::Mpc) {
            let t = if a.successes > 0 {
                format!("{:.0}", a.time_success_s / a.successes as f64)
            } else {
                "—".into()
            };
            let _ = writeln!(
                s,
                "| {task} | {} | {:.0}% | {rate:.0}% | {t} | {time:.0} |",
                a.trials,
                a.rate()
            );
        }
    }
    let _ = writeln!(s);

    // 5. Hifi.
    let _ = writeln!(s, "## 5. Beyond the paper: the same table on the contact plant\n");
    let _ = writeln!(
        s,
        "The object is the contact simulator (fixed wheels, swivel casters, Coulomb glides), planning with \
         the point-mass posterior mean learned from its data: the model error the paper could not test.\n"
    );
    success_table(&mut s, Phase::Hifi, sel, aggs);
    cell_table(&mut s, Phase::Hifi, sel, aggs);

    // 6. Planning.
    let _ = writeln!(s, "## 6. Planning time (simulation trials, MPC)\n");
    let _ = writeln!(
        s,
        "Per control step, in every mode (driving and grasping steps plan little or nothing), and on the steps \
         where Algorithm 1 was called: it keeps its manipulation plans while the object stands still and skips \
         the legs that cannot be reached or cannot win (docs/controller.md), so a call may solve nothing. One \
         MPC step on its own: `cargo bench -p caster-solver --bench mpc_step` (docs/PERFORMANCE.md). Quantiles \
         from 20-per-decade log bins (within 12% above the true value).\n"
    );
    let _ = writeln!(
        s,
        "| object | steps | median [ms] | p99 [ms] | Algorithm-1 steps | median [ms] | p99 [ms] | B&B solves | nodes/solve | warm starts | warm-start hits |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|---|---|");
    if let Some(p) = report["planning_ms"].as_object() {
        for (object, v) in p {
            let f = |k: &str| v[k].as_f64().unwrap_or(f64::NAN);
            let _ = writeln!(
                s,
                "| {object} | {} | {:.2} | {:.1} | {} | {:.1} | {:.1} | {} | {:.1} | {} | {} |",
                v["steps"],
                f("median"),
                f("p99"),
                v["opt_steps"],
                f("opt_median"),
                f("opt_p99"),
                v["solves"],
                f("nodes_per_solve"),
                v["warm_starts"],
                v["warm_start_hits"]
            );
        }
    }
    let _ = writeln!(s);

    // 7. Differences.
    let _ = writeln!(s, "## 7. Where we differ and why\n");
    s.push_str(&differences(sel, aggs, pairs));
    let _ = writeln!(
        s,
        "- The data are our contact simulator's, not the paper's furniture, and the `model` plant is the \
         learned point-mass family itself: a trial's truth differs from the planning model only by the \
         posterior's spread and the noise. Where that posterior is narrow, LQR tracking its first plan \
         meets little model error, unlike the paper's LQR; section 5 adds the model error back.\n\
         - The LQR baseline has a safety stop the paper does not describe: each period it rolls its \
         tracking law out 2 s on the planning model, and when that rollout comes within 2 cm of the room, \
         or nearer than it already is, it stops, lets go and stays put for the rest of the trial, a failure (docs/controller.md, \
         \"The LQR baseline\").\n\
         - The robot's motion between grasps uses the pose-only path problem and pure pursuit rather than \
         the exact-curvature `opt_motion` (docs/controller.md), for planning time.\n"
    );
    if !figure_errors.is_empty() {
        let _ = writeln!(s, "Figures that could not be drawn: {}.\n", figure_errors.join("; "));
    }
    s
}

/// A percentage to two significant figures or so: 0.13, 2.4, 21.
fn percent(x: f64) -> String {
    if x == 0.0 || x >= 10.0 {
        format!("{x:.0}")
    } else if x >= 1.0 {
        format!("{x:.1}")
    } else {
        format!("{x:.2}")
    }
}

/// Section 7's measured lines: the cells below the paper, the cells where
/// LQR is not below MPC, each MPC rate's interval against the paper's
/// rate, the paired test of MPC against LQR, the collisions by phase and
/// method (with the MPC cells they happened in), and the cells with fewer
/// trials than asked.
fn differences(sel: &Selection, aggs: &BTreeMap<Key, Agg>, pairs: &BTreeMap<(Phase, String, u32), Paired>) -> String {
    let mut s = String::new();
    let mut below = Vec::new();
    let mut lqr_not_below = Vec::new();
    // The paper's rate against MPC's interval: under it, inside it, over it.
    let mut against: [Vec<String>; 3] = Default::default();
    for object in &sel.objects {
        for &task in &sel.tasks {
            let (Some(m), Some(l)) = (
                get_agg(aggs, Phase::Sim, object, task, Method::Mpc),
                get_agg(aggs, Phase::Sim, object, task, Method::Lqr),
            ) else {
                continue;
            };
            if let Some(p) = paper_rate(object, task)
                && m.rate() < p
            {
                below.push(format!("{object} task {task} ({:.0}% vs {p:.0}%)", m.rate()));
            }
            if let (Some(p), Some((lo, hi))) = (paper_rate(object, task), m.interval()) {
                let side = usize::from(p >= lo) + usize::from(p > hi);
                against[side].push(format!(
                    "{object} task {task} (MPC {:.0}% [{:.0}, {:.0}], paper {p:.0}%)",
                    m.rate(),
                    lo,
                    hi
                ));
            }
            if l.rate() >= m.rate() {
                lqr_not_below.push(format!(
                    "{object} task {task} (LQR {:.0}%, MPC {:.0}%)",
                    l.rate(),
                    m.rate()
                ));
            }
        }
    }
    let list = |v: &[String]| if v.is_empty() { "none".to_string() } else { v.join("; ") };
    let _ = writeln!(s, "- Simulation cells where MPC is below the paper: {}.", list(&below));
    let _ = writeln!(s, "- Cells where LQR is not below MPC: {}.", list(&lqr_not_below));
    let compared: usize = against.iter().map(Vec::len).sum();
    if compared > 0 {
        let _ = writeln!(
            s,
            "- MPC against the paper, each MPC rate with its 95% Wilson interval: the paper's rate below the \
             interval in {} of {compared} cells; inside it in {}: {}; above it in {}: {}.",
            against[0].len(),
            against[1].len(),
            list(&against[1]),
            against[2].len(),
            list(&against[2])
        );
    }
    for (phase, label) in [(Phase::Sim, "the `model` plant"), (Phase::Hifi, "the contact plant")] {
        let mut ahead = [0, 0];
        let mut level = Vec::new();
        let mut cells = 0;
        for object in &sel.objects {
            for &task in &sel.tasks {
                let Some(p) = pairs.get(&(phase, object.clone(), task)) else {
                    continue;
                };
                cells += 1;
                let v = p.p_value();
                if v < 0.05 {
                    ahead[usize::from(p.lqr_only > p.mpc_only)] += 1;
                } else {
                    level.push(format!(
                        "{object} task {task} ({} MPC only, {} LQR only, p = {v:.2})",
                        p.mpc_only, p.lqr_only
                    ));
                }
            }
        }
        if cells > 0 {
            let _ = writeln!(
                s,
                "- MPC against LQR on {label}, paired by seed (McNemar's exact test on the trials only one of \
                 them succeeded in): MPC ahead at p < 0.05 in {} of {cells} cells, LQR in {}; not told apart in: {}.",
                ahead[0],
                ahead[1],
                list(&level)
            );
        }
    }
    let mut short = Vec::new();
    for (phase, label) in [(Phase::Sim, "the `model` plant"), (Phase::Hifi, "the contact plant")] {
        let mut counts = [(0, 0), (0, 0)];
        let mut cells = Vec::new();
        let mut unfinished = Vec::new();
        for (object, task) in phase_cells(phase, &sel.objects, &sel.tasks) {
            for (k, m) in [Method::Mpc, Method::Lqr].into_iter().enumerate() {
                let a = get_agg(aggs, phase, &object, task, m);
                let (collisions, trials) = a.map_or((0, 0), |a| (a.collisions, a.trials));
                counts[k].0 += collisions;
                counts[k].1 += trials;
                if m == Method::Mpc && collisions > 0 {
                    cells.push(format!("{object} task {task}: {collisions}"));
                }
                if trials < sel.trials {
                    unfinished.push(format!(
                        "{} {object} task {task} {} ({trials} of {})",
                        phase.name(),
                        m.name(),
                        sel.trials
                    ));
                }
            }
        }
        let [(mc, mn), (lc, ln)] = counts;
        // A phase not run at all has no line; one begun lists every cell it has not finished.
        if mn + ln == 0 {
            continue;
        }
        short.extend(unfinished);
        let by_cell = if cells.is_empty() {
            String::new()
        } else {
            format!(" ({})", cells.join("; "))
        };
        let rate = |k: usize, n: usize| {
            wilson95(k, n).map_or(String::new(), |(lo, hi)| {
                format!(
                    ", {}% with 95% interval {}–{}%",
                    percent(100.0 * k as f64 / n as f64),
                    percent(100.0 * lo),
                    percent(100.0 * hi)
                )
            })
        };
        let _ = writeln!(
            s,
            "- Collisions on {label}: MPC {mc} of {mn} trials{}{by_cell}, LQR {lc} of {ln}{}.",
            rate(mc, mn),
            rate(lc, ln)
        );
    }
    if !short.is_empty() {
        let _ = writeln!(
            s,
            "- Cells with fewer trials than asked (an interrupted run): {}.",
            short.join("; ")
        );
    }
    s
}

fn success_table(s: &mut String, phase: Phase, sel: &Selection, aggs: &BTreeMap<Key, Agg>) {
    let _ = write!(s, "| object |");
    for t in &sel.tasks {
        let _ = write!(s, " task {t} MPC | LQR | paper |");
    }
    let _ = writeln!(s);
    let _ = write!(s, "|---|");
    for _ in &sel.tasks {
        let _ = write!(s, "---|---|---|");
    }
    let _ = writeln!(s);
    for object in &sel.objects {
        let _ = write!(s, "| {object} |");
        for &t in &sel.tasks {
            let cell =
                |m| get_agg(aggs, phase, object, t, m).map_or("—".to_string(), |a| format!("{:.0}%", a.rate()));
            let paper = paper_rate(object, t).map_or("—".into(), |p| format!("{p:.0}%"));
            let _ = write!(s, " {} | {} | {paper} |", cell(Method::Mpc), cell(Method::Lqr));
        }
        let _ = writeln!(s);
    }
    let _ = writeln!(s);
}

fn cell_table(s: &mut String, phase: Phase, sel: &Selection, aggs: &BTreeMap<Key, Agg>) {
    let _ = writeln!(
        s,
        "| object | task | method | trials | success | 95% interval | collisions | pos. error [m] | heading error [rad] | time [s] | re-grasps | repositionings | body > 2 cm into a leg |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    for object in &sel.objects {
        for &t in &sel.tasks {
            for m in [Method::Mpc, Method::Lqr] {
                if let Some(a) = get_agg(aggs, phase, object, t, m) {
                    let n = a.trials.max(1) as f64;
                    let _ = writeln!(
                        s,
                        "| {object} | {t} | {} | {} | {:.0}% | {} | {} | {:.3} | {:.3} | {:.1} | {:.2} | {:.2} | {} |",
                        m.name(),
                        a.trials,
                        a.rate(),
                        a.interval()
                            .map_or("—".to_string(), |(lo, hi)| format!("[{lo:.0}, {hi:.0}]%")),
                        a.collisions,
                        a.pos_err / n,
                        a.ori_err / n,
                        a.time_s / n,
                        a.regrasps / n,
                        a.repositions / n,
                        a.leg_overlaps().map_or("—".to_string(), |k| k.to_string())
                    );
                }
            }
        }
    }
    let _ = writeln!(s);
}

/// Mass, inertia and centre of mass from `datasets/<object>/truth.toml`, by parameter name.
fn truth_of(datasets: &Path, object: &str) -> BTreeMap<&'static str, f64> {
    let mut m = BTreeMap::new();
    let Ok(text) = fs::read_to_string(datasets.join(object).join("truth.toml")) else {
        return m;
    };
    let Ok(v) = text.parse::<toml::Table>() else { return m };
    let body = v.get("body");
    if let Some(x) = body.and_then(|b| b.get("mass")).and_then(toml::Value::as_float) {
        m.insert("m", x);
    }
    if let Some(x) = body.and_then(|b| b.get("inertia")).and_then(toml::Value::as_float) {
        m.insert("inertia", x);
    }
    if let Some(c) = body.and_then(|b| b.get("com")).and_then(toml::Value::as_array) {
        if let Some(x) = c.first().and_then(toml::Value::as_float) {
            m.insert("x_c", x);
        }
        if let Some(y) = c.get(1).and_then(toml::Value::as_float) {
            m.insert("y_c", y);
        }
    }
    m
}

type Plot = Result<(), Box<dyn std::error::Error>>;

fn success_figure(path: &Path, aggs: &BTreeMap<Key, Agg>, sel: &Selection) -> Plot {
    let cells: Vec<(String, u32)> = sel
        .objects
        .iter()
        .flat_map(|o| sel.tasks.iter().map(move |t| (o.clone(), *t)))
        .collect();
    let root = SVGBackend::new(path, (1000, 420)).into_drawing_area();
    root.fill(&WHITE)?;
    let mut chart = ChartBuilder::on(&root)
        .caption(
            "Success rate, model plant: MPC (blue), LQR (red), paper (grey); 95% Wilson intervals",
            ("sans-serif", 16),
        )
        .margin(10)
        .x_label_area_size(40)
        .y_label_area_size(40)
        .build_cartesian_2d(0.0..cells.len() as f64, 0.0..100.0)?;
    chart
        .configure_mesh()
        .disable_x_mesh()
        .x_labels(cells.len())
        .x_label_formatter(&|x| {
            let i = x.floor() as usize;
            cells.get(i).map_or(String::new(), |(o, t)| {
                format!("{} {t}", o.chars().take(6).collect::<String>())
            })
        })
        .y_desc("%")
        .draw()?;
    for (i, (object, task)) in cells.iter().enumerate() {
        let x = i as f64;
        let ours = |m| aggs.get(&(Phase::Sim, object.clone(), *task, m));
        let (mpc, lqr) = (ours(Method::Mpc), ours(Method::Lqr));
        let bars = [
            (mpc.map(Agg::rate), mpc.and_then(Agg::interval), BLUE.filled()),
            (lqr.map(Agg::rate), lqr.and_then(Agg::interval), RED.filled()),
            (paper_rate(object, *task), None, RGBColor(150, 150, 150).filled()),
        ];
        for (k, (v, interval, style)) in bars.into_iter().enumerate() {
            let x0 = x + 0.1 + 0.27 * k as f64;
            if let Some(v) = v {
                chart.draw_series(std::iter::once(Rectangle::new([(x0, 0.0), (x0 + 0.25, v)], style)))?;
            }
            if let Some((lo, hi)) = interval {
                let (mid, cap) = (x0 + 0.125, 0.05);
                let whisker = [
                    vec![(mid, lo), (mid, hi)],
                    vec![(mid - cap, lo), (mid + cap, lo)],
                    vec![(mid - cap, hi), (mid + cap, hi)],
                ];
                chart.draw_series(whisker.into_iter().map(|p| PathElement::new(p, BLACK)))?;
            }
        }
    }
    root.present()?;
    Ok(())
}

fn error_scatter(path: &Path, object: &str, aggs: &BTreeMap<Key, Agg>, sel: &Selection) -> Plot {
    let root = SVGBackend::new(path, (480, 380)).into_drawing_area();
    root.fill(&WHITE)?;
    let max_p = 0.5;
    let max_o = 1.0;
    let mut chart = ChartBuilder::on(&root)
        .caption(format!("{object}: final errors (MPC, model plant)"), ("sans-serif", 15))
        .margin(10)
        .x_label_area_size(35)
        .y_label_area_size(45)
        .build_cartesian_2d(0.0..max_p, 0.0..max_o)?;
    chart
        .configure_mesh()
        .x_desc("position error [m] (clipped at 0.5)")
        .y_desc("heading error [rad] (clipped at 1)")
        .draw()?;
    let dashed = BLACK.mix(0.6).stroke_width(1);
    chart.draw_series(std::iter::once(PathElement::new(
        vec![(0.1, 0.0), (0.1, 0.2), (0.0, 0.2)],
        dashed,
    )))?;
    let colors = [BLUE, RED, GREEN, MAGENTA, CYAN];
    for (i, &task) in sel.tasks.iter().enumerate() {
        let Some(a) = aggs.get(&(Phase::Sim, object.to_string(), task, Method::Mpc)) else {
            continue;
        };
        let c = colors[i % colors.len()];
        chart
            .draw_series(
                a.errors
                    .iter()
                    .map(|&(p, o)| Circle::new((p.min(max_p), o.min(max_o)), 3, c.filled())),
            )?
            .label(format!("task {task}"))
            .legend(move |(x, y)| Circle::new((x, y), 3, c.filled()));
    }
    chart
        .configure_series_labels()
        .border_style(BLACK)
        .background_style(WHITE.mix(0.8))
        .draw()?;
    root.present()?;
    Ok(())
}

/// Trial 0 of a walker task with MPC and with LQR on the model plant, re-run
/// (they are deterministic) to draw both object paths over the room.
fn trajectory_figure(
    path: &Path,
    key: Option<&str>,
    o: &Options,
    loaded: &scenarios::Loaded,
    task: u32,
    pool: &rayon::ThreadPool,
) -> Result<()> {
    // Drawn already for this configuration (seed, posterior, scenarios): a
    // figure of another seed's trials, left by an earlier run in the same
    // folder, is drawn again.
    if path.exists() && key.is_some_and(|k| figure_key(path).as_deref() == Some(k)) {
        return Ok(());
    }
    let (draws, _) = posterior(&o.out, loaded, "walker")?;
    let cell = simulate::cell(loaded, &o.scenarios, "walker", task, Some(draws))?;
    let seed = crate::reproduce::trial_seed(o.seed, Phase::Sim, "walker", task, 0);
    let runs: Vec<Result<Outcome, caster_trials::TrialError>> = pool.install(|| {
        use rayon::prelude::*;
        [Method::Mpc, Method::Lqr]
            .par_iter()
            .map(|&method| {
                caster_trials::run_trial(
                    &cell,
                    &TrialSpec {
                        method,
                        plant: caster_trials::PlantKind::Model,
                        seed,
                        time_limit: 180.0,
                        latency: 0.0,
                        region: [0.1, 0.2],
                    },
                    None,
                )
            })
            .collect()
    });
    let mpc = runs[0].as_ref().map_err(|e| anyhow!("{e:#}"))?;
    let lqr = runs[1].as_ref().map_err(|e| anyhow!("{e:#}"))?;
    draw_trajectories(path, key, &cell, task, [mpc, lqr])
}

/// The configuration a trajectory figure was drawn for, from the key file beside it.
fn figure_key(path: &Path) -> Option<String> {
    fs::read_to_string(key_path(path)).ok().map(|k| k.trim().to_string())
}

fn key_path(figure: &Path) -> std::path::PathBuf {
    figure.with_extension("svg.key")
}

/// The trajectory figure of a walker task from its trial 0 with MPC and
/// with LQR; the sim phase draws it as those trials finish, the report
/// only when it is missing.
pub(crate) fn draw_trajectories(
    path: &Path,
    key: Option<&str>,
    cell: &caster_trials::Cell,
    task: u32,
    [mpc, lqr]: [&Outcome; 2],
) -> Result<()> {
    crate::plot::compare(
        path,
        &cell.room,
        &cell.spec,
        cell.poses.object_goal,
        &[("MPC", &mpc.history, mpc.success), ("LQR", &lqr.history, lqr.success)],
        &format!("walker task {task}"),
    )
    .map_err(|e| anyhow!("drawing {}: {e}", path.display()))?;
    let file = key_path(path);
    match key {
        Some(k) => fs::write(&file, k).with_context(|| format!("cannot write {}", file.display())),
        None => Ok(()),
    }
}

/// Where the trajectory figure of a walker task goes.
pub(crate) fn trajectory_path(out: &Path, task: u32) -> std::path::PathBuf {
    out.join("figures").join(format!("trajectories_walker_task{task}.svg"))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn agg(trials: usize, successes: usize, collisions: usize) -> Agg {
        Agg {
            trials,
            successes,
            collisions,
            ..Agg::default()
        }
    }

    /// Trial k of MPC and of LQR is one pair; a trial only one method has
    /// run so far (an interrupted run) is in no pair, and the phases and
    /// cells are kept apart.
    #[test]
    fn pairs_are_counted_by_trial_index_within_each_cell() {
        let mut outcomes = BTreeMap::new();
        let mut put = |phase, task, trial, mpc, lqr| {
            outcomes.insert((phase, "rack".to_string(), task, trial), [mpc, lqr]);
        };
        put(Phase::Sim, 1, 0, Some(true), Some(false));
        put(Phase::Sim, 1, 1, Some(true), Some(true));
        put(Phase::Sim, 1, 2, Some(false), Some(true));
        put(Phase::Sim, 1, 3, Some(true), Some(false));
        put(Phase::Sim, 1, 4, Some(true), None);
        put(Phase::Sim, 2, 0, Some(false), Some(false));
        put(Phase::Hifi, 1, 0, Some(false), Some(true));
        let pairs = pair_up(&outcomes);
        let get = |phase, task| pairs[&(phase, "rack".to_string(), task)];
        assert_eq!(
            get(Phase::Sim, 1),
            Paired {
                mpc_only: 2,
                lqr_only: 1
            }
        );
        assert_eq!(get(Phase::Sim, 2), Paired::default());
        assert_eq!(
            get(Phase::Hifi, 1),
            Paired {
                mpc_only: 0,
                lqr_only: 1
            }
        );
        assert_eq!(pairs.len(), 3);
    }

    /// Two cells of one object: section 7 names the cell below the paper
    /// (the blue chair's task 3 at 34 % against 50 %), the one where LQR
    /// ties, where the paper's rates fall against MPC's intervals, the
    /// paired test (a 3–3 split is no difference, 15–1 is), the collisions
    /// by plant and method with their rates and the MPC cells they
    /// happened in, and the contact-plant cell an interrupted run left short.
    #[test]
    fn differences_count_collisions_by_plant_and_method_and_name_the_short_cells() {
        let sel = Selection {
            objects: vec!["blue_chair".into()],
            tasks: vec![1, 3],
            trials: 50,
        };
        let mut aggs = BTreeMap::new();
        let mut put = |phase, task, m, a| {
            aggs.insert((phase, "blue_chair".to_string(), task, m), a);
        };
        put(Phase::Sim, 1, Method::Mpc, agg(50, 44, 0));
        put(Phase::Sim, 1, Method::Lqr, agg(50, 44, 2));
        put(Phase::Sim, 3, Method::Mpc, agg(50, 17, 13));
        put(Phase::Sim, 3, Method::Lqr, agg(50, 3, 30));
        put(Phase::Hifi, 1, Method::Mpc, agg(12, 5, 1));
        let mut pairs = BTreeMap::new();
        let paired = |mpc_only, lqr_only| Paired { mpc_only, lqr_only };
        pairs.insert((Phase::Sim, "blue_chair".to_string(), 1), paired(3, 3));
        pairs.insert((Phase::Sim, "blue_chair".to_string(), 3), paired(15, 1));
        let text = differences(&sel, &aggs, &pairs);
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(
            lines,
            [
                "- Simulation cells where MPC is below the paper: blue_chair task 3 (34% vs 50%).",
                "- Cells where LQR is not below MPC: blue_chair task 1 (LQR 88%, MPC 88%).",
                "- MPC against the paper, each MPC rate with its 95% Wilson interval: the paper's rate below the \
                 interval in 1 of 2 cells; inside it in 0: none; above it in 1: blue_chair task 3 (MPC 34% [22, 48], \
                 paper 50%).",
                "- MPC against LQR on the `model` plant, paired by seed (McNemar's exact test on the trials only \
                 one of them succeeded in): MPC ahead at p < 0.05 in 1 of 2 cells, LQR in 0; not told apart in: \
                 blue_chair task 1 (3 MPC only, 3 LQR only, p = 1.00).",
                "- Collisions on the `model` plant: MPC 13 of 100 trials, 13% with 95% interval 7.8–21% \
                 (blue_chair task 3: 13), LQR 32 of 100, 32% with 95% interval 24–42%.",
                "- Collisions on the contact plant: MPC 1 of 12 trials, 8.3% with 95% interval 1.5–35% \
                 (blue_chair task 1: 1), LQR 0 of 0.",
                "- Cells with fewer trials than asked (an interrupted run): hifi blue_chair task 1 mpc (12 of 50); \
                 hifi blue_chair task 1 lqr (0 of 50); hifi blue_chair task 3 mpc (0 of 50); \
                 hifi blue_chair task 3 lqr (0 of 50).",
            ]
        );
    }
}
