//! The three object dynamics models of the paper, written once over a generic scalar.
//!
//! State of the inertial models (point mass on a wheel, two wheels), in the
//! world frame: `[x, y, θ, ẋ, ẏ, θ̇]`, the pose and velocity of the object
//! frame's origin (what motion capture measures). The friction-only model is
//! quasi-static and its state is the pose `[x, y, θ]` alone. The input is the
//! world-frame force `[F_x, F_y]` the gripper applies at the grasped leg, whose
//! position in the object frame is given with every call; the gripper is a
//! revolute joint, so it applies no torque. `docs/model.md` writes the
//! equations out.

use crate::error::ModelError;
use crate::math::{Scalar, Vec2, Vector, With, c, perp, rotate, rotate_by};
use crate::params::{FrictionOnlyParams, ParamSet, PointMassWheelParams, TwoWheelParams};
use serde::Deserialize;

/// How a discrete step integrates: total step `dt` split into `substeps` equal substeps.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepConfig {
    dt: f64,
    substeps: u32,
}

impl StepConfig {
    /// The paper's control period, 0.1 s, in ten 10 ms substeps.
    pub const PAPER: StepConfig = StepConfig { dt: 0.1, substeps: 10 };

    /// The most substeps a step may take: a thousand times the paper's ten, 10 µs
    /// at its 0.1 s, where a bigger count is a mistake that would run for hours.
    pub const MAX_SUBSTEPS: u32 = 10_000;

    /// The shortest step [s].
    pub const MIN_DT: f64 = 1e-9;

    /// The longest step [s].
    pub const MAX_DT: f64 = 3600.0;

    /// A validated configuration: `dt` from [`Self::MIN_DT`] to [`Self::MAX_DT`], 1 to
    /// [`Self::MAX_SUBSTEPS`] substeps.
    pub fn new(dt: f64, substeps: u32) -> Result<Self, ModelError> {
        // Between a nanosecond and an hour: below, dt / substeps can
        // underflow to a zero substep (5e-324 s did); above, a step is no
        // step of an object's motion (1e300 s overflowed every model to NaN).
        if !(dt.is_finite() && (Self::MIN_DT..=Self::MAX_DT).contains(&dt)) {
            return Err(ModelError::InvalidStep(format!(
                "dt must be from {:e} to {} s, got {dt}",
                Self::MIN_DT,
                Self::MAX_DT
            )));
        }
        if !(1..=Self::MAX_SUBSTEPS).contains(&substeps) {
            return Err(ModelError::InvalidStep(format!(
                "substeps must be from 1 to {}, got {substeps}",
                Self::MAX_SUBSTEPS
            )));
        }
        Ok(Self { dt, substeps })
    }

    /// The whole step [s].
    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// The number of substeps.
    pub fn substeps(&self) -> u32 {
        self.substeps
    }

    /// The substep length [s].
    pub fn h(&self) -> f64 {
        self.dt / f64::from(self.substeps)
    }
}

/// The three model families, for files, command lines and dispatch.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ModelKind {
    /// Model 1, Φ1: a point mass on one wheel.
    PointMassWheel,
    /// Model 2, Φ2: two fixed wheels on one shaft.
    TwoWheel,
    /// Model 3, Φ3: friction only, quasi-static.
    FrictionOnly,
}

impl ModelKind {
    /// All three, in the paper's order.
    pub const ALL: [ModelKind; 3] = [ModelKind::PointMassWheel, ModelKind::TwoWheel, ModelKind::FrictionOnly];

    /// The snake_case name used in files and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            ModelKind::PointMassWheel => "point_mass_wheel",
            ModelKind::TwoWheel => "two_wheel",
            ModelKind::FrictionOnly => "friction_only",
        }
    }

    /// The parameter names, in the flat-vector order.
    pub fn param_names(self) -> &'static [&'static str] {
        match self {
            ModelKind::PointMassWheel => &<PointMassWheelParams as ParamSet<f64, 7>>::NAMES,
            ModelKind::TwoWheel => &<TwoWheelParams as ParamSet<f64, 11>>::NAMES,
            ModelKind::FrictionOnly => &<FrictionOnlyParams as ParamSet<f64, 6>>::NAMES,
        }
    }

    /// The state dimension.
    pub fn state_dim(self) -> usize {
        match self {
            ModelKind::PointMassWheel | ModelKind::TwoWheel => 6,
            ModelKind::FrictionOnly => 3,
        }
    }
}

/// A dynamics model with `NX` states and `NP` parameters, driven by a planar force.
///
/// Implementors write only the substep and the continuous derivative; the
/// discrete step and every derivative are built on them, so there is one
/// copy of the equations.
pub trait Dynamics<const NX: usize, const NP: usize>: Copy + Send + Sync + 'static {
    /// The parameter set over a scalar type.
    type Params<T: Scalar>: ParamSet<T, NP>;

    /// Which family this is.
    const KIND: ModelKind;

    /// Pairs of parameter indices that enter the equations only through
    /// their sum: moving δ from one to the other changes nothing the model
    /// computes, so no data can tell them apart and only the prior does.
    /// A sampler can then use the sum and the split as its coordinates
    /// (the learner does), instead of walking a ridge.
    const SUMMED_PAIRS: &'static [(usize, usize)] = &[];

    /// The continuous-time derivative ẋ = f_c(x, u).
    fn derivative<T: Scalar>(x: &Vector<T, NX>, force: &Vec2<T>, leg: &Vec2<f64>, p: &Self::Params<T>)
    -> Vector<T, NX>;

    /// One substep of length `h` of the discrete integrator.
    fn substep<T: Scalar>(
        x: &Vector<T, NX>,
        force: &Vec2<T>,
        leg: &Vec2<f64>,
        p: &Self::Params<T>,
        h: f64,
    ) -> Vector<T, NX>;

    /// Inverse dynamics: the generalized-force residual of the equations of
    /// motion, M ν̇ + D ν − Q_r (world-frame force [N] and torque about the
    /// model's reference point [N m]), at state `x` moving with `rate` = ẋ.
    ///
    /// It is zero exactly when `rate` is [`Dynamics::derivative`] at `x`
    /// under `force`, and it is affine in `force`. The learner's force-error
    /// likelihood compares the force a measured motion needs with the force
    /// measured, instead of the motion a measured force predicts.
    ///
    /// The state, its rate and the force are measured data, so they are
    /// `f64` (the state a [`DataState`], its heading's sine and cosine
    /// computed once per sample, not per evaluation) and only the
    /// parameters may be duals: the equations are the same, but a product
    /// of data with data costs nothing extra, and a product of data with a
    /// parameter one multiply per lane.
    fn force_residual<T: Scalar>(
        x: &DataState<NX>,
        rate: &Vector<f64, NX>,
        force: &Vec2<f64>,
        leg: &Vec2<f64>,
        p: &Self::Params<T>,
    ) -> [T; 3];

    /// Q_r: the generalized force of a gripper force at `leg` (world-frame
    /// force [N], torque [N m] about the point [`Dynamics::force_residual`]
    /// takes it about), the term that residual subtracts. So
    /// residual(F + G) = residual(F) − Q_r(G), without evaluating the
    /// friction twice: the learner's force-error likelihood needs Q_r of the
    /// unmeasured lateral direction at every sample.
    fn generalized_force<T: Scalar>(
        x: &DataState<NX>,
        force: &Vec2<f64>,
        leg: &Vec2<f64>,
        p: &Self::Params<T>,
    ) -> [T; 3];

    /// The discrete step x_{i+1} = f(x_i, u_i, δt, Φ): the force is held over
    /// the step (zero-order hold) and the substeps run in sequence.
    fn step<T: Scalar>(
        x: &Vector<T, NX>,
        force: &Vec2<T>,
        leg: &Vec2<f64>,
        p: &Self::Params<T>,
        cfg: &StepConfig,
    ) -> Vector<T, NX> {
        let h = cfg.h();
        let mut state = *x;
        for _ in 0..cfg.substeps() {
            state = Self::substep(&state, force, leg, p, h);
        }
        state
    }
}

/// Model 1: a point mass on a wheel (Φ1).
#[derive(Clone, Copy, Debug, Default)]
pub struct PointMassWheel;

/// Model 2: two fixed wheels on one shaft (Φ2).
#[derive(Clone, Copy, Debug, Default)]
pub struct TwoWheel;

/// Model 3: friction only, quasi-static (Φ3).
#[derive(Clone, Copy, Debug, Default)]
pub struct FrictionOnly;

/// A viscous wheel: position in the object frame, orientation of its frame in
/// the object frame, and friction along its frame's x (axle) and y (rolling) axes.
#[derive(Clone, Copy)]
struct Wheel<T> {
    position: Vec2<T>,
    /// `None`: aligned with the object frame (Φ2's wheels on their shaft).
    angle: Option<T>,
    mu_x: T,
    mu_y: T,
}

/// The rigid body's inertial data and the wheels that carry it.
struct Body<T, const W: usize> {
    m: T,
    inertia: T,
    com: Vec2<T>,
    wheels: [Wheel<T>; W],
}

/// A symmetric 3×3 matrix over the generalized velocity ν = (ċ_x, ċ_y, ω).
type Mat3<T> = [[T; 3]; 3];

/// The pose-dependent terms of the equations of motion in COM coordinates:
/// the damping matrix D (generalized friction is −Dν) and the generalized
/// robot force Q_r = [F; (ℓ − c) × F].
struct Terms<T> {
    damping: Mat3<T>,
    robot: [T; 3],
}

/// Builds D and Q_r at heading `theta`.
///
/// A wheel at offset `a` from the COM (world frame) moves with
/// v = ċ + ω J a = B ν, B = [I₂ | J a]; its friction −K v, K = Q diag(μ_x, μ_y) Qᵀ
/// with Q the wheel frame's world rotation, acts on the body as Bᵀ(−K v).
/// So D = Σ Bᵀ K B, symmetric and positive semidefinite, which is what makes
/// friction dissipative whatever the parameters.
///
/// The heading is of type `H`: the state's own scalar when the state carries
/// derivatives (simulation, MPC Jacobians), plain `f64` when it is data
/// (the learner's inverse dynamics).
fn terms<T: With<H>, H: Scalar, const W: usize>(
    heading: &Heading<H>,
    com: Vec2<T>,
    wheels: &[Wheel<T>; W],
    leg: &Vec2<f64>,
    force: &Vec2<H>,
) -> Terms<T> {
    let (theta, s, co) = (heading.theta, heading.s, heading.c);
    let zero = c::<T>(0.0);
    let mut d = [[zero; 3]; 3];
    for w in wheels {
        let [k11, k12, k22] = match w.angle {
            Some(angle) => {
                let (sw, cw) = (angle + theta).sin_cos();
                wheel_friction::<T, T>(w, sw, cw)
            }
            // Aligned with the object frame, the wheel frame turns with the
            // heading: on data, its sine and cosine stay plain numbers.
            None => wheel_friction::<T, H>(w, s, co),
        };
        let ja = perp(rotate_by(s, co, w.position - com));
        let kja = Vec2::new(k11 * ja.x + k12 * ja.y, k12 * ja.x + k22 * ja.y);
        d[0][0] += k11;
        d[0][1] += k12;
        d[1][0] += k12;
        d[1][1] += k22;
        d[0][2] += kja.x;
        d[1][2] += kja.y;
        d[2][0] += kja.x;
        d[2][1] += kja.y;
        d[2][2] += ja.x * kja.x + ja.y * kja.y;
    }
    Terms {
        damping: d,
        robot: robot_force(heading, com, leg, force),
    }
}

/// K = Q diag(μ_x, μ_y) Qᵀ as [K₁₁, K₁₂, K₂₂], for the wheel frame at the
/// world angle with sine `sw` and cosine `cw`.
#[inline(always)]
fn wheel_friction<T: With<A>, A: Scalar>(w: &Wheel<T>, sw: A, cw: A) -> [T; 3] {
    [
        w.mu_x * cw * cw + w.mu_y * sw * sw,
        (w.mu_x - w.mu_y) * sw * cw,
        w.mu_x * sw * sw + w.mu_y * cw * cw,
    ]
}

/// Q_r: a force at `leg` as a world-frame force and its torque about `com`.
fn robot_force<T: With<H>, H: Scalar>(heading: &Heading<H>, com: Vec2<T>, leg: &Vec2<f64>, force: &Vec2<H>) -> [T; 3] {
    let leg_t = Vec2::new(c::<T>(leg.x), c::<T>(leg.y));
    let arm = rotate_by(heading.s, heading.c, leg_t - com);
    // The planar cross product arm × F, each product written `T * H`.
    [T::from(force.x), T::from(force.y), arm.x * force.y - arm.y * force.x]
}

/// Solves the 3×3 system A y = b by the adjugate; A here is always M + hD or D
/// with positive diagonal, so it is symmetric positive definite.
fn solve3<T: Scalar>(a: &Mat3<T>, b: &[T; 3]) -> [T; 3] {
    let c00 = a[1][1] * a[2][2] - a[1][2] * a[2][1];
    let c01 = a[1][2] * a[2][0] - a[1][0] * a[2][2];
    let c02 = a[1][0] * a[2][1] - a[1][1] * a[2][0];
    let c10 = a[0][2] * a[2][1] - a[0][1] * a[2][2];
    let c11 = a[0][0] * a[2][2] - a[0][2] * a[2][0];
    let c12 = a[0][1] * a[2][0] - a[0][0] * a[2][1];
    let c20 = a[0][1] * a[1][2] - a[0][2] * a[1][1];
    let c21 = a[0][2] * a[1][0] - a[0][0] * a[1][2];
    let c22 = a[0][0] * a[1][1] - a[0][1] * a[1][0];
    let det = a[0][0] * c00 + a[0][1] * c01 + a[0][2] * c02;
    let inv = det.recip();
    [
        (c00 * b[0] + c10 * b[1] + c20 * b[2]) * inv,
        (c01 * b[0] + c11 * b[1] + c21 * b[2]) * inv,
        (c02 * b[0] + c12 * b[1] + c22 * b[2]) * inv,
    ]
}

/// A heading with its sine and cosine, computed once per evaluation: every
/// term of the equations needs them, and on dual numbers they are not cheap.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Heading<T> {
    theta: T,
    s: T,
    c: T,
}

/// A measured state (pose for NX = 3, pose and velocity for NX = 6; the
/// heading is always `x[2]`, so NX ≥ 3) with its heading's sine and
/// cosine, the inverse dynamics' input. The learner evaluates the same
/// samples at every posterior point, so the trigonometry is done once,
/// when the sample is made, not at every evaluation (docs/learner.md
/// measures what that saves).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DataState<const NX: usize> {
    x: Vector<f64, NX>,
    heading: Heading<f64>,
}

impl<const NX: usize> DataState<NX> {
    /// The state `x`, its heading `x[2]`.
    pub fn new(x: Vector<f64, NX>) -> Self {
        DataState {
            x,
            heading: Heading::new(x[2]),
        }
    }

    /// The state.
    pub fn x(&self) -> &Vector<f64, NX> {
        &self.x
    }
}

impl<H: Scalar> Heading<H> {
    fn new(theta: H) -> Self {
        let (s, c) = theta.sin_cos();
        Heading { theta, s, c }
    }
}

/// COM position and generalized velocity ν = (ċ, ω) from the origin state.
fn to_com<T: With<H>, H: Scalar>(x: &Vector<H, 6>, heading: &Heading<H>, com: Vec2<T>) -> (Vec2<T>, [T; 3]) {
    let a = rotate_by(heading.s, heading.c, com);
    let w = x[5];
    let ja = perp(a);
    (
        Vec2::new(a.x + x[0], a.y + x[1]),
        [ja.x * w + x[3], ja.y * w + x[4], T::from(w)],
    )
}

/// The origin state from the COM position, heading and generalized velocity.
fn from_com<T: Scalar>(c_pos: Vec2<T>, theta: T, nu: &[T; 3], com: Vec2<T>) -> Vector<T, 6> {
    let (s, co) = theta.sin_cos();
    let a = rotate(s, co, com);
    let ja = perp(a);
    Vector::<T, 6>::new(
        c_pos.x - a.x,
        c_pos.y - a.y,
        theta,
        nu[0] - nu[2] * ja.x,
        nu[1] - nu[2] * ja.y,
        nu[2],
    )
}

impl<T: Scalar, const W: usize> Body<T, W> {
    /// ẋ for the origin state: Newton–Euler about the COM, M ν̇ = −Dν + Q_r,
    /// then moved to the origin with p̈ = c̈ − α J a + ω² a.
    fn derivative(&self, x: &Vector<T, 6>, force: &Vec2<T>, leg: &Vec2<f64>) -> Vector<T, 6> {
        let heading = Heading::new(x[2]);
        let (_, nu) = to_com(x, &heading, self.com);
        let t = terms(&heading, self.com, &self.wheels, leg, force);
        let mut acc = [c::<T>(0.0); 3];
        for i in 0..3 {
            let friction = t.damping[i][0] * nu[0] + t.damping[i][1] * nu[1] + t.damping[i][2] * nu[2];
            acc[i] = t.robot[i] - friction;
        }
        let (ax, ay, alpha) = (acc[0] / self.m, acc[1] / self.m, acc[2] / self.inertia);
        let a = rotate(heading.s, heading.c, self.com);
        let ja = perp(a);
        let w2 = x[5] * x[5];
        Vector::<T, 6>::new(
            x[3],
            x[4],
            x[5],
            ax - alpha * ja.x + w2 * a.x,
            ay - alpha * ja.y + w2 * a.y,
            alpha,
        )
    }

    /// M ν̇ + D ν − Q_r about the COM, with ν̇ from the origin's acceleration
    /// by c̈ = p̈ + α J a − ω² a (the inverse of [`Body::derivative`]'s map).
    fn force_residual(&self, state: &DataState<6>, rate: &Vector<f64, 6>, force: &Vec2<f64>, leg: &Vec2<f64>) -> [T; 3]
    where
        T: With<f64>,
    {
        let (x, heading) = (&state.x, state.heading);
        let (_, nu) = to_com(x, &heading, self.com);
        let t = terms(&heading, self.com, &self.wheels, leg, force);
        let a = rotate_by(heading.s, heading.c, self.com);
        let ja = perp(a);
        let (w2, alpha) = (x[5] * x[5], rate[5]);
        let nu_dot = [
            ja.x * alpha + rate[3] - a.x * w2,
            ja.y * alpha + rate[4] - a.y * w2,
            T::from(alpha),
        ];
        let mass = [self.m, self.m, self.inertia];
        // Not `std::array::from_fn`: on duals its per-element plumbing was not
        // optimized away (half of the friction-only residual's time in the
        // learner's profile, docs/PERFORMANCE.md). A closure called three times
        // measured faster here than the three rows written out. Same arithmetic.
        let row = |i: usize| {
            let friction = t.damping[i][0] * nu[0] + t.damping[i][1] * nu[1] + t.damping[i][2] * nu[2];
            mass[i] * nu_dot[i] + friction - t.robot[i]
        };
        [row(0), row(1), row(2)]
    }

    /// Semi-implicit Euler: velocity implicit through (M + hD) ν⁺ = M ν + h Q_r
    /// with D and Q_r frozen at the substep's start, then the pose advanced
    /// with ν⁺. Stable for any friction stiffness and never adds energy.
    fn substep(&self, x: &Vector<T, 6>, force: &Vec2<T>, leg: &Vec2<f64>, h: f64) -> Vector<T, 6> {
        let heading = Heading::new(x[2]);
        let (c_pos, nu) = to_com(x, &heading, self.com);
        let t = terms(&heading, self.com, &self.wheels, leg, force);
        let mass = [self.m, self.m, self.inertia];
        let mut a = t.damping;
        let mut rhs = [c::<T>(0.0); 3];
        for i in 0..3 {
            for j in 0..3 {
                a[i][j] *= h;
            }
            a[i][i] += mass[i];
            rhs[i] = mass[i] * nu[i] + t.robot[i] * h;
        }
        let next = solve3(&a, &rhs);
        let c_next = Vec2::new(c_pos.x + next[0] * h, c_pos.y + next[1] * h);
        from_com(c_next, x[2] + next[2] * h, &next, self.com)
    }
}

/// Model 1's wheel sits at the object frame's origin and the centre of mass
/// at (x_c, y_c) from it (docs/model.md gives the reading of the paper and why).
fn point_mass_body<T: Scalar>(p: &PointMassWheelParams<T>) -> Body<T, 1> {
    let com = Vec2::new(p.x_c, p.y_c);
    Body {
        m: p.m,
        inertia: p.inertia,
        com,
        wheels: [Wheel {
            position: Vec2::new(c::<T>(0.0), c::<T>(0.0)),
            angle: Some(p.theta_mu),
            mu_x: p.mu_x,
            mu_y: p.mu_y,
        }],
    }
}

fn two_wheel_body<T: Scalar>(p: &TwoWheelParams<T>) -> Body<T, 2> {
    Body {
        m: p.m,
        inertia: p.inertia,
        com: Vec2::new(p.x_c, p.y_c),
        wheels: [
            Wheel {
                position: Vec2::new(p.x_s + p.b, p.y_s),
                angle: None,
                mu_x: p.mu_x_r,
                mu_y: p.mu_y_r,
            },
            Wheel {
                position: Vec2::new(p.x_s - p.b, p.y_s),
                angle: None,
                mu_x: p.mu_x_l,
                mu_y: p.mu_y_l,
            },
        ],
    }
}

impl Dynamics<6, 7> for PointMassWheel {
    type Params<T: Scalar> = PointMassWheelParams<T>;
    const KIND: ModelKind = ModelKind::PointMassWheel;

    fn derivative<T: Scalar>(x: &Vector<T, 6>, force: &Vec2<T>, leg: &Vec2<f64>, p: &Self::Params<T>) -> Vector<T, 6> {
        point_mass_body(p).derivative(x, force, leg)
    }

    fn substep<T: Scalar>(
        x: &Vector<T, 6>,
        force: &Vec2<T>,
        leg: &Vec2<f64>,
        p: &Self::Params<T>,
        h: f64,
    ) -> Vector<T, 6> {
        point_mass_body(p).substep(x, force, leg, h)
    }

    fn force_residual<T: Scalar>(
        x: &DataState<6>,
        rate: &Vector<f64, 6>,
        force: &Vec2<f64>,
        leg: &Vec2<f64>,
        p: &Self::Params<T>,
    ) -> [T; 3] {
        point_mass_body(p).force_residual(x, rate, force, leg)
    }

    fn generalized_force<T: Scalar>(
        x: &DataState<6>,
        force: &Vec2<f64>,
        leg: &Vec2<f64>,
        p: &Self::Params<T>,
    ) -> [T; 3] {
        robot_force(&x.heading, Vec2::new(p.x_c, p.y_c), leg, force)
    }
}

impl Dynamics<6, 11> for TwoWheel {
    type Params<T: Scalar> = TwoWheelParams<T>;
    const KIND: ModelKind = ModelKind::TwoWheel;
    /// μ_x,r and μ_x,l: both wheels sit at y_s with the object's orientation,
    /// so their axle-direction velocities are equal and only the sum of their
    /// frictions acts, as force and as torque about any point.
    const SUMMED_PAIRS: &'static [(usize, usize)] = &[(4, 6)];

    fn derivative<T: Scalar>(x: &Vector<T, 6>, force: &Vec2<T>, leg: &Vec2<f64>, p: &Self::Params<T>) -> Vector<T, 6> {
        two_wheel_body(p).derivative(x, force, leg)
    }

    fn substep<T: Scalar>(
        x: &Vector<T, 6>,
        force: &Vec2<T>,
        leg: &Vec2<f64>,
        p: &Self::Params<T>,
        h: f64,
    ) -> Vector<T, 6> {
        two_wheel_body(p).substep(x, force, leg, h)
    }

    fn force_residual<T: Scalar>(
        x: &DataState<6>,
        rate: &Vector<f64, 6>,
        force: &Vec2<f64>,
        leg: &Vec2<f64>,
        p: &Self::Params<T>,
    ) -> [T; 3] {
        two_wheel_body(p).force_residual(x, rate, force, leg)
    }

    fn generalized_force<T: Scalar>(
        x: &DataState<6>,
        force: &Vec2<f64>,
        leg: &Vec2<f64>,
        p: &Self::Params<T>,
    ) -> [T; 3] {
        robot_force(&x.heading, Vec2::new(p.x_c, p.y_c), leg, force)
    }
}

impl FrictionOnly {
    /// The quasi-static twist: COM velocity and turn rate from D ν = Q_r, with
    /// D = blockdiag(K, μ_θ) for the wheel at the centre of resistance.
    fn twist<T: Scalar>(heading: &Heading<T>, force: &Vec2<T>, leg: &Vec2<f64>, p: &FrictionOnlyParams<T>) -> [T; 3] {
        let t = Self::terms(heading, force, leg, p);
        solve3(&t.damping, &t.robot)
    }

    /// D = blockdiag(K, μ_θ) and Q_r about the centre of resistance.
    fn terms<T: With<H>, H: Scalar>(
        heading: &Heading<H>,
        force: &Vec2<H>,
        leg: &Vec2<f64>,
        p: &FrictionOnlyParams<T>,
    ) -> Terms<T> {
        let com = Vec2::new(p.x_c, p.y_c);
        let wheel = Wheel {
            position: com,
            angle: Some(p.theta_mu),
            mu_x: p.mu_x,
            mu_y: p.mu_y,
        };
        let mut t = terms(heading, com, &[wheel], leg, force);
        t.damping[2][2] += p.mu_theta;
        t
    }
}

impl Dynamics<3, 6> for FrictionOnly {
    type Params<T: Scalar> = FrictionOnlyParams<T>;
    const KIND: ModelKind = ModelKind::FrictionOnly;

    /// ẋ = the origin's velocity: ṗ = ċ − ω J a, θ̇ = ω.
    fn derivative<T: Scalar>(x: &Vector<T, 3>, force: &Vec2<T>, leg: &Vec2<f64>, p: &Self::Params<T>) -> Vector<T, 3> {
        let heading = Heading::new(x[2]);
        let nu = Self::twist(&heading, force, leg, p);
        let ja = perp(rotate(heading.s, heading.c, Vec2::new(p.x_c, p.y_c)));
        Vector::<T, 3>::new(nu[0] - nu[2] * ja.x, nu[1] - nu[2] * ja.y, nu[2])
    }

    /// Explicit Euler of the centre of resistance's pose. Nothing here is
    /// stiff (the velocity is a function of the heading only), and stepping
    /// the centre rather than the origin keeps a pure turn about it exact.
    fn substep<T: Scalar>(
        x: &Vector<T, 3>,
        force: &Vec2<T>,
        leg: &Vec2<f64>,
        p: &Self::Params<T>,
        h: f64,
    ) -> Vector<T, 3> {
        let com = Vec2::new(p.x_c, p.y_c);
        let heading = Heading::new(x[2]);
        let nu = Self::twist(&heading, force, leg, p);
        let a = rotate(heading.s, heading.c, com);
        let theta = x[2] + nu[2] * h;
        let (s1, c1) = theta.sin_cos();
        let a1 = rotate(s1, c1, com);
        Vector::<T, 3>::new(x[0] + a.x + nu[0] * h - a1.x, x[1] + a.y + nu[1] * h - a1.y, theta)
    }

    /// D ν − Q_r at the centre of resistance, ν = (ṗ + ω J a, ω) from the pose rate.
    fn force_residual<T: Scalar>(
        x: &DataState<3>,
        rate: &Vector<f64, 3>,
        force: &Vec2<f64>,
        leg: &Vec2<f64>,
        p: &Self::Params<T>,
    ) -> [T; 3] {
        let heading = x.heading;
        let t = Self::terms(&heading, force, leg, p);
        let ja = perp(rotate_by(heading.s, heading.c, Vec2::new(p.x_c, p.y_c)));
        let nu = [ja.x * rate[2] + rate[0], ja.y * rate[2] + rate[1], T::from(rate[2])];
        // Written out, not `std::array::from_fn` (above); here the rows written
        // out measured faster than a closure. Same arithmetic.
        let d = &t.damping;
        [
            d[0][0] * nu[0] + d[0][1] * nu[1] + d[0][2] * nu[2] - t.robot[0],
            d[1][0] * nu[0] + d[1][1] * nu[1] + d[1][2] * nu[2] - t.robot[1],
            d[2][0] * nu[0] + d[2][1] * nu[1] + d[2][2] * nu[2] - t.robot[2],
        ]
    }

    fn generalized_force<T: Scalar>(
        x: &DataState<3>,
        force: &Vec2<f64>,
        leg: &Vec2<f64>,
        p: &Self::Params<T>,
    ) -> [T; 3] {
        robot_force(&x.heading, Vec2::new(p.x_c, p.y_c), leg, force)
    }
}

/// Kinetic energy ½ m |ċ|² + ½ I ω² of an inertial model's state, for
/// diagnostics and the dissipation tests.
pub fn kinetic_energy(x: &Vector<f64, 6>, m: f64, inertia: f64, com: Vec2<f64>) -> f64 {
    let (_, nu) = to_com(x, &Heading::new(x[2]), com);
    0.5 * m * (nu[0] * nu[0] + nu[1] * nu[1]) + 0.5 * inertia * nu[2] * nu[2]
}
