//! `cargo xtask learn`: sample a model's posterior for an object and write summary.json, draws.csv, trace.svg and pairs.svg.

use anyhow::{Context, Result, anyhow, bail};
use caster_learner::{
    Bound, SamplerConfig, Samples, Smoother, Summary, Trajectory, at_bound, ebfmi, force_error_posterior,
    model_cli_name, parse_model, parse_trajectory, posterior, sample, summarize,
};
use caster_model::{ModelKind, ObjectSpec};
use plotters::prelude::*;
use std::fmt::Write as _;
use std::fs;
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Which likelihood the posterior is sampled under (`docs/learner.md`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, clap::ValueEnum)]
pub enum Likelihood {
    /// The force the measured motion needs against the force measured, the
    /// sensor's unseen lateral force integrated out (the default).
    #[default]
    Force,
    /// The paper's one-step prediction of the motion from the force.
    Prediction,
}

impl Likelihood {
    /// Its command-line and summary.json name.
    pub fn name(self) -> &'static str {
        match self {
            Likelihood::Force => "force",
            Likelihood::Prediction => "prediction",
        }
    }
}

/// The mass matrix warm-up adapts (`caster_learner::MassMatrix`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, clap::ValueEnum)]
pub enum Mass {
    /// Diagonal (the default).
    #[default]
    Diag,
    /// Diagonal plus a low-rank correction, for strongly correlated parameters.
    LowRank,
}

impl From<Mass> for caster_learner::MassMatrix {
    fn from(m: Mass) -> Self {
        match m {
            Mass::Diag => caster_learner::MassMatrix::Diagonal,
            Mass::LowRank => caster_learner::MassMatrix::LowRank,
        }
    }
}

/// What to learn, from where, and how.
pub struct LearnArgs {
    /// Object name (`walker`, ...).
    pub object: String,
    /// Model: point-mass, two-wheel or friction-only.
    pub model: String,
    /// Sampler settings.
    pub sampler: SamplerConfig,
    /// The likelihood.
    pub likelihood: Likelihood,
    /// Substeps per sample step (the prediction likelihood's integrator).
    pub substeps: u32,
    /// Output root; files go to `<out>/<object>/<model>/`.
    pub out: PathBuf,
    /// Folder of training CSVs.
    pub dataset: PathBuf,
    /// The object file.
    pub object_file: PathBuf,
}

/// Reads and validates an object file.
pub fn load_object(path: &Path) -> Result<ObjectSpec> {
    let text = fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    Ok(caster_scenario::parse_object(&text, &path.display().to_string())?)
}

/// Refuses a dataset folder the generator recorded for another object: its
/// parent's `truth.toml` (written by `cargo xtask datasets`) names the
/// object. Recordings of the same number of legs parse for any object, and
/// would be learned as this one's without a word. A folder with no
/// `truth.toml` (a user's own recordings) is taken as it is.
fn recorded_object(dataset: &Path, object: &str) -> Result<()> {
    let Some(truth) = dataset.parent().map(|p| p.join("truth.toml")).filter(|t| t.is_file()) else {
        return Ok(());
    };
    let text = fs::read_to_string(&truth).with_context(|| format!("cannot read {}", truth.display()))?;
    let table: toml::Table = toml::from_str(&text).with_context(|| format!("{} is not TOML", truth.display()))?;
    match table.get("object").and_then(|v| v.as_str()) {
        Some(name) if name == object => Ok(()),
        Some(name) => bail!(
            "{} holds the recordings of `{name}` ({}), not of `{object}`",
            dataset.display(),
            truth.display()
        ),
        None => bail!("{}: no `object` name", truth.display()),
    }
}

/// Parses every `*.csv` in a folder, in name order.
pub fn load_dir(dir: &Path, legs: usize) -> Result<Vec<Trajectory>> {
    let mut files: Vec<PathBuf> = fs::read_dir(dir)
        .with_context(|| format!("cannot list {}", dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|e| e == "csv"))
        .collect();
    files.sort();
    if files.is_empty() {
        return Err(anyhow!("{} holds no .csv files", dir.display()));
    }
    files
        .iter()
        .map(|f| {
            let text = crate::read_csv(f)?;
            Ok(parse_trajectory(&text, &f.display().to_string(), legs)?)
        })
        .collect()
}

#[allow(clippy::print_stdout)]
fn say(line: &str) {
    println!("{line}");
}

/// Runs one learn task.
pub fn run(args: &LearnArgs) -> Result<()> {
    let kind: ModelKind = parse_model(&args.model).ok_or_else(|| {
        anyhow!(
            "unknown model `{}`: use point-mass, two-wheel or friction-only",
            args.model
        )
    })?;
    // Refused whatever the likelihood: the force likelihood does not
    // integrate, but summary.json records the value as the run's.
    if args.substeps == 0 {
        bail!("--substeps must be at least 1");
    }
    let spec = load_object(&args.object_file)?;
    if spec.name != args.object {
        bail!(
            "{} describes `{}`, not `{}`: the posterior would be written as `{}`'s",
            args.object_file.display(),
            spec.name,
            args.object,
            args.object
        );
    }
    recorded_object(&args.dataset, &args.object)?;
    let data = load_dir(&args.dataset, spec.legs.len())?;
    // Before the sampling, which can take minutes: an output path that is
    // a file fails now, not after it.
    let dir = args.out.join(&args.object).join(model_cli_name(kind));
    crate::make_folder(&dir)?;
    let (density, how) = match args.likelihood {
        Likelihood::Force => (
            force_error_posterior(kind, &spec, &data, Smoother::DEFAULT)?,
            format!(
                "force-error likelihood, local cubic over {} samples, every {}th",
                Smoother::DEFAULT.window,
                Smoother::DEFAULT.stride
            ),
        ),
        Likelihood::Prediction => (
            posterior(kind, &spec, &data, args.substeps)?,
            format!(
                "one-step prediction likelihood, Richardson over {}× (1..={}) substeps",
                args.substeps,
                caster_learner::DEFAULT_LEVELS
            ),
        ),
    };
    say(&format!(
        "learning {} / {}: {} trajectories, {} chains × ({} warm-up + {} draws), {how}",
        args.object,
        model_cli_name(kind),
        data.len(),
        args.sampler.chains,
        args.sampler.tune,
        args.sampler.draws,
    ));
    let start = Instant::now();
    let samples = sample(density.as_ref(), &args.sampler)?;
    let wall = start.elapsed().as_secs_f64();
    for f in &samples.failed {
        say(&format!("warning: {f}"));
    }
    let summaries: Vec<Summary> = (0..samples.names.len())
        .map(|j| summarize(&samples.column(j)))
        .collect::<Result<_, _>>()?;

    let table = table(&samples, &summaries);
    say(&table);
    let draws = samples.total_draws();
    let min_ess = summaries
        .iter()
        .map(|s| s.ess_bulk.min(s.ess_tail))
        .fold(f64::INFINITY, f64::min);
    let gradients: u64 = samples.chains.iter().flat_map(|c| c.steps.iter()).sum();
    let tune_gradients: u64 = samples.chains.iter().map(|c| c.tune_steps).sum();
    say(&format!(
        "wall {wall:.1} s, {:.0} draws/s, min ESS {:.0} ({:.1} ESS/s), {} divergences, {} leapfrog steps in warm-up and {} after, E-BFMI {}",
        draws as f64 / wall,
        min_ess,
        min_ess / wall,
        samples.divergences(),
        tune_gradients,
        gradients,
        samples
            .chains
            .iter()
            .map(|c| format!("{:.2}", ebfmi(&c.energy)))
            .collect::<Vec<_>>()
            .join(" ")
    ));
    let support = density.support();
    for w in warnings(&samples, &summaries, &support) {
        say(&format!("warning: {w}"));
    }
    fs::write(
        dir.join("summary.json"),
        summary_json(args, kind, &samples, &summaries, &support, wall)?,
    )?;
    let path = dir.join("draws.csv");
    write_draws_csv(&path, &samples).with_context(|| format!("writing {}", path.display()))?;
    trace_svg(&dir.join("trace.svg"), &samples)?;
    pairs_svg(&dir.join("pairs.svg"), &samples, kind.param_names().len())?;
    say(&format!("wrote {}", dir.display()));
    Ok(())
}

fn table(samples: &Samples, s: &[Summary]) -> String {
    let mut t = format!(
        "{:<12} {:>11} {:>10} {:>11} {:>11} {:>10} {:>9} {:>9} {:>6}\n",
        "", "mean", "sd", "hdi_3%", "hdi_97%", "mcse_mean", "ess_bulk", "ess_tail", "r_hat"
    );
    for (name, s) in samples.names.iter().zip(s) {
        let _ = writeln!(
            t,
            "{name:<12} {:>11.5} {:>10.5} {:>11.5} {:>11.5} {:>10.6} {:>9.0} {:>9.0} {:>6.3}",
            s.mean, s.sd, s.hdi_3, s.hdi_97, s.mcse_mean, s.ess_bulk, s.ess_tail, s.r_hat
        );
    }
    t
}

fn warnings(samples: &Samples, s: &[Summary], support: &[(f64, f64)]) -> Vec<String> {
    let mut w = Vec::new();
    for ((name, s), &(lower, upper)) in samples.names.iter().zip(s).zip(support) {
        if let Some(b) = at_bound((s.hdi_3, s.hdi_97), (lower, upper)) {
            let value = if b == Bound::Lower { lower } else { upper };
            w.push(format!(
                "{name}: the posterior is piled against its prior's {} bound {value} (94% HDI [{:.5}, {:.5}]); the data want a value the prior forbids: widen the prior if the bound is not physical, else read it as model error",
                b.name(),
                s.hdi_3,
                s.hdi_97
            ));
        }
        if s.sd == 0.0 {
            w.push(format!(
                "{name}: every draw is the same value {}; the chains never moved, so nothing here is a posterior",
                s.mean
            ));
            continue;
        }
        if s.r_hat.is_nan() || s.r_hat > 1.01 {
            w.push(format!(
                "{name}: r_hat {:.3} > 1.01; the chains disagree: run longer (--tune, --draws) or check the priors",
                s.r_hat
            ));
        }
        if [s.ess_bulk, s.ess_tail].iter().any(|e| e.is_nan() || *e < 400.0) {
            w.push(format!(
                "{name}: ess_bulk {:.0}, ess_tail {:.0} < 400; take more draws (--draws) or chains",
                s.ess_bulk, s.ess_tail
            ));
        }
    }
    let div = samples.divergences();
    if div > 0 {
        w.push(format!(
            "{div} divergent transitions after warm-up; the posterior has regions the step size cannot follow: raise --target-accept (0.8, 0.9) or --tune, check the priors (a noise scale near zero makes a funnel)"
        ));
    }
    for (c, chain) in samples.chains.iter().enumerate() {
        let e = ebfmi(&chain.energy);
        if e < 0.3 {
            w.push(format!("chain {c}: E-BFMI {e:.2} < 0.3; the energy is explored poorly"));
        }
    }
    w
}

fn summary_json(
    args: &LearnArgs,
    kind: ModelKind,
    samples: &Samples,
    s: &[Summary],
    support: &[(f64, f64)],
    wall: f64,
) -> Result<String> {
    let mut params = serde_json::Map::new();
    for ((name, s), &(lower, upper)) in samples.names.iter().zip(s).zip(support) {
        // JSON has no infinity: an open end is null.
        let end = |v: f64| v.is_finite().then_some(v);
        params.insert(
            name.clone(),
            serde_json::json!({
                "mean": s.mean, "sd": s.sd, "hdi_3": s.hdi_3, "hdi_97": s.hdi_97, "mcse_mean": s.mcse_mean,
                "ess_bulk": s.ess_bulk, "ess_tail": s.ess_tail, "r_hat": s.r_hat,
                "lower": end(lower), "upper": end(upper),
                "at_bound": at_bound((s.hdi_3, s.hdi_97), (lower, upper)).map(Bound::name),
            }),
        );
    }
    let v = serde_json::json!({
        "object": args.object,
        "model": model_cli_name(kind),
        "chains": samples.chains.len(),
        "draws": args.sampler.draws,
        "tune": args.sampler.tune,
        "seed": args.sampler.seed,
        "likelihood": args.likelihood.name(),
        "substeps": args.substeps,
        "richardson_levels": caster_learner::DEFAULT_LEVELS,
        "target_accept": args.sampler.target_accept,
        "mass_matrix": match args.sampler.mass_matrix {
            caster_learner::MassMatrix::Diagonal => "diag",
            caster_learner::MassMatrix::LowRank => "low-rank",
        },
        "leapfrog_steps_tune": samples.chains.iter().map(|c| c.tune_steps).sum::<u64>(),
        "leapfrog_steps_draws": samples.chains.iter().flat_map(|c| c.steps.iter()).sum::<u64>(),
        "wall_s": wall,
        "divergences": samples.divergences(),
        "ebfmi": samples.chains.iter().map(|c| ebfmi(&c.energy)).collect::<Vec<_>>(),
        "max_tree_depth": samples.chains.iter().flat_map(|c| c.depth.iter()).max(),
        "mean_tree_depth": samples.chains.iter().flat_map(|c| c.depth.iter()).sum::<u64>() as f64 / samples.total_draws() as f64,
        "params": params,
    });
    Ok(serde_json::to_string_pretty(&v)? + "\n")
}

/// Streamed to the file: built as one string, the text (some 20 characters
/// a value) took more than twice the draws' own memory, beside them.
fn write_draws_csv(path: &Path, samples: &Samples) -> std::io::Result<()> {
    let mut w = std::io::BufWriter::new(fs::File::create(path)?);
    writeln!(w, "chain,draw,{}", samples.names.join(","))?;
    for (c, chain) in samples.chains.iter().enumerate() {
        for (i, d) in chain.draws.iter().enumerate() {
            write!(w, "{c},{i}")?;
            for v in d {
                write!(w, ",{v}")?;
            }
            writeln!(w)?;
        }
    }
    w.flush()
}

fn range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = values.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| (a.min(v), b.max(v)));
    let pad = ((hi - lo) * 0.05).max(1e-12);
    (lo - pad, hi + pad)
}

fn trace_svg(path: &Path, samples: &Samples) -> Result<()> {
    let n = samples.names.len();
    let root = SVGBackend::new(path, (1000, 160 * n as u32)).into_drawing_area();
    root.fill(&WHITE)?;
    let rows = root.split_evenly((n, 2));
    for j in 0..n {
        let col = samples.column(j);
        let (lo, hi) = range(col.iter().flatten().copied());
        let len = col[0].len();
        let mut trace = ChartBuilder::on(&rows[2 * j])
            .caption(&samples.names[j], ("sans-serif", 14))
            .margin(5)
            .x_label_area_size(20)
            .y_label_area_size(60)
            .build_cartesian_2d(0..len, lo..hi)?;
        trace.configure_mesh().disable_mesh().draw()?;
        for (c, chain) in col.iter().enumerate() {
            let color = Palette99::pick(c).stroke_width(1);
            // At most 1000 vertices per chain: 5000-draw chains otherwise make
            // the SVG the slowest part of a run, and a screen cannot show more.
            let stride = (chain.len() / 1000).max(1);
            trace.draw_series(LineSeries::new(
                chain.iter().enumerate().step_by(stride).map(|(i, v)| (i, *v)),
                color,
            ))?;
        }
        // Marginal density per chain, as a 40-bin histogram outline.
        let bins = 40;
        let width = (hi - lo) / bins as f64;
        let dens: Vec<Vec<f64>> = col
            .iter()
            .map(|chain| {
                let mut h = vec![0.0; bins];
                for v in chain {
                    let b = (((v - lo) / width) as usize).min(bins - 1);
                    h[b] += 1.0 / (chain.len() as f64 * width);
                }
                h
            })
            .collect();
        let top = dens.iter().flatten().fold(0.0f64, |a, &b| a.max(b)) * 1.05;
        let mut density = ChartBuilder::on(&rows[2 * j + 1])
            .margin(5)
            .x_label_area_size(20)
            .y_label_area_size(40)
            .build_cartesian_2d(lo..hi, 0.0..top.max(1e-12))?;
        density.configure_mesh().disable_mesh().draw()?;
        for (c, h) in dens.iter().enumerate() {
            let color = Palette99::pick(c).stroke_width(1);
            density.draw_series(LineSeries::new(
                h.iter().enumerate().map(|(b, d)| (lo + (b as f64 + 0.5) * width, *d)),
                color,
            ))?;
        }
    }
    root.present()?;
    Ok(())
}

fn pairs_svg(path: &Path, samples: &Samples, main: usize) -> Result<()> {
    let k = main.min(samples.names.len());
    let root = SVGBackend::new(path, (150 * k as u32, 150 * k as u32)).into_drawing_area();
    root.fill(&WHITE)?;
    let cells = root.split_evenly((k, k));
    let cols: Vec<Vec<f64>> = (0..k).map(|j| samples.column(j).concat()).collect();
    // At most 1000 points per panel, evenly thinned.
    let stride = (cols[0].len() / 1000).max(1);
    for r in 0..k {
        for c in 0..k {
            let cell = &cells[r * k + c];
            let (xl, xh) = range(cols[c].iter().copied());
            let (yl, yh) = range(cols[r].iter().copied());
            let mut b = ChartBuilder::on(cell);
            b.margin(3);
            if r == k - 1 {
                b.x_label_area_size(18).caption(&samples.names[c], ("sans-serif", 11));
            }
            let mut chart = b.build_cartesian_2d(xl..xh, yl..yh)?;
            if r == c {
                chart.draw_series(std::iter::once(Text::new(
                    samples.names[r].clone(),
                    (xl + 0.1 * (xh - xl), yl + 0.5 * (yh - yl)),
                    ("sans-serif", 14),
                )))?;
                continue;
            }
            chart.draw_series(
                (0..cols[0].len())
                    .step_by(stride)
                    .map(|i| Circle::new((cols[c][i], cols[r][i]), 1, BLUE.mix(0.3).filled())),
            )?;
        }
    }
    root.present()?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn another_objects_recordings_are_refused_by_their_truth_file() {
        let root = crate::workspace_root();
        let err = format!(
            "{:#}",
            recorded_object(&root.join("datasets/rack/train"), "walker").expect_err("refused")
        );
        assert!(
            err.contains("recordings of `rack`") && err.contains("truth.toml"),
            "{err}"
        );
        recorded_object(&root.join("datasets/walker/train"), "walker").expect("its own");
        // A user's folder without a truth file.
        recorded_object(&std::env::temp_dir().join("no-such-folder/train"), "walker").expect("taken");
    }

    #[test]
    fn zero_substeps_are_refused_whatever_the_likelihood() {
        let root = crate::workspace_root();
        for likelihood in [Likelihood::Force, Likelihood::Prediction] {
            let args = LearnArgs {
                object: "walker".into(),
                model: "point-mass".into(),
                sampler: SamplerConfig::default(),
                likelihood,
                substeps: 0,
                out: std::env::temp_dir().join(format!("caster-learn-test-{}", std::process::id())),
                dataset: root.join("datasets/walker/train"),
                object_file: root.join("scenarios/objects/walker.toml"),
            };
            let err = run(&args).expect_err("refused").to_string();
            assert!(err.contains("--substeps must be at least 1"), "{err}");
            assert!(!args.out.exists(), "nothing was written");
        }
    }
}
