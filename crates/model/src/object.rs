//! Object descriptions: footprint, legs with their ground contacts, and the learner's priors.
//!
//! Frame convention: the object frame has its origin at the footprint centre,
//! +y is the object's "forward" (the direction its fixed wheels roll), +x its
//! right, z up. An object pose `(x, y, θ)` gives the world position of that
//! origin and the world angle θ of the object's x axis.
//!
//! The [`Contact`]s are the simulator's ground truth and deliberately richer
//! than the three learnable models (casters with trail, glides with Coulomb
//! friction); the [`Priors`] are what the learner starts from.

use std::collections::BTreeMap;
use std::fmt::Display;

use serde::Deserialize;

use crate::dynamics::ModelKind;
use crate::params::{Domain, FrictionOnlyParams, MAX_ANGLE, ParamSet, PointMassWheelParams, TwoWheelParams};
use crate::polygon::{MAX_COORDINATE, inside_convex_ccw};

/// Why an object description is rejected: the offending field's path and the reason.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("field `{field}`: {reason}")]
pub struct SpecError {
    /// Path of the field, e.g. `legs[2].diameter` or `priors.two_wheel.b.sd`.
    pub field: String,
    /// What is wrong with it, with the value and the expected range.
    pub reason: String,
}

impl SpecError {
    fn new(field: impl Display, reason: impl Display) -> Self {
        Self {
            field: field.to_string(),
            reason: reason.to_string(),
        }
    }
}

/// A legged object as described in `scenarios/objects/*.toml`.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObjectSpec {
    /// Short identifier, e.g. `walker`; tasks' overrides refer to it.
    pub name: String,
    /// Mass [kg].
    pub mass: f64,
    /// Rotational inertia about the centre of mass [kg m²].
    pub inertia: f64,
    /// Centre of mass in the object frame [m].
    #[serde(deserialize_with = "crate::exact::array")]
    pub com: [f64; 2],
    /// Convex footprint polygon in the object frame, counter-clockwise [m].
    #[serde(deserialize_with = "crate::exact::arrays")]
    pub footprint: Vec<[f64; 2]>,
    /// Largest force across the gripper axis for this object [N]. When present
    /// it replaces the robot's `lateral_force_max`: a walker's frame lets the
    /// gripper take force in any direction, a chair leg does not.
    #[serde(default)]
    pub lateral_force_max: Option<f64>,
    /// The legs, each with its ground contact.
    pub legs: Vec<Leg>,
    /// Truncated-normal priors of every parameter of the three models.
    pub priors: Priors,
}

/// One leg: where it is, whether the gripper can hold it, and how it touches the floor.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Leg {
    /// Identifier, unique within the object, e.g. `front_left`.
    pub name: String,
    /// Leg axis position in the object frame [m].
    #[serde(deserialize_with = "crate::exact::array")]
    pub position: [f64; 2],
    /// Leg tube diameter where the gripper closes [m].
    pub diameter: f64,
    /// Whether the gripper can close on this leg (support bars or shape may prevent it).
    pub graspable: bool,
    /// The leg's contact with the floor.
    pub contact: Contact,
}

impl Leg {
    /// Smallest leg diameter the gripper can hold [m] (the paper's 30 mm).
    pub const DIAMETER_MIN: f64 = 0.030;
    /// Largest leg diameter the gripper can hold [m] (the paper's 50 mm).
    pub const DIAMETER_MAX: f64 = 0.050;
}

/// How a leg touches the floor: the simulator's ground truth.
#[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Contact {
    /// A fixed wheel with viscous friction along and across its rolling direction.
    Wheel {
        /// Wheel frame angle in the object frame [rad]; at 0 the wheel rolls
        /// along the object's +y axis and its axle lies along x.
        angle: f64,
        /// Viscous coefficient along the rolling direction [N s/m].
        rolling: f64,
        /// Viscous coefficient across the rolling direction (skidding) [N s/m].
        lateral: f64,
    },
    /// A swivel caster: a wheel trailing `trail` behind a vertical swivel axis at the leg.
    Caster {
        /// Horizontal distance from the swivel axis to the wheel contact [m].
        trail: f64,
        /// Viscous coefficient along the wheel's rolling direction [N s/m].
        rolling: f64,
        /// Viscous coefficient across the wheel [N s/m].
        lateral: f64,
        /// Viscous damping of the swivel joint [N m s/rad].
        swivel_damping: f64,
    },
    /// A glide (a foot that slides): Coulomb plus viscous friction, isotropic.
    Glide {
        /// Coulomb coefficient (friction force over normal load) [-].
        mu: f64,
        /// Viscous coefficient [N s/m].
        viscous: f64,
        /// Speed below which the Coulomb force is smoothed towards zero [m/s].
        v_reg: f64,
    },
}

impl Contact {
    /// Longest caster trail accepted [m]. A furniture caster's is a few
    /// centimetres (the shipped ones 4–5 cm); a wheel trailing further than
    /// this swings outside any leg, and its lever makes the plant stiff.
    pub const MAX_TRAIL: f64 = 0.5;
}

/// A truncated normal prior N_t(mean, sd, lower, upper) of one parameter.
#[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Prior {
    /// Mean of the untruncated normal.
    pub mean: f64,
    /// Standard deviation of the untruncated normal.
    pub sd: f64,
    /// Lower bound of the support.
    pub lower: f64,
    /// Upper bound of the support.
    pub upper: f64,
}

/// Priors of the three models, each keyed by the parameter names of [`ParamSet::NAMES`].
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Priors {
    /// Priors of Φ1, keyed by [`PointMassWheelParams`]' names.
    pub point_mass_wheel: BTreeMap<String, Prior>,
    /// Priors of Φ2, keyed by [`TwoWheelParams`]' names.
    pub two_wheel: BTreeMap<String, Prior>,
    /// Priors of Φ3, keyed by [`FrictionOnlyParams`]' names.
    pub friction_only: BTreeMap<String, Prior>,
}

impl Priors {
    /// The Φ1 priors, validated, in the order of `PointMassWheelParams::NAMES`.
    pub fn point_mass_wheel(&self) -> Result<[Prior; 7], SpecError> {
        ordered(
            "point_mass_wheel",
            &self.point_mass_wheel,
            <PointMassWheelParams as ParamSet<f64, 7>>::NAMES,
            PointMassWheelParams::DOMAINS,
        )
    }

    /// The Φ2 priors, validated, in the order of `TwoWheelParams::NAMES`.
    pub fn two_wheel(&self) -> Result<[Prior; 11], SpecError> {
        ordered(
            "two_wheel",
            &self.two_wheel,
            <TwoWheelParams as ParamSet<f64, 11>>::NAMES,
            TwoWheelParams::DOMAINS,
        )
    }

    /// The Φ3 priors, validated, in the order of `FrictionOnlyParams::NAMES`.
    pub fn friction_only(&self) -> Result<[Prior; 6], SpecError> {
        ordered(
            "friction_only",
            &self.friction_only,
            <FrictionOnlyParams as ParamSet<f64, 6>>::NAMES,
            FrictionOnlyParams::DOMAINS,
        )
    }

    /// The priors of model `kind`, validated, in the order of its parameter
    /// names: for code that handles the three families alike.
    pub fn of(&self, kind: ModelKind) -> Result<Vec<Prior>, SpecError> {
        Ok(match kind {
            ModelKind::PointMassWheel => self.point_mass_wheel()?.to_vec(),
            ModelKind::TwoWheel => self.two_wheel()?.to_vec(),
            ModelKind::FrictionOnly => self.friction_only()?.to_vec(),
        })
    }
}

/// Checks that `map` holds exactly `names`, each a valid prior inside its
/// domain, and returns them in the order of `names`.
fn ordered<const N: usize>(
    model: &str,
    map: &BTreeMap<String, Prior>,
    names: [&'static str; N],
    domains: [Domain; N],
) -> Result<[Prior; N], SpecError> {
    if let Some(unknown) = map.keys().find(|k| !names.contains(&k.as_str())) {
        return Err(SpecError::new(
            format_args!("priors.{model}.{unknown}"),
            format_args!(
                "`{unknown}` is not a parameter of the {model} model, whose parameters are {}",
                names.join(", ")
            ),
        ));
    }
    let mut out = [Prior {
        mean: 0.0,
        sd: 0.0,
        lower: 0.0,
        upper: 0.0,
    }; N];
    for ((slot, name), domain) in out.iter_mut().zip(names).zip(domains) {
        let field = format!("priors.{model}.{name}");
        let prior = map.get(name).ok_or_else(|| {
            SpecError::new(
                &field,
                format_args!("the {model} model needs a prior for its parameter `{name}`"),
            )
        })?;
        check_prior(&field, prior, domain)?;
        *slot = *prior;
    }
    Ok(out)
}

impl Prior {
    /// Whether `v` lies in the support [lower, upper] (NaN does not): a
    /// posterior draw or mean outside it did not come from this prior.
    pub fn supports(&self, v: f64) -> bool {
        (self.lower..=self.upper).contains(&v)
    }

    /// Checks this prior for a parameter of the given domain: finite values, a
    /// positive sd, lower < upper with the mean between, and bounds inside the
    /// domain; `field` names it in the error. An object file's priors are
    /// checked so by [`ObjectSpec::validate`]; this is for priors built in code.
    pub fn check(&self, field: &str, domain: Domain) -> Result<(), SpecError> {
        check_prior(field, self, domain)
    }
}

/// Why a name (of an object, leg, room, obstacle or task) is unusable, if it
/// is: empty, with spaces at either end (`"a"` and `"a "` would be two names
/// that print alike), or with a control character (a newline, or a
/// right-to-left mark that reorders what the messages print).
pub fn name_problem(name: &str) -> Option<&'static str> {
    if name.trim().is_empty() {
        Some("must not be empty")
    } else if name.trim() != name {
        Some("must not begin or end with spaces")
    } else if name
        .chars()
        .any(|c| c.is_control() || ('\u{200e}'..='\u{202e}').contains(&c) || ('\u{2066}'..='\u{2069}').contains(&c))
    {
        Some("must not hold control or text-direction characters")
    } else {
        None
    }
}

fn check_prior(field: &str, p: &Prior, domain: Domain) -> Result<(), SpecError> {
    for (key, value) in [("mean", p.mean), ("sd", p.sd), ("lower", p.lower), ("upper", p.upper)] {
        if !value.is_finite() {
            return Err(SpecError::new(
                format_args!("{field}.{key}"),
                format_args!("{value} is not finite"),
            ));
        }
    }
    if p.sd <= 0.0 {
        return Err(SpecError::new(
            format_args!("{field}.sd"),
            format_args!("{} must be positive", p.sd),
        ));
    }
    if p.lower >= p.upper {
        return Err(SpecError::new(
            format_args!("{field}.lower"),
            format_args!("lower bound {} is not below upper bound {}", p.lower, p.upper),
        ));
    }
    // A support a few ulps wide, or an sd a millionth of it, is a fixed
    // value the sampler cannot move in: its transforms and the normal's
    // density underflow, and the chains fail later with a non-finite
    // density that names no field.
    let width = p.upper - p.lower;
    if width < 1e-9 * p.lower.abs().max(p.upper.abs()).max(1.0) {
        return Err(SpecError::new(
            format_args!("{field}.upper"),
            format_args!(
                "bounds {}..={} are too close to sample between; fix the parameter's value instead of learning it",
                p.lower, p.upper
            ),
        ));
    }
    if p.sd < 1e-6 * width {
        return Err(SpecError::new(
            format_args!("{field}.sd"),
            format_args!(
                "{} is less than a millionth of the bounds' width {width}; the prior would fix the value",
                p.sd
            ),
        ));
    }
    if p.mean < p.lower || p.mean > p.upper {
        return Err(SpecError::new(
            format_args!("{field}.mean"),
            format_args!("{} is outside the prior's bounds {}..={}", p.mean, p.lower, p.upper),
        ));
    }
    // The learner samples inside [lower, upper]; bounds reaching outside the
    // parameter's physical domain would let it propose an invalid model.
    let (low_ok, high_ok, need) = match domain {
        Domain::Positive => (p.lower > 0.0, true, "positive"),
        Domain::NonNegative => (p.lower >= 0.0, true, "non-negative"),
        Domain::Real => (
            p.lower >= -MAX_COORDINATE,
            p.upper <= MAX_COORDINATE,
            "positions within ±1e4 m (MAX_COORDINATE)",
        ),
        Domain::Angle => (
            p.lower >= -MAX_ANGLE,
            p.upper <= MAX_ANGLE,
            "angles within ±2π rad (degrees?)",
        ),
    };
    for (ok, key, value) in [(low_ok, "lower", p.lower), (high_ok, "upper", p.upper)] {
        if !ok {
            return Err(SpecError::new(
                format_args!("{field}.{key}"),
                format_args!("{value} lets the prior reach values that are not {need}"),
            ));
        }
    }
    Ok(())
}

impl ObjectSpec {
    /// Checks every field: [`Self::validate_geometry`], and complete,
    /// consistent priors for all three model families.
    pub fn validate(&self) -> Result<(), SpecError> {
        self.validate_geometry()?;
        self.priors.point_mass_wheel()?;
        self.priors.two_wheel()?;
        self.priors.friction_only()?;
        Ok(())
    }

    /// Checks everything but the priors: positive mass and inertia, a convex
    /// counter-clockwise footprint containing the centre of mass and every
    /// leg, leg diameters the gripper can hold, non-negative contact
    /// coefficients, at least one graspable leg and unique leg names. For an
    /// object learned with one model family only, whose file (or code) gives
    /// that family's priors alone.
    pub fn validate_geometry(&self) -> Result<(), SpecError> {
        if let Some(problem) = name_problem(&self.name) {
            return Err(SpecError::new("name", problem));
        }
        positive("mass", self.mass, "kg")?;
        positive("inertia", self.inertia, "kg m²")?;
        check_footprint(&self.footprint)?;
        finite_point("com", self.com)?;
        if !inside_convex_ccw(&self.footprint, self.com) {
            return Err(SpecError::new(
                "com",
                format_args!("({}, {}) m is outside the footprint", self.com[0], self.com[1]),
            ));
        }
        if let Some(f) = self.lateral_force_max {
            positive("lateral_force_max", f, "N")?;
        }
        if self.legs.len() < 3 {
            return Err(SpecError::new(
                "legs",
                format_args!(
                    "{} legs cannot stand on their own; an object needs at least 3",
                    self.legs.len()
                ),
            ));
        }
        for (i, leg) in self.legs.iter().enumerate() {
            self.check_leg(i, leg)?;
        }
        // Standing needs a support polygon with area: some three legs not on one line.
        let p: Vec<[f64; 2]> = self.legs.iter().map(|l| l.position).collect();
        let size = p.iter().flatten().fold(0.0_f64, |m, v| m.max(v.abs())).max(1e-3);
        let spans = p.iter().enumerate().any(|(i, a)| {
            p[i + 1..].iter().enumerate().any(|(j, b)| {
                p[i + j + 2..].iter().any(|c| {
                    let cross = (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]);
                    cross.abs() > 1e-6 * size * size
                })
            })
        });
        if !spans {
            return Err(SpecError::new(
                "legs",
                "the legs are on one line, so the object cannot stand",
            ));
        }
        if !self.legs.iter().any(|l| l.graspable) {
            return Err(SpecError::new(
                "legs",
                "no leg is graspable, so the robot cannot move the object",
            ));
        }
        Ok(())
    }

    fn check_leg(&self, i: usize, leg: &Leg) -> Result<(), SpecError> {
        let at = |key: &str| format!("legs[{i}].{key}");
        if let Some(problem) = name_problem(&leg.name) {
            return Err(SpecError::new(at("name"), problem));
        }
        if let Some(j) = self.legs[..i].iter().position(|l| l.name == leg.name) {
            return Err(SpecError::new(
                at("name"),
                format_args!("`{}` is already the name of legs[{j}]", leg.name),
            ));
        }
        finite_point(&at("position"), leg.position)?;
        if !inside_convex_ccw(&self.footprint, leg.position) {
            return Err(SpecError::new(
                at("position"),
                format_args!("({}, {}) m is outside the footprint", leg.position[0], leg.position[1]),
            ));
        }
        let d = leg.diameter;
        if !(d.is_finite() && (Leg::DIAMETER_MIN..=Leg::DIAMETER_MAX).contains(&d)) {
            return Err(SpecError::new(
                at("diameter"),
                format_args!(
                    "{d} m is outside {:.3}..={:.3} m, the leg sizes the gripper can hold",
                    Leg::DIAMETER_MIN,
                    Leg::DIAMETER_MAX
                ),
            ));
        }
        // Two legs in one place are a copied line, not an object: they
        // change which legs count as graspable, and the grasp of one would
        // hold the other.
        for (j, other) in self.legs[..i].iter().enumerate() {
            let gap = (leg.position[0] - other.position[0]).hypot(leg.position[1] - other.position[1]);
            let touching = (leg.diameter + other.diameter) / 2.0;
            if gap < touching {
                return Err(SpecError::new(
                    at("position"),
                    format_args!(
                        "({}, {}) m overlaps legs[{j}] (`{}`): their centres are {gap:.3} m apart, \
                         less than their radii's sum, {touching:.3} m",
                        leg.position[0], leg.position[1], other.name
                    ),
                ));
            }
        }
        let contact = |key: &str| format!("legs[{i}].contact.{key}");
        match leg.contact {
            Contact::Wheel {
                angle,
                rolling,
                lateral,
            } => {
                if !angle.is_finite() {
                    return Err(SpecError::new(
                        contact("angle"),
                        format_args!("{angle} rad is not finite"),
                    ));
                }
                if angle.abs() > MAX_ANGLE {
                    return Err(SpecError::new(
                        contact("angle"),
                        format_args!("{angle} rad is beyond ±2π; the angle is in radians, not degrees"),
                    ));
                }
                non_negative(&contact("rolling"), rolling, "N s/m")?;
                non_negative(&contact("lateral"), lateral, "N s/m")?;
            }
            Contact::Caster {
                trail,
                rolling,
                lateral,
                swivel_damping,
            } => {
                positive(&contact("trail"), trail, "m")?;
                if trail > Contact::MAX_TRAIL {
                    return Err(SpecError::new(
                        contact("trail"),
                        format_args!(
                            "{trail} m is longer than the longest caster trail accepted, {} m",
                            Contact::MAX_TRAIL
                        ),
                    ));
                }
                non_negative(&contact("rolling"), rolling, "N s/m")?;
                non_negative(&contact("lateral"), lateral, "N s/m")?;
                non_negative(&contact("swivel_damping"), swivel_damping, "N m s/rad")?;
            }
            Contact::Glide { mu, viscous, v_reg } => {
                non_negative(&contact("mu"), mu, "")?;
                non_negative(&contact("viscous"), viscous, "N s/m")?;
                positive(&contact("v_reg"), v_reg, "m/s")?;
            }
        }
        Ok(())
    }
}

fn with_unit(value: f64, unit: &str) -> String {
    if unit.is_empty() {
        format!("{value}")
    } else {
        format!("{value} {unit}")
    }
}

fn positive(field: &str, value: f64, unit: &str) -> Result<(), SpecError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(SpecError::new(
            field,
            format_args!("{} must be finite and positive", with_unit(value, unit)),
        ))
    }
}

fn non_negative(field: &str, value: f64, unit: &str) -> Result<(), SpecError> {
    if value.is_finite() && value >= 0.0 {
        Ok(())
    } else {
        Err(SpecError::new(
            field,
            format_args!("{} must be finite and non-negative", with_unit(value, unit)),
        ))
    }
}

fn finite_point(field: &str, p: [f64; 2]) -> Result<(), SpecError> {
    if p.iter().all(|v| v.is_finite() && v.abs() <= MAX_COORDINATE) {
        Ok(())
    } else {
        Err(SpecError::new(
            field,
            format_args!(
                "({}, {}) is not finite or is more than {} m from the origin",
                p[0], p[1], MAX_COORDINATE
            ),
        ))
    }
}

/// A footprint must be a simple, strictly convex, counter-clockwise polygon.
fn check_footprint(footprint: &[[f64; 2]]) -> Result<(), SpecError> {
    crate::polygon::check_convex_ccw(footprint).map_err(|e| {
        let field = e
            .vertex
            .map_or_else(|| "footprint".to_string(), |v| format!("footprint[{v}]"));
        SpecError::new(field, e.reason)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn prior(mean: f64, sd: f64, lower: f64, upper: f64) -> Prior {
        Prior { mean, sd, lower, upper }
    }

    fn priors_for<const N: usize>(names: [&str; N], domains: [Domain; N]) -> BTreeMap<String, Prior> {
        names
            .iter()
            .zip(domains)
            .map(|(n, d)| {
                let p = match d {
                    Domain::Positive => prior(1.0, 0.5, 0.1, 10.0),
                    Domain::NonNegative => prior(5.0, 5.0, 0.0, 200.0),
                    Domain::Real | Domain::Angle => prior(0.0, 0.1, -0.2, 0.2),
                };
                (n.to_string(), p)
            })
            .collect()
    }

    fn wheel() -> Contact {
        Contact::Wheel {
            angle: 0.0,
            rolling: 3.0,
            lateral: 40.0,
        }
    }

    fn leg(name: &str, x: f64, y: f64, contact: Contact) -> Leg {
        Leg {
            name: name.into(),
            position: [x, y],
            diameter: 0.032,
            graspable: true,
            contact,
        }
    }

    fn spec() -> ObjectSpec {
        ObjectSpec {
            name: "walker".into(),
            mass: 2.5,
            inertia: 0.15,
            com: [0.0, -0.03],
            footprint: vec![[-0.275, -0.225], [0.275, -0.225], [0.275, 0.225], [-0.275, 0.225]],
            lateral_force_max: Some(10.0),
            legs: vec![
                leg("front_left", -0.25, 0.2, wheel()),
                leg("front_right", 0.25, 0.2, wheel()),
                leg(
                    "rear_left",
                    -0.25,
                    -0.2,
                    Contact::Glide {
                        mu: 0.3,
                        viscous: 2.0,
                        v_reg: 0.02,
                    },
                ),
                leg(
                    "rear_right",
                    0.25,
                    -0.2,
                    Contact::Caster {
                        trail: 0.04,
                        rolling: 2.0,
                        lateral: 30.0,
                        swivel_damping: 0.02,
                    },
                ),
            ],
            priors: Priors {
                point_mass_wheel: priors_for(
                    <PointMassWheelParams as ParamSet<f64, 7>>::NAMES,
                    PointMassWheelParams::DOMAINS,
                ),
                two_wheel: priors_for(<TwoWheelParams as ParamSet<f64, 11>>::NAMES, TwoWheelParams::DOMAINS),
                friction_only: priors_for(
                    <FrictionOnlyParams as ParamSet<f64, 6>>::NAMES,
                    FrictionOnlyParams::DOMAINS,
                ),
            },
        }
    }

    /// Applies `edit` to a valid spec and returns the error's field and reason.
    fn rejects<R>(edit: impl FnOnce(&mut ObjectSpec) -> R) -> SpecError {
        let mut s = spec();
        let _ = edit(&mut s);
        match s.validate() {
            Err(e) => e,
            Ok(()) => panic!("the edited spec was accepted"),
        }
    }

    #[test]
    fn valid_spec_passes() {
        assert_eq!(spec().validate(), Ok(()));
    }

    #[test]
    fn display_names_field_and_reason() {
        let e = rejects(|s| s.legs[2].diameter = 0.08);
        assert_eq!(
            e.to_string(),
            "field `legs[2].diameter`: 0.08 m is outside 0.030..=0.050 m, the leg sizes the gripper can hold"
        );
    }

    #[test]
    fn empty_name() {
        assert_eq!(rejects(|s| s.name = " ".into()).field, "name");
    }

    #[test]
    fn mass_and_inertia_positive_and_finite() {
        assert_eq!(rejects(|s| s.mass = 0.0).field, "mass");
        assert_eq!(rejects(|s| s.mass = -1.0).field, "mass");
        assert_eq!(rejects(|s| s.mass = f64::NAN).field, "mass");
        assert_eq!(rejects(|s| s.inertia = 0.0).field, "inertia");
        assert_eq!(rejects(|s| s.inertia = f64::INFINITY).field, "inertia");
    }

    #[test]
    fn footprint_needs_three_vertices() {
        let e = rejects(|s| s.footprint.truncate(2));
        assert_eq!(e.field, "footprint");
        assert!(e.reason.contains("at least 3"), "{e}");
    }

    #[test]
    fn footprint_finite() {
        assert_eq!(rejects(|s| s.footprint[1][0] = f64::NAN).field, "footprint[1]");
    }

    #[test]
    fn a_leg_on_top_of_another_is_rejected_by_name() {
        let e = rejects(|s| s.legs[1].position = s.legs[0].position);
        assert_eq!(e.field, "legs[1].position");
        assert!(e.reason.contains("overlaps legs[0]"), "{e}");
    }

    #[test]
    fn legs_that_touch_pass_and_legs_that_cut_into_each_other_do_not() {
        // Diameters and offsets exact in binary, so that "touch" is exact:
        // centres 0.0390625 m apart, radii 0.0390625 m together.
        let beside = |s: &mut ObjectSpec, dx: f64| {
            for leg in &mut s.legs[..2] {
                leg.diameter = 0.0390625;
            }
            s.legs[1].position = [s.legs[0].position[0] + dx, s.legs[0].position[1]];
        };
        let mut touching = spec();
        beside(&mut touching, 0.0390625);
        assert_eq!(touching.validate(), Ok(()));
        let e = rejects(|s| beside(s, 0.03125));
        assert_eq!(e.field, "legs[1].position");
        assert!(e.reason.contains("0.031 m apart"), "{e}");
    }

    #[test]
    fn footprint_clockwise_rejected() {
        let e = rejects(|s| s.footprint.reverse());
        assert!(e.field.starts_with("footprint["), "{e}");
        assert!(e.reason.contains("clockwise"), "{e}");
    }

    #[test]
    fn footprint_non_convex_rejected() {
        // A notch pushed into the top edge.
        let e = rejects(|s| {
            s.footprint = vec![[-0.3, -0.3], [0.3, -0.3], [0.3, 0.3], [0.0, 0.1], [-0.3, 0.3]];
        });
        assert_eq!(e.field, "footprint[3]");
    }

    #[test]
    fn footprint_repeated_vertex_rejected() {
        let e = rejects(|s| s.footprint.insert(1, [-0.275, -0.225]));
        assert!(e.reason.contains("collinear"), "{e}");
    }

    #[test]
    fn footprint_star_rejected() {
        // A pentagram: every corner turns left, but it winds twice.
        let star: Vec<[f64; 2]> = (0..5)
            .map(|k| {
                let a = std::f64::consts::FRAC_PI_2 + f64::from(k) * 4.0 * std::f64::consts::PI / 5.0;
                [0.3 * a.cos(), 0.3 * a.sin()]
            })
            .collect();
        let e = rejects(|s| {
            s.footprint = star;
            s.com = [0.0, 0.0];
            s.legs.iter_mut().for_each(|l| l.position = [0.0, 0.0]);
        });
        assert_eq!(e.field, "footprint");
        assert!(e.reason.contains("winds 2.00"), "{e}");
    }

    #[test]
    fn com_inside_footprint() {
        assert_eq!(rejects(|s| s.com = [0.0, 0.3]).field, "com");
        assert_eq!(rejects(|s| s.com = [f64::NAN, 0.0]).field, "com");
    }

    #[test]
    fn an_object_stands_on_three_legs_not_on_one_line() {
        let e = rejects(|s| s.legs.truncate(2));
        assert_eq!(e.field, "legs");
        assert!(e.reason.contains("at least 3"), "{e}");
        let e = rejects(|s| {
            for (k, l) in s.legs.iter_mut().enumerate() {
                l.position = [-0.25 + 0.15 * k as f64, 0.1];
            }
        });
        assert_eq!(e.field, "legs");
        assert!(e.reason.contains("one line"), "{e}");
        // Three legs of the four, off one line, stand.
        let mut three = spec();
        three.legs.truncate(3);
        assert_eq!(three.validate(), Ok(()));
    }

    #[test]
    fn leg_outside_footprint() {
        let e = rejects(|s| s.legs[1].position = [0.3, 0.2]);
        assert_eq!(e.field, "legs[1].position");
        assert!(e.reason.contains("outside the footprint"), "{e}");
    }

    #[test]
    fn leg_on_footprint_boundary_is_inside() {
        let mut s = spec();
        s.legs[1].position = [0.275, 0.225];
        assert_eq!(s.validate(), Ok(()));
    }

    #[test]
    fn leg_diameter_range() {
        assert_eq!(rejects(|s| s.legs[0].diameter = 0.029).field, "legs[0].diameter");
        assert_eq!(rejects(|s| s.legs[0].diameter = 0.051).field, "legs[0].diameter");
        assert_eq!(rejects(|s| s.legs[0].diameter = f64::NAN).field, "legs[0].diameter");
        let mut s = spec();
        s.legs[0].diameter = 0.030;
        s.legs[1].diameter = 0.050;
        assert_eq!(s.validate(), Ok(()));
    }

    #[test]
    fn wheel_coefficients() {
        let set = |angle, rolling, lateral| {
            move |s: &mut ObjectSpec| {
                s.legs[0].contact = Contact::Wheel {
                    angle,
                    rolling,
                    lateral,
                }
            }
        };
        assert_eq!(rejects(set(f64::NAN, 1.0, 1.0)).field, "legs[0].contact.angle");
        let e = rejects(set(90.0, 1.0, 1.0));
        assert_eq!(e.field, "legs[0].contact.angle");
        assert!(e.reason.contains("not degrees"), "{e}");
        assert_eq!(rejects(set(0.0, -1.0, 1.0)).field, "legs[0].contact.rolling");
        assert_eq!(rejects(set(0.0, 1.0, f64::INFINITY)).field, "legs[0].contact.lateral");
        let mut s = spec();
        s.legs[0].contact = Contact::Wheel {
            angle: 2.0,
            rolling: 0.0,
            lateral: 0.0,
        };
        assert_eq!(s.validate(), Ok(()));
    }

    #[test]
    fn caster_coefficients() {
        let set = |trail, rolling, lateral, swivel_damping| {
            move |s: &mut ObjectSpec| {
                s.legs[3].contact = Contact::Caster {
                    trail,
                    rolling,
                    lateral,
                    swivel_damping,
                }
            }
        };
        assert_eq!(rejects(set(0.0, 1.0, 1.0, 1.0)).field, "legs[3].contact.trail");
        let e = rejects(set(4.5, 1.0, 1.0, 1.0));
        assert_eq!(e.field, "legs[3].contact.trail");
        assert!(e.reason.contains("longest caster trail"), "{e}");
        assert_eq!(rejects(set(0.04, -1.0, 1.0, 1.0)).field, "legs[3].contact.rolling");
        assert_eq!(rejects(set(0.04, 1.0, -1.0, 1.0)).field, "legs[3].contact.lateral");
        assert_eq!(
            rejects(set(0.04, 1.0, 1.0, f64::NAN)).field,
            "legs[3].contact.swivel_damping"
        );
    }

    #[test]
    fn glide_coefficients() {
        let set =
            |mu, viscous, v_reg| move |s: &mut ObjectSpec| s.legs[2].contact = Contact::Glide { mu, viscous, v_reg };
        assert_eq!(rejects(set(-0.1, 1.0, 0.02)).field, "legs[2].contact.mu");
        assert_eq!(rejects(set(0.3, -1.0, 0.02)).field, "legs[2].contact.viscous");
        assert_eq!(rejects(set(0.3, 1.0, 0.0)).field, "legs[2].contact.v_reg");
    }

    #[test]
    fn needs_a_graspable_leg() {
        let e = rejects(|s| s.legs.iter_mut().for_each(|l| l.graspable = false));
        assert_eq!(e.field, "legs");
        assert!(e.reason.contains("graspable"), "{e}");
        let mut s = spec();
        s.legs.iter_mut().skip(1).for_each(|l| l.graspable = false);
        assert_eq!(s.validate(), Ok(()));
    }

    #[test]
    fn needs_a_leg() {
        assert_eq!(rejects(|s| s.legs.clear()).field, "legs");
    }

    #[test]
    fn leg_names_unique_and_non_empty() {
        let e = rejects(|s| s.legs[3].name = "front_left".into());
        assert_eq!(e.field, "legs[3].name");
        assert!(e.reason.contains("legs[0]"), "{e}");
        assert_eq!(rejects(|s| s.legs[1].name = String::new()).field, "legs[1].name");
    }

    #[test]
    fn lateral_force_max_positive() {
        assert_eq!(rejects(|s| s.lateral_force_max = Some(0.0)).field, "lateral_force_max");
        let mut s = spec();
        s.lateral_force_max = None;
        assert_eq!(s.validate(), Ok(()));
    }

    #[test]
    fn prior_values_finite_and_sd_positive() {
        let e = rejects(|s| {
            s.priors
                .point_mass_wheel
                .insert("m".into(), prior(f64::NAN, 1.0, 0.5, 15.0))
        });
        assert_eq!(e.field, "priors.point_mass_wheel.m.mean");
        let e = rejects(|s| s.priors.two_wheel.insert("b".into(), prior(0.2, 0.0, 0.05, 0.3)));
        assert_eq!(e.field, "priors.two_wheel.b.sd");
        let e = rejects(|s| {
            s.priors
                .two_wheel
                .insert("b".into(), prior(0.2, 0.1, 0.05, f64::INFINITY))
        });
        assert_eq!(e.field, "priors.two_wheel.b.upper");
    }

    #[test]
    fn prior_bounds_ordered() {
        let e = rejects(|s| s.priors.friction_only.insert("x_c".into(), prior(0.0, 0.1, 0.2, 0.2)));
        assert_eq!(e.field, "priors.friction_only.x_c.lower");
    }

    #[test]
    fn prior_bounds_excluding_mean() {
        let e = rejects(|s| {
            s.priors
                .point_mass_wheel
                .insert("m".into(), prior(20.0, 1.0, 0.5, 15.0))
        });
        assert_eq!(e.field, "priors.point_mass_wheel.m.mean");
        assert!(e.reason.contains("outside the prior's bounds"), "{e}");
    }

    #[test]
    fn prior_bounds_inside_domain() {
        let e = rejects(|s| {
            s.priors
                .friction_only
                .insert("mu_x".into(), prior(5.0, 5.0, 0.0, 200.0))
        });
        assert_eq!(e.field, "priors.friction_only.mu_x.lower");
        assert!(e.reason.contains("not positive"), "{e}");
        let e = rejects(|s| {
            s.priors
                .point_mass_wheel
                .insert("mu_y".into(), prior(5.0, 5.0, -1.0, 200.0))
        });
        assert!(e.reason.contains("not non-negative"), "{e}");
        // An angle's bounds in degrees.
        let e = rejects(|s| {
            s.priors
                .point_mass_wheel
                .insert("theta_mu".into(), prior(0.0, 17.0, -90.0, 90.0))
        });
        assert_eq!(e.field, "priors.point_mass_wheel.theta_mu.lower");
        assert!(e.reason.contains("degrees"), "{e}");
        // A position prior reaching past the bound on every coordinate names
        // the bound that does.
        let e = rejects(|s| s.priors.two_wheel.insert("x_c".into(), prior(0.0, 0.1, -0.3, 2e4)));
        assert_eq!(e.field, "priors.two_wheel.x_c.upper");
        assert!(e.reason.contains("MAX_COORDINATE"), "{e}");
    }

    #[test]
    fn prior_too_narrow_to_sample() {
        let e = rejects(|s| {
            s.priors
                .point_mass_wheel
                .insert("m".into(), prior(2.5, 1e-300, 0.5, 15.0))
        });
        assert_eq!(e.field, "priors.point_mass_wheel.m.sd");
        let e = rejects(|s| {
            s.priors
                .point_mass_wheel
                .insert("m".into(), prior(2.5, 1.0, 2.5, 2.5000000000000004))
        });
        assert_eq!(e.field, "priors.point_mass_wheel.m.upper");
        assert!(e.reason.contains("too close"), "{e}");
    }

    #[test]
    fn prior_missing_parameter() {
        let e = rejects(|s| {
            s.priors.two_wheel.remove("y_s");
        });
        assert_eq!(e.field, "priors.two_wheel.y_s");
        assert!(e.reason.contains("two_wheel") && e.reason.contains("y_s"), "{e}");
    }

    #[test]
    fn prior_unknown_parameter() {
        let e = rejects(|s| s.priors.friction_only.insert("m".into(), prior(1.0, 1.0, 0.5, 2.0)));
        assert_eq!(e.field, "priors.friction_only.m");
        assert!(e.reason.contains("not a parameter of the friction_only model"), "{e}");
    }

    #[test]
    fn accessors_follow_names_order() {
        let mut s = spec();
        for (i, name) in <TwoWheelParams as ParamSet<f64, 11>>::NAMES.iter().enumerate() {
            let v = i as f64 + 1.0;
            s.priors.two_wheel.insert(name.to_string(), prior(v, 1.0, 0.5, 100.0));
        }
        let got = s.priors.two_wheel().map(|a| a.map(|p| p.mean));
        assert_eq!(got, Ok([1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0, 10.0, 11.0]));
        assert_eq!(s.priors.point_mass_wheel().map(|a| a.len()), Ok(7));
        assert_eq!(s.priors.friction_only().map(|a| a.len()), Ok(6));
    }
}
