//! Dataset CSVs (`t,leg,fx,fy,x,y,theta,robot_x,robot_y,robot_theta`) parsed from text, and the model states built from them.

use crate::error::LearnError;
use caster_model::wrap_angle;

/// The columns a dataset file has, in any order (`docs/datasets.md`).
pub const COLUMNS: [&str; 10] = [
    "t",
    "leg",
    "fx",
    "fy",
    "x",
    "y",
    "theta",
    "robot_x",
    "robot_y",
    "robot_theta",
];

/// One recorded trajectory: time, grasped leg, world-frame force on it, and the object pose.
#[derive(Clone, Debug, PartialEq)]
pub struct Trajectory {
    /// The file name it was parsed from, for messages.
    pub origin: String,
    /// Sample times [s], strictly increasing.
    pub t: Vec<f64>,
    /// Index of the grasped leg in the object file, per sample.
    pub leg: Vec<usize>,
    /// World-frame force on the leg [N], per sample.
    pub force: Vec<[f64; 2]>,
    /// Object pose (x, y, θ) [m, m, rad], per sample; θ unwrapped (continuous).
    pub pose: Vec<[f64; 3]>,
    /// Robot heading [rad], per sample: the gripper axis, which is the one
    /// direction a one-axis force sensor measures along.
    pub robot_heading: Vec<f64>,
}

/// The largest magnitude each column of [`COLUMNS`] may take, with its unit.
/// Finite but absurd values (a coordinate of 1e6 m, a force of 1e300 N) are
/// a unit slip or a damaged file; within these the sums the learner forms
/// stay well inside `f64`. Positions are the scenario files' own bound
/// (`caster_model::polygon::MAX_COORDINATE`); times allow Unix timestamps.
pub const COLUMN_LIMITS: [(f64, &str); 10] = [
    (1e10, "s"),
    (f64::INFINITY, ""),
    (1e4, "N"),
    (1e4, "N"),
    (caster_model::polygon::MAX_COORDINATE, "m"),
    (caster_model::polygon::MAX_COORDINATE, "m"),
    (1e4, "rad"),
    (caster_model::polygon::MAX_COORDINATE, "m"),
    (caster_model::polygon::MAX_COORDINATE, "m"),
    (1e4, "rad"),
];

fn data_err(origin: &str, line: usize, reason: impl Into<String>) -> LearnError {
    LearnError::Data {
        origin: origin.to_string(),
        line,
        reason: reason.into(),
    }
}

/// The longest time between two samples of a trajectory [s]. The datasets sample at
/// 10 Hz; velocities and accelerations are fitted over a few neighbouring samples, which
/// across a longer gap are not one motion.
pub const MAX_SAMPLE_GAP: f64 = 1.0;

/// Parses one dataset CSV. `origin` names it in errors; `legs` is how many
/// legs the object has (a `leg` value must index one of them).
///
/// Rejects, naming the line: a missing, unknown or repeated column, a row
/// with the wrong number of fields, a field that is not a finite number or
/// lies beyond its [`COLUMN_LIMITS`], a
/// `leg` that is not an index below `legs`, and a time that does not
/// increase or that jumps by more than [`MAX_SAMPLE_GAP`]. A file with fewer than 3 samples is rejected as too short.
/// Headings are unwrapped: each is moved by a multiple of 2π to be within π
/// of its predecessor, so a file whose headings were wrapped gives the same
/// continuous series as one whose headings were not.
pub fn parse_trajectory(text: &str, origin: &str, legs: usize) -> Result<Trajectory, LearnError> {
    // Spreadsheets on Windows save UTF-8 with a byte-order mark, which would
    // otherwise be part of the first column's name.
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let mut lines = text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty());
    let Some((header_idx, header)) = lines.next() else {
        return Err(data_err(origin, 1, "empty file: expected the header line"));
    };
    let header_line = header_idx + 1;
    let names: Vec<&str> = header.split(',').map(str::trim).collect();
    let mut index = [usize::MAX; COLUMNS.len()];
    for (pos, name) in names.iter().enumerate() {
        let Some(k) = COLUMNS.iter().position(|c| c == name) else {
            return Err(data_err(
                origin,
                header_line,
                format!("unknown column `{name}`; the columns are {}", COLUMNS.join(",")),
            ));
        };
        if index[k] != usize::MAX {
            return Err(data_err(origin, header_line, format!("column `{name}` appears twice")));
        }
        index[k] = pos;
    }
    if let Some(k) = index.iter().position(|&i| i == usize::MAX) {
        return Err(data_err(
            origin,
            header_line,
            format!("missing column `{}`; the columns are {}", COLUMNS[k], COLUMNS.join(",")),
        ));
    }

    let mut traj = Trajectory {
        origin: origin.to_string(),
        t: Vec::new(),
        leg: Vec::new(),
        force: Vec::new(),
        pose: Vec::new(),
        robot_heading: Vec::new(),
    };
    for (idx, line) in lines {
        let line_no = idx + 1;
        let fields: Vec<&str> = line.split(',').map(str::trim).collect();
        if fields.len() != names.len() {
            return Err(data_err(
                origin,
                line_no,
                format!("{} fields, but the header has {}", fields.len(), names.len()),
            ));
        }
        let mut v = [0.0; COLUMNS.len()];
        for (k, slot) in v.iter_mut().enumerate() {
            let raw = fields[index[k]];
            let value: f64 = raw
                .parse()
                .map_err(|_| data_err(origin, line_no, format!("`{}` = `{raw}` is not a number", COLUMNS[k])))?;
            if !value.is_finite() {
                return Err(data_err(
                    origin,
                    line_no,
                    format!("`{}` = {raw} is not finite", COLUMNS[k]),
                ));
            }
            let (limit, unit) = COLUMN_LIMITS[k];
            if value.abs() > limit {
                // Epoch times in milliseconds (1.7e12) land here before the
                // gap check, whose hint they used to get.
                let hint = if COLUMNS[k] == "t" {
                    " (Unix times in milliseconds? t is in seconds)"
                } else {
                    ""
                };
                return Err(data_err(
                    origin,
                    line_no,
                    format!(
                        "`{}` = {raw} is beyond ±{limit:e} {unit}, more than a recording of a room holds{hint}",
                        COLUMNS[k]
                    ),
                ));
            }
            *slot = value;
        }
        let [t, leg, fx, fy, x, y, theta, _, _, robot_theta] = v;
        if leg < 0.0 || leg.fract() != 0.0 || leg >= legs as f64 {
            return Err(data_err(
                origin,
                line_no,
                format!(
                    "leg {leg} is not a leg of this object, which has legs 0 to {}",
                    legs.saturating_sub(1)
                ),
            ));
        }
        if let Some(&prev) = traj.t.last()
            && t <= prev
        {
            return Err(data_err(
                origin,
                line_no,
                format!("time {t} s does not increase (previous sample at {prev} s)"),
            ));
        }
        if let Some(&prev) = traj.t.last()
            && t - prev > MAX_SAMPLE_GAP
        {
            return Err(data_err(
                origin,
                line_no,
                format!(
                    "time jumps from {prev} s to {t} s; samples more than {MAX_SAMPLE_GAP} s apart \
                     are not one motion (times in milliseconds, or two logs joined?)"
                ),
            ));
        }
        let theta = match traj.pose.last() {
            Some(p) => p[2] + wrap_angle(theta - p[2]),
            None => theta,
        };
        traj.t.push(t);
        traj.leg.push(leg as usize);
        traj.force.push([fx, fy]);
        traj.pose.push([x, y, theta]);
        traj.robot_heading.push(robot_theta);
    }
    if traj.t.len() < 3 {
        return Err(LearnError::TooShort {
            origin: origin.to_string(),
            samples: traj.t.len(),
            needs: 3,
            purpose: "a trajectory",
        });
    }
    Ok(traj)
}

impl Trajectory {
    /// Refuses a sample whose leg is not one of the object's `legs`, at the
    /// first such sample (line i + 2): a trajectory parsed or built for
    /// another object than the one it is learned with.
    pub fn check_legs(&self, legs: usize) -> Result<(), LearnError> {
        match self.leg.iter().position(|&l| l >= legs) {
            Some(i) => Err(data_err(
                &self.origin,
                i + 2,
                format!(
                    "leg {} is not a leg of this object, which has legs 0 to {}",
                    self.leg[i],
                    legs.saturating_sub(1)
                ),
            )),
            None => Ok(()),
        }
    }

    /// Checks what [`parse_trajectory`] guarantees, for a trajectory built in
    /// code: one leg, force, pose and heading per time, every value finite,
    /// and times strictly increasing at most [`MAX_SAMPLE_GAP`] apart. An
    /// error names sample i as line i + 2, where it would stand in a file.
    pub fn check(&self) -> Result<(), LearnError> {
        let n = self.t.len();
        for (what, len) in [
            ("leg", self.leg.len()),
            ("force", self.force.len()),
            ("pose", self.pose.len()),
            ("robot_heading", self.robot_heading.len()),
        ] {
            if len != n {
                return Err(data_err(
                    &self.origin,
                    1,
                    format!("`{what}` has {len} samples and `t` has {n}; each sample needs all of them"),
                ));
            }
        }
        for i in 0..n {
            let values = [self.t[i], self.force[i][0], self.force[i][1], self.robot_heading[i]];
            if !values.iter().chain(&self.pose[i]).all(|v| v.is_finite()) {
                return Err(data_err(
                    &self.origin,
                    i + 2,
                    format!("sample {i} has a value that is not finite"),
                ));
            }
            if i > 0 {
                let gap = self.t[i] - self.t[i - 1];
                if !(gap > 0.0 && gap <= MAX_SAMPLE_GAP) {
                    return Err(data_err(
                        &self.origin,
                        i + 2,
                        format!(
                            "time goes from {} s to {} s; it must increase, by at most {MAX_SAMPLE_GAP} s",
                            self.t[i - 1],
                            self.t[i]
                        ),
                    ));
                }
            }
        }
        Ok(())
    }

    /// Number of samples.
    pub fn len(&self) -> usize {
        self.t.len()
    }

    /// Whether it has no samples (never true for a parsed trajectory).
    pub fn is_empty(&self) -> bool {
        self.t.is_empty()
    }

    /// The velocity (ẋ, ẏ, θ̇) at sample `i` by the central difference of its
    /// neighbours for `1 ≤ i ≤ len − 2`, and the one-sided difference at
    /// either end (the learner uses only the central ones).
    pub fn velocity(&self, i: usize) -> [f64; 3] {
        // At the ends, where no central difference exists, the one-sided
        // one; a trajectory of one sample has no velocity to measure.
        let last = self.len().saturating_sub(1);
        let (lo, hi) = (i.saturating_sub(1), (i + 1).min(last));
        if lo >= hi {
            return [0.0; 3];
        }
        let dt = self.t[hi] - self.t[lo];
        let (a, b) = (self.pose[lo], self.pose[hi]);
        [(b[0] - a[0]) / dt, (b[1] - a[1]) / dt, (b[2] - a[2]) / dt]
    }

    /// The measured state of dimension `NX` at sample `i`: the pose for
    /// `NX = 3`, pose and central-difference velocity for `NX = 6`
    /// (then `1 ≤ i ≤ len − 2`).
    pub fn state<const NX: usize>(&self, i: usize) -> nalgebra::SVector<f64, NX> {
        let p = self.pose[i];
        let v = if NX > 3 { self.velocity(i) } else { [0.0; 3] };
        nalgebra::SVector::<f64, NX>::from_fn(|k, _| if k < 3 { p[k] } else { v[k - 3] })
    }

    /// The samples that have a state of dimension `NX`: all of them for the
    /// pose-only state, all but the two ends when velocity is part of it.
    pub fn state_range<const NX: usize>(&self) -> std::ops::Range<usize> {
        if NX > 3 {
            1..self.len().saturating_sub(1).max(1)
        } else {
            0..self.len()
        }
    }
}

/// Refuses a state dimension the models do not have: the pose alone (3) or
/// the pose and its velocity (6). Another `NX` would index past the pose's
/// three components, or learn from states that mean nothing to any model.
pub(crate) fn state_dimension<const NX: usize>() -> Result<(), LearnError> {
    if NX == 3 || NX == 6 {
        Ok(())
    } else {
        Err(LearnError::Settings(format!(
            "a state of dimension {NX}: the models' states are the pose (3) or the pose and its velocity (6)"
        )))
    }
}
