//! Floor contact at one leg: a fixed wheel, a swivel caster with trail, or a glide.
//!
//! These are the plant's ground truth and deliberately richer than any of the
//! learned models: casters carry a swivel state, glides have regularized
//! Coulomb friction proportional to the leg's load.

use caster_model::{Contact, Vec2};

/// The floor's force on one leg and where it acts.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LegForce {
    /// World-frame force on the object [N].
    pub force: Vec2<f64>,
    /// Where it acts, relative to the leg's pivot, in the world frame [m]
    /// (a caster's wheel trails its pivot; elsewhere zero).
    pub offset: Vec2<f64>,
    /// Rate of change of the caster's swivel angle [rad/s] (zero elsewhere).
    pub swivel_rate: f64,
}

/// Unit vectors of a wheel frame at world angle `psi`: x the axle, y the rolling direction.
fn axes(psi: f64) -> (Vec2<f64>, Vec2<f64>) {
    let (s, c) = psi.sin_cos();
    (Vec2::new(c, s), Vec2::new(-s, c))
}

/// The floor force on a leg whose pivot moves at `v` (world) while the body
/// turns at `omega` and heads `theta`. `swivel` is the caster's angle in the
/// object frame and `load` the leg's normal load [N].
pub fn leg_force(contact: &Contact, v: Vec2<f64>, omega: f64, theta: f64, swivel: f64, load: f64) -> LegForce {
    match *contact {
        Contact::Wheel {
            angle,
            rolling,
            lateral,
        } => {
            let (ex, ey) = axes(theta + angle);
            LegForce {
                force: -(ex * (lateral * v.dot(&ex)) + ey * (rolling * v.dot(&ey))),
                offset: Vec2::zeros(),
                swivel_rate: 0.0,
            }
        }
        Contact::Caster {
            trail,
            rolling,
            lateral,
            swivel_damping,
        } => {
            // The swivel is massless: the lateral tire force's moment about
            // the pivot, trail × F_lat, balances the bearing's damping, which
            // fixes the swivel rate. The wheel trails behind the pivot, so the
            // swivel turns the wheel to follow the pivot's motion.
            let (ex, ey) = axes(theta + swivel);
            let lateral_pivot = v.dot(&ex) + trail * omega;
            let swivel_rate = -trail * lateral * lateral_pivot / (swivel_damping + trail * trail * lateral);
            let v_lat = lateral_pivot + trail * swivel_rate;
            LegForce {
                force: -(ex * (lateral * v_lat) + ey * (rolling * v.dot(&ey))),
                offset: -ey * trail,
                swivel_rate,
            }
        }
        Contact::Glide { mu, viscous, v_reg } => {
            // tanh(s / v_reg) / s is smooth through s = 0 with limit 1 / v_reg.
            let s = v.norm();
            let coulomb = if s > 1e-9 * v_reg {
                (s / v_reg).tanh() / s
            } else {
                1.0 / v_reg
            };
            LegForce {
                force: -v * (mu * load * coulomb + viscous),
                offset: Vec2::zeros(),
                swivel_rate: 0.0,
            }
        }
    }
}

/// The largest rate k/m (1/s) at which this contact can damp a velocity, for
/// choosing a stable explicit substep: the viscous gains and the glide's
/// Coulomb slope at zero speed.
pub fn stiffness(contact: &Contact, load: f64) -> f64 {
    match *contact {
        Contact::Wheel { rolling, lateral, .. } => rolling.max(lateral),
        Contact::Caster { rolling, lateral, .. } => rolling.max(lateral),
        Contact::Glide { mu, viscous, v_reg } => mu * load / v_reg + viscous,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wheel_resists_sideways_far_more_than_rolling() {
        let c = Contact::Wheel {
            angle: 0.0,
            rolling: 2.0,
            lateral: 50.0,
        };
        // At θ = 0 the wheel rolls along world +y.
        let roll = leg_force(&c, Vec2::new(0.0, 1.0), 0.0, 0.0, 0.0, 10.0);
        let skid = leg_force(&c, Vec2::new(1.0, 0.0), 0.0, 0.0, 0.0, 10.0);
        assert!((roll.force - Vec2::new(0.0, -2.0)).norm() < 1e-12);
        assert!((skid.force - Vec2::new(-50.0, 0.0)).norm() < 1e-12);
    }

    #[test]
    fn glide_is_coulomb_at_speed_and_smooth_at_rest() {
        let c = Contact::Glide {
            mu: 0.3,
            viscous: 0.0,
            v_reg: 0.01,
        };
        let fast = leg_force(&c, Vec2::new(0.5, 0.0), 0.0, 0.0, 0.0, 10.0);
        assert!(
            (fast.force.x + 3.0).abs() < 1e-6,
            "μN = 3 N at 50 v_reg: {}",
            fast.force.x
        );
        let rest = leg_force(&c, Vec2::zeros(), 0.0, 0.0, 0.0, 10.0);
        assert_eq!(rest.force, Vec2::zeros());
        let slow = leg_force(&c, Vec2::new(1e-6, 0.0), 0.0, 0.0, 0.0, 10.0);
        assert!((slow.force.x / 1e-6 + 300.0).abs() < 1e-3, "slope μN/v_reg at rest");
    }

    #[test]
    fn caster_moment_about_pivot_balances_bearing_damping() {
        let c = Contact::Caster {
            trail: 0.04,
            rolling: 2.0,
            lateral: 60.0,
            swivel_damping: 0.05,
        };
        let f = leg_force(&c, Vec2::new(0.3, 0.2), 0.4, 0.3, 0.7, 10.0);
        let moment = f.offset.x * f.force.y - f.offset.y * f.force.x;
        assert!((moment - 0.05 * f.swivel_rate).abs() < 1e-12);
    }
}
