//! The object as a rigid body on its legs: static leg loads, and the net force and torque of the floor.

use crate::contact::{self, LegForce, leg_force};
use crate::error::SimError;
use caster_model::{Contact, ObjectSpec, Vec2};

/// One leg as the plant sees it.
#[derive(Clone, Debug, PartialEq)]
pub struct PlantLeg {
    /// Position in the object frame [m].
    pub position: Vec2<f64>,
    /// Radius of the leg tube [m].
    pub radius: f64,
    /// Whether the gripper can hold it.
    pub graspable: bool,
    /// The floor contact.
    pub contact: Contact,
    /// Static normal load [N].
    pub load: f64,
}

/// The object's inertial data and legs.
#[derive(Clone, Debug, PartialEq)]
pub struct PlantObject {
    /// Name from the object file.
    pub name: String,
    /// Mass [kg].
    pub mass: f64,
    /// Rotational inertia about the centre of mass [kg m²].
    pub inertia: f64,
    /// Centre of mass in the object frame [m].
    pub com: Vec2<f64>,
    /// Footprint polygon in the object frame, counter-clockwise [m].
    pub footprint: Vec<[f64; 2]>,
    /// The legs, in file order (a leg index is an index here).
    pub legs: Vec<PlantLeg>,
}

/// Position, heading and velocity of the object's centre of mass, plus the
/// swivel angle of every leg (used only by casters; zero elsewhere).
#[derive(Clone, Debug, PartialEq)]
pub struct BodyState {
    /// Centre of mass in the world [m].
    pub com: Vec2<f64>,
    /// Heading of the object frame [rad].
    pub theta: f64,
    /// Velocity of the centre of mass [m/s].
    pub com_velocity: Vec2<f64>,
    /// Turn rate [rad/s].
    pub omega: f64,
    /// Swivel angle per leg, in the object frame [rad].
    pub swivel: Vec<f64>,
}

pub(crate) fn rot(theta: f64, v: Vec2<f64>) -> Vec2<f64> {
    rot_by(theta.sin_cos(), v)
}

/// [`rot`] by an angle given as its (sine, cosine), for several vectors turned by one angle:
/// the model crate's rotation.
pub(crate) fn rot_by((s, c): (f64, f64), v: Vec2<f64>) -> Vec2<f64> {
    caster_model::math::rotate(s, c, v)
}

pub(crate) fn perp(v: Vec2<f64>) -> Vec2<f64> {
    Vec2::new(-v.y, v.x)
}

pub(crate) fn cross(a: Vec2<f64>, b: Vec2<f64>) -> f64 {
    a.x * b.y - a.y * b.x
}

impl PlantObject {
    /// Builds the plant from a validated object file. The legs' static loads
    /// are the least-norm solution of vertical force and moment balance (the
    /// support is statically indeterminate for four legs; least-norm spreads
    /// the load as evenly as balance allows). A leg left with no load means
    /// the centre of mass is outside the legs' support, and is an error.
    pub fn from_spec(spec: &ObjectSpec, gravity: f64) -> Result<Self, SimError> {
        spec.validate().map_err(|e| SimError::Object {
            object: spec.name.clone(),
            reason: e.to_string(),
        })?;
        let com = Vec2::new(spec.com[0], spec.com[1]);
        let weight = spec.mass * gravity;
        // A N = b with rows (1, x_i, y_i) relative to the COM and b = (W, 0, 0):
        // N = Aᵀ (A Aᵀ)⁻¹ b.
        let rel: Vec<Vec2<f64>> = spec
            .legs
            .iter()
            .map(|l| Vec2::new(l.position[0], l.position[1]) - com)
            .collect();
        let mut aat = nalgebra::Matrix3::<f64>::zeros();
        for r in &rel {
            let row = nalgebra::Vector3::new(1.0, r.x, r.y);
            aat += row * row.transpose();
        }
        let loads: Vec<f64> = match aat.try_inverse() {
            Some(inv) => {
                let y = inv * nalgebra::Vector3::new(weight, 0.0, 0.0);
                rel.iter().map(|r| y[0] + y[1] * r.x + y[2] * r.y).collect()
            }
            None if rel.len() < 3 => {
                return Err(SimError::Object {
                    object: spec.name.clone(),
                    reason: format!(
                        "{} legs cannot stand on their own; the plant needs at least 3",
                        rel.len()
                    ),
                });
            }
            None => {
                return Err(SimError::Object {
                    object: spec.name.clone(),
                    reason: "its legs are collinear, so it cannot stand".into(),
                });
            }
        };
        if let Some(i) = loads.iter().position(|&n| n <= 0.0) {
            return Err(SimError::Object {
                object: spec.name.clone(),
                reason: format!(
                    "leg `{}` carries no load: the centre of mass is outside the support",
                    spec.legs[i].name
                ),
            });
        }
        let legs = spec
            .legs
            .iter()
            .zip(loads)
            .map(|(l, load)| PlantLeg {
                position: Vec2::new(l.position[0], l.position[1]),
                radius: 0.5 * l.diameter,
                graspable: l.graspable,
                contact: l.contact,
                load,
            })
            .collect();
        Ok(PlantObject {
            name: spec.name.clone(),
            mass: spec.mass,
            inertia: spec.inertia,
            com,
            footprint: spec.footprint.clone(),
            legs,
        })
    }

    /// The squared distance from the centre of mass to the farthest leg [m²]:
    /// the lever arm of a force at a leg against the inertia.
    pub fn farthest_leg_squared(&self) -> f64 {
        self.legs
            .iter()
            .map(|l| (l.position - self.com).norm_squared())
            .fold(0.0, f64::max)
    }

    /// The largest damping rate of the floor contacts, k/m and k r²/I [1/s],
    /// which bounds the explicit physics substep.
    pub fn stiffness_rate(&self) -> f64 {
        let reach2 = self.farthest_leg_squared();
        let total: f64 = self.legs.iter().map(|l| contact::stiffness(&l.contact, l.load)).sum();
        (total / self.mass).max(total * reach2 / self.inertia)
    }

    /// The body state of an object at rest at origin pose `pose`, casters
    /// pointing along the object's +y.
    pub fn at_rest(&self, pose: [f64; 3]) -> BodyState {
        BodyState {
            com: Vec2::new(pose[0], pose[1]) + rot(pose[2], self.com),
            theta: pose[2],
            com_velocity: Vec2::zeros(),
            omega: 0.0,
            swivel: vec![0.0; self.legs.len()],
        }
    }

    /// The origin pose (x, y, θ) of a body state.
    pub fn pose(&self, s: &BodyState) -> [f64; 3] {
        self.pose_by(s, s.theta.sin_cos())
    }

    /// [`PlantObject::pose`] with the heading's (sine, cosine) given.
    pub(crate) fn pose_by(&self, s: &BodyState, sc: (f64, f64)) -> [f64; 3] {
        let p = s.com - rot_by(sc, self.com);
        [p.x, p.y, s.theta]
    }

    /// The origin's velocity (ẋ, ẏ, θ̇) of a body state.
    pub fn velocity(&self, s: &BodyState) -> [f64; 3] {
        self.velocity_by(s, s.theta.sin_cos())
    }

    /// [`PlantObject::velocity`] with the heading's (sine, cosine) given.
    pub(crate) fn velocity_by(&self, s: &BodyState, sc: (f64, f64)) -> [f64; 3] {
        let v = s.com_velocity - perp(rot_by(sc, self.com)) * s.omega;
        [v.x, v.y, s.omega]
    }

    /// World position of leg `i`.
    pub fn leg_world(&self, s: &BodyState, i: usize) -> Vec2<f64> {
        s.com + rot(s.theta, self.legs[i].position - self.com)
    }

    /// World velocity of the object-fixed point at world position `p`.
    pub fn point_velocity(&self, s: &BodyState, p: Vec2<f64>) -> Vec2<f64> {
        s.com_velocity + perp(p - s.com) * s.omega
    }

    /// Net floor force and torque about the centre of mass, and the swivel rates.
    pub fn floor_wrench(&self, s: &BodyState, swivel_rates: &mut [f64]) -> (Vec2<f64>, f64) {
        let mut force = Vec2::zeros();
        let mut torque = 0.0;
        for (i, leg) in self.legs.iter().enumerate() {
            let p = self.leg_world(s, i);
            let v = self.point_velocity(s, p);
            let LegForce {
                force: f,
                offset,
                swivel_rate,
            } = leg_force(&leg.contact, v, s.omega, s.theta, s.swivel[i], leg.load);
            force += f;
            torque += cross(p + offset - s.com, f);
            swivel_rates[i] = swivel_rate;
        }
        (force, torque)
    }

    /// Advances the body by `h` under the floor and the external forces
    /// `(force, world point)`: semi-implicit Euler (velocity first, then pose
    /// and swivels with the new velocity). Explicit in the contact forces,
    /// which is why the substep respects [`PlantObject::stiffness_rate`].
    pub fn substep(&self, s: &mut BodyState, external: &[(Vec2<f64>, Vec2<f64>)], h: f64) {
        let mut rates = vec![0.0; self.legs.len()];
        let (mut force, mut torque) = self.floor_wrench(s, &mut rates);
        for &(f, at) in external {
            force += f;
            torque += cross(at - s.com, f);
        }
        s.com_velocity += force * (h / self.mass);
        s.omega += torque * (h / self.inertia);
        s.com += s.com_velocity * h;
        s.theta += s.omega * h;
        for (phi, rate) in s.swivel.iter_mut().zip(&rates) {
            *phi += rate * h;
        }
    }

    /// Kinetic energy ½ m |ċ|² + ½ I ω² [J].
    pub fn kinetic_energy(&self, s: &BodyState) -> f64 {
        0.5 * self.mass * s.com_velocity.norm_squared() + 0.5 * self.inertia * s.omega * s.omega
    }
}
