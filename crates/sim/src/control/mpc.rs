//! Dynamic MPC on the linear error-state bicycle model, one clarabel QP per control step.
//!
//! # Model (Rajamani, *Vehicle Dynamics and Control*, 2nd ed., section 2.5)
//!
//! State x = [e_y, e_y', e_psi, e_psi'] (lateral error of the CG, positive left of the road;
//! heading error psi - psi_des), input delta (road-wheel angle), disturbance
//! w = psi_des' = vx kappa. With the axle cornering stiffnesses Cf, Cr (both tyres of an axle,
//! Rajamani's 2 C_alpha), mass m, yaw inertia Iz, CG-to-axle distances a (front), b (rear):
//!
//! ```text
//! x' = A x + B1 delta + B2 w
//!
//!     [ 0  1                      0              0                          ]
//! A = [ 0  -(Cf+Cr)/(m vx)        (Cf+Cr)/m      (-Cf a + Cr b)/(m vx)      ]
//!     [ 0  0                      0              1                          ]
//!     [ 0  -(Cf a - Cr b)/(Iz vx) (Cf a - Cr b)/Iz  -(Cf a^2 + Cr b^2)/(Iz vx) ]
//!
//! B1 = [0, Cf/m, 0, Cf a/Iz]'
//! B2 = [0, -(Cf a - Cr b)/(m vx) - vx, 0, -(Cf a^2 + Cr b^2)/(Iz vx)]'
//! ```
//!
//! vx is floored at 1 m/s. Cf, Cr are the magic-formula slopes B C mu Fz at the static axle
//! loads (m g b / L front, m g a / L rear), see [`LinearBicycle::from_config`].
//!
//! # Discretisation
//!
//! Exact zero-order hold at the prediction step h: `expm(h [[A, B1, B2], [0, 0, 0]]) =
//! [[Ad, Bd1, Bd2], [0, I]]`, so x_{k+1} = Ad x_k + Bd1 delta_k + Bd2 w_k.
//!
//! # QP (condensed)
//!
//! Over U = [delta_0 .. delta_{N-1}], with X = [x_1 .. x_N] = Phi x0 + Gamma U + Lambda W and
//! w_k = vx kappa(s + vx h k), k = 0..N-1:
//!
//! ```text
//! J(U) = sum_{k=1..N} x_k' Q x_k + r_delta sum_{k=0..N-1} delta_k^2
//!        + r_rate sum_{k=0..N-1} (delta_k - delta_{k-1})^2,   delta_{-1} = prev_delta_cmd
//!      = U' H U + 2 f' U + const,
//! H = Gamma' Qbar Gamma + r_delta I + r_rate D'D,
//! f = Gamma' Qbar (Phi x0 + Lambda W) - r_rate prev_delta_cmd e_0,
//! ```
//!
//! Q = diag(q_ey, q_ey_rate, q_epsi, q_epsi_rate), Qbar = blockdiag(Q, .., Q), D the first
//! difference matrix ((D U)_0 = delta_0, (D U)_k = delta_k - delta_{k-1}). Constraints:
//!
//! ```text
//! |delta_k| <= max_steer                             k = 0..N-1
//! |delta_0 - prev_delta_cmd| <= max_steer_rate * control_dt   (only delta_0 is applied,
//!                                                               for one control period)
//! |delta_k - delta_{k-1}| <= max_steer_rate * h      k = 1..N-1
//! ```
//!
//! clarabel solves min 1/2 U' (2H) U + (2f)' U s.t. G U + s = g, s in the nonnegative cone.
//! The unconstrained minimiser is U* = -H^{-1} f ([`Mpc::unconstrained`]). If clarabel does not
//! return `Solved`, the fallback is U*'s first move clipped to all the constraints on delta_0
//! ([`SolveStatus::Fallback`], counted in [`Mpc::fallbacks`]).
//!
//! # Closed-form shortcut (`mpc.closed_form_shortcut`)
//!
//! The QP is strictly convex (H positive definite), so when U* satisfies G U* <= g it is the
//! constrained minimiser too (the KKT conditions hold with zero multipliers). With the shortcut
//! on (the default), [`Mpc::solve`] computes U* first and calls clarabel only when U* violates a constraint
//! ([`SolveStatus::ClosedForm`] otherwise).
//!
//! # Solver setup
//!
//! The sparsity of P (dense upper triangle) and G (fixed +-1 pattern) does not change between
//! steps, so by default ([`QpMode::UpdateInPlace`]) one solver is kept per episode (presolve
//! off) and only P, q and g are overwritten; equilibration is the one computed at the first
//! step. `benches/mpc.rs` (N = 20, shared 2-core machine): median about 140 us per solve in
//! place vs about 175 us rebuilding the solver each step ([`QpMode::Rebuild`]).

use std::time::Instant;

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSettingsBuilder, DefaultSolver, IPSolver, NonnegativeConeT, SolverStatus,
};
use nalgebra::{DMatrix, DVector, SMatrix, SVector};

use super::adaptive::StiffnessEstimator;
use super::{Controller, Observation, SolveInfo, SolveStatus, SteerDecision};
use crate::vehicle::VehicleConfig;
use crate::vehicle::bicycle::LinearBicycle;
use lpt_base::settings::Checker;
use serde::{Deserialize, Serialize};

fn default_true() -> bool {
    true
}

/// Dynamic MPC on the linear error-state bicycle model.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct MpcConfig {
    /// Prediction horizon N (steps).
    pub horizon: usize,
    /// Prediction step, s.
    pub step: f64,
    /// Weight on e_y^2.
    pub q_ey: f64,
    /// Weight on e_y'^2.
    pub q_ey_rate: f64,
    /// Weight on e_psi^2.
    pub q_epsi: f64,
    /// Weight on e_psi'^2.
    pub q_epsi_rate: f64,
    /// Weight on delta^2.
    pub r_delta: f64,
    /// Weight on (delta_k - delta_{k-1})^2.
    pub r_rate: f64,
    /// Constraint |delta| <= max_steer, rad.
    pub max_steer: f64,
    /// Constraint |delta rate| <= max_steer_rate, rad/s.
    pub max_steer_rate: f64,
    /// Use the unconstrained minimiser when it satisfies every constraint (then it is the QP's
    /// solution) and call clarabel only otherwise. Optional, default on; `false` calls clarabel
    /// at every step (the two agree to about 1e-7 rad per solve, not bit for bit).
    #[serde(default = "default_true")]
    pub closed_form_shortcut: bool,
    /// The car the baseline MPC plans on (`model = "true"`, the default; `"nominal"`;
    /// `"nominal:PRESET"`; `"adaptive"`; `"adaptive:PRESET"`), see [`MpcModel`].
    #[serde(default, skip_serializing_if = "MpcModel::is_true")]
    pub model: MpcModel,
    /// The car the MPC that collects the task stream plans on (absent: `model`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub collect_model: Option<MpcModel>,
    /// The adaptive model's RLS forgetting factor lambda per update, in [0.5, 1]
    /// ([`super::adaptive`]); default 0.9 (a memory of about 10 updates, 0.2 s of cornering:
    /// chosen by validation drives, docs/results.md).
    #[serde(default = "default_forgetting", skip_serializing_if = "is_default_forgetting")]
    pub adaptive_forgetting: f64,
    /// The adaptive model updates an axle only at slips of at least this, rad; default 0.002.
    #[serde(default = "default_min_slip", skip_serializing_if = "is_default_min_slip")]
    pub adaptive_min_slip: f64,
}

/// The default `mpc.adaptive_forgetting`.
pub const DEFAULT_ADAPTIVE_FORGETTING: f64 = 0.9;
/// The default `mpc.adaptive_min_slip`, rad.
pub const DEFAULT_ADAPTIVE_MIN_SLIP: f64 = 0.002;

fn default_forgetting() -> f64 {
    DEFAULT_ADAPTIVE_FORGETTING
}

fn is_default_forgetting(v: &f64) -> bool {
    *v == DEFAULT_ADAPTIVE_FORGETTING
}

fn default_min_slip() -> f64 {
    DEFAULT_ADAPTIVE_MIN_SLIP
}

fn is_default_min_slip(v: &f64) -> bool {
    *v == DEFAULT_ADAPTIVE_MIN_SLIP
}

/// Which car an MPC's linear bicycle is built from ([`LinearBicycle::from_config`]): what it
/// knows of the plant.
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(try_from = "String", into = "String")]
pub enum MpcModel {
    /// `"true"`: the car it drives, whatever a phase or a test makes it.
    #[default]
    True,
    /// `"nominal"`: the scenario's `[vehicle]`, whatever car a phase or a test drives (the car
    /// it was tuned for, gone stale when the plant changes).
    Nominal,
    /// `"nominal:PRESET"`: a vehicle preset ([`crate::vehicle::presets`]).
    Preset(String),
    /// `"adaptive"`: the scenario's `[vehicle]` as the prior (`"adaptive:PRESET"`: a preset),
    /// its axle cornering stiffnesses estimated online from the yaw rate and lateral
    /// acceleration ([`super::adaptive`]).
    Adaptive(Option<String>),
}

impl MpcModel {
    /// Whether it is the default, the true car.
    pub fn is_true(&self) -> bool {
        *self == MpcModel::True
    }

    /// Its name in results and on screen: `true`, `nominal`, `nominal:PRESET`.
    pub fn label(&self) -> String {
        String::from(self.clone())
    }
}

impl TryFrom<String> for MpcModel {
    type Error = String;
    fn try_from(s: String) -> Result<Self, String> {
        match s.as_str() {
            "true" => Ok(MpcModel::True),
            "nominal" => Ok(MpcModel::Nominal),
            "adaptive" => Ok(MpcModel::Adaptive(None)),
            other => {
                let (prefix, name) = other.split_once(':').unwrap_or((other, ""));
                let known = || crate::vehicle::presets::preset(name).is_some();
                match prefix {
                    "nominal" if known() => Ok(MpcModel::Preset(name.into())),
                    "adaptive" if known() => Ok(MpcModel::Adaptive(Some(name.into()))),
                    "nominal" | "adaptive" => Err(format!(
                        "unknown vehicle preset `{name}` (known: {})",
                        crate::vehicle::presets::names()
                    )),
                    _ => Err(format!(
                        "`{other}`: expected \"true\", \"nominal\", \"nominal:PRESET\", \"adaptive\" or \"adaptive:PRESET\""
                    )),
                }
            }
        }
    }
}

impl From<MpcModel> for String {
    fn from(m: MpcModel) -> String {
        match m {
            MpcModel::True => "true".into(),
            MpcModel::Nominal => "nominal".into(),
            MpcModel::Preset(name) => format!("nominal:{name}"),
            MpcModel::Adaptive(None) => "adaptive".into(),
            MpcModel::Adaptive(Some(name)) => format!("adaptive:{name}"),
        }
    }
}

impl MpcConfig {
    /// The model of the MPC that collects the task stream: `collect_model`, else `model`.
    pub fn collecting_model(&self) -> &MpcModel {
        self.collect_model.as_ref().unwrap_or(&self.model)
    }

    /// Whether both MPCs plan on the true car (then results name no model).
    pub fn both_true(&self) -> bool {
        self.model.is_true() && self.collecting_model().is_true()
    }

    /// Range checks under `[mpc]`.
    pub fn check(&self, c: &mut Checker) {
        let m = self;
        c.check((1..=200).contains(&m.horizon), "mpc.horizon", "must be in 1..=200");
        c.range(m.step, 1e-3, 1.0, "mpc.step");
        for (name, w) in [
            ("q_ey", m.q_ey),
            ("q_ey_rate", m.q_ey_rate),
            ("q_epsi", m.q_epsi),
            ("q_epsi_rate", m.q_epsi_rate),
            ("r_delta", m.r_delta),
            ("r_rate", m.r_rate),
        ] {
            c.range(w, 0.0, 1e9, &format!("mpc.{name}"));
        }
        c.check(
            m.r_delta + m.r_rate > 0.0,
            "mpc.r_delta",
            "r_delta + r_rate must be > 0 (the QP must be strictly convex)",
        );
        c.range(m.max_steer, 1e-3, 1.2, "mpc.max_steer");
        c.range(m.max_steer_rate, 1e-3, 20.0, "mpc.max_steer_rate");
        c.range(m.adaptive_forgetting, 0.5, 1.0, "mpc.adaptive_forgetting");
        c.range(m.adaptive_min_slip, 1e-5, 0.2, "mpc.adaptive_min_slip");
    }
}

/// Lowest longitudinal speed used in the model, m/s.
pub const MIN_MODEL_SPEED: f64 = 1.0;

/// 4x4 matrix of the error-state model.
pub type Mat4 = SMatrix<f64, 4, 4>;
/// 4-vector of the error-state model.
pub type Vec4 = SVector<f64, 4>;

/// Continuous error-state model x' = A x + B1 delta + B2 psi_des'.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ErrorModel {
    pub a: Mat4,
    pub b1: Vec4,
    pub b2: Vec4,
}

/// Discrete (zero-order-hold) model x_{k+1} = Ad x_k + Bd1 delta_k + Bd2 w_k.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DiscreteModel {
    pub ad: Mat4,
    pub bd1: Vec4,
    pub bd2: Vec4,
    /// Step, s.
    pub step: f64,
}

/// Rajamani's error-state model (see the module docs) at speed `vx` (floored at 1 m/s).
pub fn error_model(p: &LinearBicycle, vx: f64) -> ErrorModel {
    let vx = vx.max(MIN_MODEL_SPEED);
    let (m, iz, a, b, cf, cr) = (p.mass, p.yaw_inertia, p.a, p.b, p.cf, p.cr);
    let a_mat = Mat4::new(
        0.0,
        1.0,
        0.0,
        0.0,
        //
        0.0,
        -(cf + cr) / (m * vx),
        (cf + cr) / m,
        (-cf * a + cr * b) / (m * vx),
        //
        0.0,
        0.0,
        0.0,
        1.0,
        //
        0.0,
        -(cf * a - cr * b) / (iz * vx),
        (cf * a - cr * b) / iz,
        -(cf * a * a + cr * b * b) / (iz * vx),
    );
    let b1 = Vec4::new(0.0, cf / m, 0.0, cf * a / iz);
    let b2 = Vec4::new(0.0, -(cf * a - cr * b) / (m * vx) - vx, 0.0, -(cf * a * a + cr * b * b) / (iz * vx));
    ErrorModel { a: a_mat, b1, b2 }
}

/// Exact zero-order-hold discretisation at `step` via the matrix exponential of the augmented
/// matrix `[[A, B1, B2], [0, 0, 0]] * step`.
pub fn discretise(model: &ErrorModel, step: f64) -> DiscreteModel {
    let mut m = SMatrix::<f64, 6, 6>::zeros();
    m.fixed_view_mut::<4, 4>(0, 0).copy_from(&model.a);
    m.fixed_view_mut::<4, 1>(0, 4).copy_from(&model.b1);
    m.fixed_view_mut::<4, 1>(0, 5).copy_from(&model.b2);
    let e = (m * step).exp();
    DiscreteModel {
        ad: e.fixed_view::<4, 4>(0, 0).into_owned(),
        bd1: e.fixed_view::<4, 1>(0, 4).into_owned(),
        bd2: e.fixed_view::<4, 1>(0, 5).into_owned(),
        step,
    }
}

/// Stacked prediction X = [x_1; ..; x_N] = Phi x0 + Gamma U + Lambda W.
#[derive(Debug, Clone, PartialEq)]
pub struct Condensed {
    /// 4N x 4: block k-1 is Ad^k.
    pub phi: DMatrix<f64>,
    /// 4N x N: block (k-1, j) is Ad^(k-1-j) Bd1 for j < k.
    pub gamma: DMatrix<f64>,
    /// 4N x N: block (k-1, j) is Ad^(k-1-j) Bd2 for j < k.
    pub lambda: DMatrix<f64>,
}

/// Condense the discrete model over `n` steps.
pub fn condense(d: &DiscreteModel, n: usize) -> Condensed {
    let mut phi = DMatrix::zeros(4 * n, 4);
    let mut gamma = DMatrix::zeros(4 * n, n);
    let mut lambda = DMatrix::zeros(4 * n, n);
    // powers[i] = Ad^i B (i = 0..n-1) for B = Bd1, Bd2.
    let mut g = d.bd1;
    let mut l = d.bd2;
    let mut p = d.ad;
    for i in 0..n {
        phi.fixed_view_mut::<4, 4>(4 * i, 0).copy_from(&p);
        p = d.ad * p;
        // Ad^i B goes to block (k-1, j) with k-1-j = i.
        for j in 0..(n - i) {
            let k1 = j + i;
            gamma.fixed_view_mut::<4, 1>(4 * k1, j).copy_from(&g);
            lambda.fixed_view_mut::<4, 1>(4 * k1, j).copy_from(&l);
        }
        g = d.ad * g;
        l = d.ad * l;
    }
    Condensed { phi, gamma, lambda }
}

/// The condensed QP of one step: J = U' H U + 2 f' U + const, and the inequality data
/// G U <= g (4N rows: upper and lower steering bounds, upper and lower rate bounds).
#[derive(Debug, Clone, PartialEq)]
pub struct Qp {
    pub h: DMatrix<f64>,
    pub f: DVector<f64>,
    /// Free response c = Phi x0 + Lambda W (the prediction with U = 0).
    pub free: DVector<f64>,
    pub g_rhs: Vec<f64>,
}

/// Result of one MPC solve.
#[derive(Debug, Clone, PartialEq)]
pub struct MpcSolution {
    /// Steering sequence delta_0 .. delta_{N-1}, rad (on fallback: the clipped first move,
    /// followed by the unconstrained remainder).
    pub u: Vec<f64>,
    /// Predicted states x_1 .. x_N = [e_y, e_y', e_psi, e_psi'] under `u`.
    pub x: Vec<[f64; 4]>,
    pub status: SolveStatus,
    /// Wall-clock time of the whole solve (model, condensing, QP), microseconds.
    pub micros: f64,
    /// The multipliers z >= 0 of G U <= g that clarabel returned (empty unless it solved).
    pub duals: Vec<f64>,
}

/// How the clarabel problem is set up each step.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum QpMode {
    /// Build a new `DefaultSolver` every step.
    Rebuild,
    /// Keep one solver (presolve off) and overwrite P, q, b in place (same sparsity).
    UpdateInPlace,
}

struct QpCache {
    n: usize,
    solver: DefaultSolver<f64>,
}

/// Dynamic MPC.
pub struct Mpc {
    pub cfg: MpcConfig,
    /// The model's vehicle parameters (see [`LinearBicycle::from_config`]).
    pub model: LinearBicycle,
    /// Number of solves that fell back.
    pub fallbacks: usize,
    /// Rebuild the solver each step or update it in place.
    pub mode: QpMode,
    cache: Option<QpCache>,
    /// The adaptive model's estimate, which sets `model` before each solve.
    pub estimator: Option<StiffnessEstimator>,
}

impl Mpc {
    pub fn new(cfg: &MpcConfig, vehicle: &VehicleConfig) -> Self {
        Mpc {
            cfg: cfg.clone(),
            model: LinearBicycle::from_config(vehicle),
            fallbacks: 0,
            mode: QpMode::UpdateInPlace,
            cache: None,
            estimator: None,
        }
    }

    /// The adaptive MPC: `prior` as its car, the axle stiffnesses estimated online
    /// ([`super::adaptive`], with `cfg.adaptive_forgetting` and `cfg.adaptive_min_slip`).
    pub fn adaptive(cfg: &MpcConfig, prior: &VehicleConfig) -> Self {
        let mut mpc = Mpc::new(cfg, prior);
        mpc.estimator =
            Some(StiffnessEstimator::new(&mpc.model, cfg.adaptive_forgetting, cfg.adaptive_min_slip));
        mpc
    }

    /// Diagonal of Q.
    fn q_diag(&self) -> [f64; 4] {
        [self.cfg.q_ey, self.cfg.q_ey_rate, self.cfg.q_epsi, self.cfg.q_epsi_rate]
    }

    /// Curvature preview disturbance w_k = max(vx, 1) kappa_k.
    fn disturbance(vx: f64, kappa: &[f64], n: usize) -> DVector<f64> {
        let vx = vx.max(MIN_MODEL_SPEED);
        DVector::from_fn(n, |k, _| vx * kappa.get(k).or(kappa.last()).copied().unwrap_or(0.0))
    }

    /// Build the condensed QP for state `x0`, speed `vx`, curvature preview `kappa`
    /// (kappa_0..kappa_{N-1}; a shorter slice is extended with its last value, an empty one
    /// means a straight), previous command and control period.
    pub fn build_qp(
        &self,
        cond: &Condensed,
        x0: [f64; 4],
        vx: f64,
        kappa: &[f64],
        prev_delta: f64,
        control_dt: f64,
    ) -> Qp {
        let n = self.cfg.horizon;
        let q = self.q_diag();
        let w = Self::disturbance(vx, kappa, n);
        let x0 = DVector::from_column_slice(&x0);
        let free = &cond.phi * x0 + &cond.lambda * w;
        // Qbar Gamma: scale rows.
        let mut qg = cond.gamma.clone();
        for (i, mut row) in qg.row_iter_mut().enumerate() {
            row *= q[i % 4];
        }
        let mut h = cond.gamma.transpose() * &qg;
        let (rd, rr) = (self.cfg.r_delta, self.cfg.r_rate);
        for k in 0..n {
            // r_delta I + r_rate D'D (D'D: 2 on the diagonal but 1 in the last entry, -1 off).
            h[(k, k)] += rd + if k + 1 < n { 2.0 * rr } else { rr };
            if k + 1 < n {
                h[(k, k + 1)] -= rr;
                h[(k + 1, k)] -= rr;
            }
        }
        let mut f = qg.transpose() * &free;
        f[0] -= rr * prev_delta;

        let m = self.cfg.max_steer;
        let r0 = self.cfg.max_steer_rate * control_dt;
        let r = self.cfg.max_steer_rate * self.cfg.step;
        let mut g_rhs = vec![m; 2 * n];
        g_rhs.reserve(2 * n);
        for sign in [1.0, -1.0] {
            g_rhs.push(r0 + sign * prev_delta);
            g_rhs.extend(std::iter::repeat_n(r, n - 1));
        }
        Qp { h, f, free, g_rhs }
    }

    /// Closed-form unconstrained minimiser U* = -H^{-1} f of the same cost.
    pub fn unconstrained(
        &self,
        x0: [f64; 4],
        vx: f64,
        kappa: &[f64],
        prev_delta: f64,
        control_dt: f64,
    ) -> Vec<f64> {
        let cond = self.condensed(vx);
        let qp = self.build_qp(&cond, x0, vx, kappa, prev_delta, control_dt);
        solve_unconstrained(&qp).iter().copied().collect()
    }

    /// The error state x0 = [e_y, e_y', e_psi, e_psi'] of an observation (e_y' = vy + vx
    /// sin e_psi, e_psi' = r - vx kappa_0) and the curvature preview kappa_k at s + k vx h.
    pub fn error_state(&self, obs: &Observation) -> ([f64; 4], Vec<f64>) {
        let st = obs.state;
        let s = obs.projection.s;
        let ds = st.vx.max(MIN_MODEL_SPEED) * self.cfg.step;
        let kappa: Vec<f64> =
            (0..self.cfg.horizon).map(|k| obs.road.sample(s + ds * k as f64).curvature).collect();
        let kappa0 = kappa.first().copied().unwrap_or(0.0);
        let x0 = [obs.projection.e_y, st.vy + st.vx * obs.e_psi.sin(), obs.e_psi, st.r - st.vx * kappa0];
        (x0, kappa)
    }

    /// Phi, Gamma, Lambda at speed vx for the configured horizon and step.
    pub fn condensed(&self, vx: f64) -> Condensed {
        let d = discretise(&error_model(&self.model, vx), self.cfg.step);
        condense(&d, self.cfg.horizon)
    }

    /// One MPC solve: the constrained QP with clarabel (fallback on failure, see module docs).
    pub fn solve(
        &mut self,
        x0: [f64; 4],
        vx: f64,
        kappa: &[f64],
        prev_delta: f64,
        control_dt: f64,
    ) -> MpcSolution {
        let start = Instant::now();
        let n = self.cfg.horizon;
        let cond = self.condensed(vx);
        let qp = self.build_qp(&cond, x0, vx, kappa, prev_delta, control_dt);

        let shortcut = self.cfg.closed_form_shortcut.then(|| solve_unconstrained(&qp));
        let feasible = shortcut.as_ref().is_some_and(|u| {
            u.iter().all(|v| v.is_finite()) && constraint_slack(u.as_slice(), &qp.g_rhs) >= 0.0
        });
        let mut duals = Vec::new();
        let (u, status) = match shortcut {
            Some(u) if feasible => (u.iter().copied().collect(), SolveStatus::ClosedForm),
            u_star => match self.solve_qp(&qp) {
                Some((u, z)) => {
                    duals = z;
                    (u, SolveStatus::Solved)
                }
                None => {
                    self.fallbacks += 1;
                    let u_star = u_star.unwrap_or_else(|| solve_unconstrained(&qp));
                    (self.fallback(u_star, prev_delta, control_dt), SolveStatus::Fallback)
                }
            },
        };
        let uv = DVector::from_column_slice(&u);
        let xs = &qp.free + &cond.gamma * uv;
        let x = (0..n).map(|k| [xs[4 * k], xs[4 * k + 1], xs[4 * k + 2], xs[4 * k + 3]]).collect();
        MpcSolution { u, x, status, micros: start.elapsed().as_secs_f64() * 1e6, duals }
    }

    /// The defined fallback: the unconstrained minimiser with its first move clipped to the
    /// rate window around `prev_delta` and then to +-max_steer (saturation wins when the two
    /// do not intersect). A non-finite first move is replaced by `prev_delta`.
    fn fallback(&self, u_star: DVector<f64>, prev_delta: f64, control_dt: f64) -> Vec<f64> {
        let mut u: Vec<f64> = u_star.iter().copied().collect();
        if let Some(u0) = u.first_mut() {
            let prev = if prev_delta.is_finite() { prev_delta } else { 0.0 };
            let r0 = (self.cfg.max_steer_rate * control_dt).abs();
            let r0 = if r0.is_finite() { r0 } else { 0.0 };
            let m = self.cfg.max_steer.abs();
            let v = if u0.is_finite() { *u0 } else { prev };
            *u0 = v.clamp(prev - r0, prev + r0).clamp(-m, m);
        }
        u
    }

    /// clarabel settings: quiet, presolve off (so data can be updated in place), tight
    /// tolerances (1e-10) and no iterative refinement. On this small dense-P QP refinement
    /// costs about 40 % of the time; the tighter tolerances keep the solution accurate to
    /// about 1e-7 rad without it (measured: 1e-5 rad with the defaults).
    fn settings(&self) -> DefaultSettings<f64> {
        DefaultSettingsBuilder::default()
            .verbose(false)
            .presolve_enable(false)
            .tol_gap_abs(1e-10)
            .tol_gap_rel(1e-10)
            .tol_feas(1e-10)
            .iterative_refinement_enable(false)
            .build()
            .expect("valid clarabel settings")
    }

    /// Solve the QP with clarabel: the solution and the multipliers of G U <= g, `None` unless
    /// the status is `Solved`.
    fn solve_qp(&mut self, qp: &Qp) -> Option<(Vec<f64>, Vec<f64>)> {
        let n = self.cfg.horizon;
        let p_vals = upper_values(&qp.h);
        let q: Vec<f64> = qp.f.iter().map(|v| 2.0 * v).collect();
        if !p_vals.iter().chain(&q).chain(&qp.g_rhs).all(|v| v.is_finite()) {
            return None;
        }
        let reuse = self.mode == QpMode::UpdateInPlace && self.cache.as_ref().is_some_and(|c| c.n == n) && {
            let c = self.cache.as_mut().expect("checked");
            c.solver.update_P(&p_vals).is_ok()
                && c.solver.update_q(&q).is_ok()
                && c.solver.update_b(&qp.g_rhs).is_ok()
        };
        if !reuse {
            let p = upper_csc(n, p_vals);
            let a = constraint_matrix(n);
            let cones = [NonnegativeConeT(4 * n)];
            let solver = DefaultSolver::new(&p, &q, &a, &qp.g_rhs, &cones, self.settings()).ok();
            self.cache = solver.map(|solver| QpCache { n, solver });
        }
        let cache = self.cache.as_mut()?;
        cache.solver.solve();
        let sol = &cache.solver.solution;
        let ok = sol.status == SolverStatus::Solved && sol.x.iter().all(|v| v.is_finite());
        let u = ok.then(|| (sol.x.clone(), sol.z.clone()));
        if self.mode == QpMode::Rebuild {
            self.cache = None;
        }
        u
    }
}

/// min_i (g_i - (G U)_i) for the constraint rows of the QP (4N rows: delta <= m,
/// -delta <= m, then the rate rows (D U)_k <= r_k and -(D U)_k <= r_k, with (D U)_0 = delta_0
/// and g already holding +-prev_delta on row 0 of each rate block): >= 0 iff U is feasible.
pub fn constraint_slack(u: &[f64], g: &[f64]) -> f64 {
    constraint_rows(u).iter().zip(g).map(|(gu, gi)| gi - gu).fold(f64::INFINITY, f64::min)
}

/// G U for the 4N constraint rows (see [`constraint_slack`]).
pub fn constraint_rows(u: &[f64]) -> Vec<f64> {
    let n = u.len();
    let mut rows = vec![0.0; 4 * n];
    for (k, &uk) in u.iter().enumerate() {
        let d = if k == 0 { uk } else { uk - u[k - 1] };
        rows[k] = uk;
        rows[n + k] = -uk;
        rows[2 * n + k] = d;
        rows[3 * n + k] = -d;
    }
    rows
}

/// G' z for multipliers z of the 4N constraint rows: (G' z)_j = z_j - z_{n+j} + (z_{2n+j} -
/// z_{2n+j+1}) - (z_{3n+j} - z_{3n+j+1}), the terms with index j+1 = n absent.
pub fn constraint_adjoint(z: &[f64]) -> Vec<f64> {
    let n = z.len() / 4;
    (0..n)
        .map(|j| {
            let next = |block: usize| if j + 1 < n { z[block * n + j + 1] } else { 0.0 };
            z[j] - z[n + j] + (z[2 * n + j] - next(2)) - (z[3 * n + j] - next(3))
        })
        .collect()
}

/// U* = -H^{-1} f (Cholesky; LU if H is not numerically positive definite).
fn solve_unconstrained(qp: &Qp) -> DVector<f64> {
    let neg_f = -&qp.f;
    if let Some(ch) = qp.h.clone().cholesky() {
        return ch.solve(&neg_f);
    }
    qp.h.clone().lu().solve(&neg_f).unwrap_or_else(|| DVector::zeros(qp.f.len()))
}

/// Upper-triangle values of 2H, column by column (the CSC order of [`upper_csc`]).
fn upper_values(h: &DMatrix<f64>) -> Vec<f64> {
    let n = h.ncols();
    let mut v = Vec::with_capacity(n * (n + 1) / 2);
    for j in 0..n {
        for i in 0..=j {
            v.push(2.0 * h[(i, j)]);
        }
    }
    v
}

/// Dense upper-triangular CSC pattern of an n x n matrix with the given values.
fn upper_csc(n: usize, values: Vec<f64>) -> CscMatrix<f64> {
    let mut colptr = Vec::with_capacity(n + 1);
    let mut rowval = Vec::with_capacity(values.len());
    colptr.push(0);
    for j in 0..n {
        rowval.extend(0..=j);
        colptr.push(rowval.len());
    }
    CscMatrix::new(n, n, colptr, rowval, values)
}

/// G (4N x N): rows [0, N) +delta_k, [N, 2N) -delta_k, [2N, 3N) +(D U)_k, [3N, 4N) -(D U)_k.
fn constraint_matrix(n: usize) -> CscMatrix<f64> {
    let mut colptr = Vec::with_capacity(n + 1);
    let mut rowval = Vec::with_capacity(6 * n);
    let mut nzval = Vec::with_capacity(6 * n);
    colptr.push(0);
    for j in 0..n {
        let mut push = |r: usize, v: f64| {
            rowval.push(r);
            nzval.push(v);
        };
        push(j, 1.0);
        push(n + j, -1.0);
        push(2 * n + j, 1.0);
        if j + 1 < n {
            push(2 * n + j + 1, -1.0);
        }
        push(3 * n + j, -1.0);
        if j + 1 < n {
            push(3 * n + j + 1, 1.0);
        }
        colptr.push(rowval.len());
    }
    CscMatrix::new(4 * n, n, colptr, rowval, nzval)
}

impl Controller for Mpc {
    fn name(&self) -> &str {
        "mpc"
    }

    fn reset(&mut self) {
        self.cache = None;
        if let Some(e) = &mut self.estimator {
            e.reset();
            self.model = e.model();
        }
    }

    fn steer(&mut self, obs: &Observation) -> SteerDecision {
        let st = obs.state;
        if let Some(e) = &mut self.estimator {
            e.observe(st, obs.dt);
            self.model = e.model();
        }
        let n = self.cfg.horizon;
        let s = obs.projection.s;
        let ds = st.vx.max(MIN_MODEL_SPEED) * self.cfg.step;
        let (x0, kappa) = self.error_state(obs);
        let sol = self.solve(x0, st.vx, &kappa, obs.prev_delta_cmd, obs.dt);
        let delta = sol.u.first().copied().unwrap_or(0.0).clamp(-self.cfg.max_steer, self.cfg.max_steer);
        // Preview: the predicted CG position half-way along the horizon.
        let preview = (n > 0).then(|| {
            let k = n / 2;
            let rs = obs.road.sample(s + ds * (k + 1) as f64);
            let e_y = sol.x[k][0];
            [rs.x - e_y * rs.heading.sin(), rs.y + e_y * rs.heading.cos()]
        });
        SteerDecision {
            delta_cmd: delta,
            preview,
            solve: Some(SolveInfo { status: sol.status, micros: sol.micros }),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vehicle::GRAVITY;
    use clarabel::algebra::TriangularMatrixChecks;

    /// The paper's MPC with clarabel at every solve (these tests are of the QP itself; the
    /// shortcut is tested against it in `tests/closed_loop.rs`).
    fn paper_mpc() -> Mpc {
        let mut sc = crate::testing::paper();
        assert!(sc.mpc.closed_form_shortcut, "the shortcut is on by default");
        sc.mpc.closed_form_shortcut = false;
        Mpc::new(&sc.mpc, &sc.vehicle)
    }

    fn rel_err(a: &DMatrix<f64>, b: &DMatrix<f64>) -> f64 {
        (a - b).abs().max() / b.abs().max()
    }

    /// RK4 integration of x' = A x + B1 u + B2 w over `t` with `steps` substeps.
    fn rk4(m: &ErrorModel, x0: Vec4, u: f64, w: f64, t: f64, steps: usize) -> Vec4 {
        let f = |x: &Vec4| m.a * x + m.b1 * u + m.b2 * w;
        let h = t / steps as f64;
        let mut x = x0;
        for _ in 0..steps {
            let k1 = f(&x);
            let k2 = f(&(x + k1 * (h / 2.0)));
            let k3 = f(&(x + k2 * (h / 2.0)));
            let k4 = f(&(x + k3 * h));
            x += (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (h / 6.0);
        }
        x
    }

    #[test]
    fn axle_stiffness_and_understeer() {
        let mpc = paper_mpc();
        let p = mpc.model;
        // Front: 2 * B C mu * m g b / (2 L) with B = 10, C = 1.9, mu = 1.
        let fz_f = 2000.0 * GRAVITY * 1.6 / 6.0;
        assert!((p.cf - 2.0 * 10.0 * 1.9 * fz_f).abs() < 1e-6);
        let fz_r = 2000.0 * GRAVITY * 1.4 / 6.0;
        assert!((p.cr - 2.0 * 12.0 * 1.9 * fz_r).abs() < 1e-6);
        // The paper car is mildly understeering.
        let k = p.understeer_gradient();
        assert!(k > 0.0 && k < 5e-3, "K = {k}");
    }

    #[test]
    fn discretisation_matches_fine_integration() {
        let mpc = paper_mpc();
        for &vx in &[0.3, 5.0, 10.0, 15.0] {
            let m = error_model(&mpc.model, vx);
            let h = mpc.cfg.step;
            let d = discretise(&m, h);
            let steps = 10_000;
            // Ad column by column, Bd1 and Bd2 from zero initial state.
            let mut ad = DMatrix::zeros(4, 4);
            for j in 0..4 {
                let x = rk4(&m, Vec4::ith(j, 1.0), 0.0, 0.0, h, steps);
                ad.set_column(j, &DVector::from_column_slice(x.as_slice()));
            }
            let bd1 = rk4(&m, Vec4::zeros(), 1.0, 0.0, h, steps);
            let bd2 = rk4(&m, Vec4::zeros(), 0.0, 1.0, h, steps);
            let dm = |v: &Mat4| DMatrix::from_column_slice(4, 4, v.as_slice());
            let dv = |v: &Vec4| DMatrix::from_column_slice(4, 1, v.as_slice());
            assert!(rel_err(&dm(&d.ad), &ad) < 1e-9, "Ad at {vx}");
            assert!(rel_err(&dv(&d.bd1), &dv(&bd1)) < 1e-9, "Bd1 at {vx}");
            assert!(rel_err(&dv(&d.bd2), &dv(&bd2)) < 1e-9, "Bd2 at {vx}");

            // Condensed Phi and Gamma against integration over the horizon.
            let n = mpc.cfg.horizon;
            let c = condense(&d, n);
            let mut phi = DMatrix::zeros(4 * n, 4);
            for j in 0..4 {
                let mut x = Vec4::ith(j, 1.0);
                for k in 0..n {
                    x = rk4(&m, x, 0.0, 0.0, h, steps / 10);
                    phi.view_mut((4 * k, j), (4, 1)).copy_from(&x);
                }
            }
            assert!(rel_err(&c.phi, &phi) < 1e-6, "Phi at {vx}");
            // Gamma: unit input at step j (zero-order held), zero elsewhere.
            let mut gamma = DMatrix::zeros(4 * n, n);
            for j in 0..n {
                let mut x = Vec4::zeros();
                for k in 0..n {
                    let u = if k == j { 1.0 } else { 0.0 };
                    x = rk4(&m, x, u, 0.0, h, steps / 10);
                    gamma.view_mut((4 * k, j), (4, 1)).copy_from(&x);
                }
            }
            assert!(rel_err(&c.gamma, &gamma) < 1e-6, "Gamma at {vx}");
            // Lambda: block (k-1, j) is Ad^(k-1-j) Bd2; check one column by recursion.
            let mut x = Vec4::zeros();
            for k in 0..n {
                x = d.ad * x + if k == 0 { d.bd2 } else { Vec4::zeros() };
                let blk = c.lambda.view((4 * k, 0), (4, 1));
                assert!((blk - x).abs().max() <= 1e-12 * x.abs().max().max(1.0));
            }
        }
    }

    #[test]
    fn qp_equals_closed_form_when_constraints_inactive() {
        for mode in [QpMode::UpdateInPlace, QpMode::Rebuild] {
            let mut mpc = paper_mpc();
            mpc.mode = mode;
            let cases: [([f64; 4], f64, f64, f64); 3] = [
                ([0.01, 0.0, 0.002, 0.0], 10.0, 0.001, 0.0),
                ([-0.005, 0.01, -0.001, 0.002], 5.0, -0.001, -0.002),
                ([0.0, 0.0, 0.0, 0.0], 15.0, 0.0005, 0.004),
            ];
            let mut max_diff: f64 = 0.0;
            for (x0, vx, kappa, prev) in cases {
                let kap = vec![kappa; mpc.cfg.horizon];
                let sol = mpc.solve(x0, vx, &kap, prev, 0.02);
                assert_eq!(sol.status, SolveStatus::Solved);
                let u = mpc.unconstrained(x0, vx, &kap, prev, 0.02);
                // Inactive: the closed form satisfies every constraint with margin.
                let util = utilisation(&mpc, &u, prev, 0.02);
                assert!(util < 0.9, "utilisation {util}");
                for (a, b) in sol.u.iter().zip(&u) {
                    max_diff = max_diff.max((a - b).abs());
                }
            }
            eprintln!("{mode:?}: max |U_qp - U*| = {max_diff:e}");
            assert!(max_diff < 1e-6, "{mode:?}: {max_diff}");
            assert_eq!(mpc.fallbacks, 0);
        }
    }

    /// Largest |constraint value| / limit over all constraints.
    fn utilisation(mpc: &Mpc, u: &[f64], prev: f64, control_dt: f64) -> f64 {
        let c = &mpc.cfg;
        let mut util: f64 = 0.0;
        for (k, &d) in u.iter().enumerate() {
            let (prev_k, lim) = if k == 0 {
                (prev, c.max_steer_rate * control_dt)
            } else {
                (u[k - 1], c.max_steer_rate * c.step)
            };
            util = util.max(d.abs() / c.max_steer).max((d - prev_k).abs() / lim);
        }
        util
    }

    fn check_constraints(mpc: &Mpc, u: &[f64], prev: f64, control_dt: f64, tol: f64) -> usize {
        let c = &mpc.cfg;
        let mut active = 0;
        for (k, &d) in u.iter().enumerate() {
            assert!(d.abs() <= c.max_steer + tol, "|delta_{k}| = {d}");
            let (prev_k, lim) = if k == 0 {
                (prev, c.max_steer_rate * control_dt)
            } else {
                (u[k - 1], c.max_steer_rate * c.step)
            };
            assert!((d - prev_k).abs() <= lim + tol, "rate at {k}: {} > {lim}", (d - prev_k).abs());
            if d.abs() > c.max_steer - 1e-6 || (d - prev_k).abs() > lim - 1e-6 {
                active += 1;
            }
        }
        active
    }

    #[test]
    fn constraints_hold_when_saturated() {
        for mode in [QpMode::UpdateInPlace, QpMode::Rebuild] {
            let mut mpc = paper_mpc();
            mpc.mode = mode;
            let n = mpc.cfg.horizon;
            // Large error to the right with a sharp left curve: steering saturates.
            let cases: [([f64; 4], f64, f64, f64); 3] = [
                ([-1.5, 0.0, 0.3, 0.0], 10.0, 1.0 / 15.0, 0.0),
                ([1.8, -0.5, -0.4, 0.2], 15.0, -1.0 / 15.0, 0.55),
                ([-1.0, 0.0, 0.0, 0.0], 3.0, 0.1, -0.6),
            ];
            for (x0, vx, kappa, prev) in cases {
                let sol = mpc.solve(x0, vx, &vec![kappa; n], prev, 0.02);
                assert_eq!(sol.status, SolveStatus::Solved, "{mode:?}");
                let active = check_constraints(&mpc, &sol.u, prev, 0.02, 1e-7);
                assert!(active > 0, "{mode:?}: expected active constraints");
                // The unconstrained optimum would violate them.
                let u = mpc.unconstrained(x0, vx, &vec![kappa; n], prev, 0.02);
                let lim = mpc.cfg.max_steer_rate * 0.02;
                assert!(u.iter().any(|d| d.abs() > mpc.cfg.max_steer) || (u[0] - prev).abs() > lim);
            }
        }
    }

    #[test]
    fn infeasible_previous_command_falls_back() {
        let mut mpc = paper_mpc();
        let n = mpc.cfg.horizon;
        // prev far beyond max_steer + one rate step: no delta_0 satisfies both constraints.
        let sol = mpc.solve([0.0; 4], 10.0, &vec![0.0; n], 1.0, 0.02);
        assert_eq!(sol.status, SolveStatus::Fallback);
        assert_eq!(mpc.fallbacks, 1);
        assert_eq!(sol.u[0], mpc.cfg.max_steer);
        // Ordinary solves afterwards still work (the cached solver is replaced or updated).
        let sol = mpc.solve([0.1, 0.0, 0.0, 0.0], 10.0, &vec![0.0; n], 0.0, 0.02);
        assert_eq!(sol.status, SolveStatus::Solved);
        assert_eq!(mpc.fallbacks, 1);
    }

    #[test]
    fn update_in_place_matches_rebuild() {
        let mut upd = paper_mpc();
        let mut reb = paper_mpc();
        reb.mode = QpMode::Rebuild;
        let n = upd.cfg.horizon;
        let mut max_diff: f64 = 0.0;
        for i in 0..30 {
            let t = i as f64;
            let x0 =
                [0.8 * (0.3 * t).sin(), 0.2 * (0.7 * t).cos(), 0.1 * (0.5 * t).sin(), 0.05 * (0.9 * t).cos()];
            let vx = 2.0 + 0.45 * t;
            let kappa: Vec<f64> = (0..n).map(|k| 0.06 * (0.2 * t + 0.1 * k as f64).sin()).collect();
            let prev = 0.3 * (0.4 * t).sin();
            let a = upd.solve(x0, vx, &kappa, prev, 0.02);
            let b = reb.solve(x0, vx, &kappa, prev, 0.02);
            assert_eq!(a.status, SolveStatus::Solved);
            assert_eq!(b.status, SolveStatus::Solved);
            check_constraints(&upd, &a.u, prev, 0.02, 1e-7);
            let mut d: f64 = 0.0;
            for (p, q) in a.u.iter().zip(&b.u) {
                d = d.max((p - q).abs());
            }
            max_diff = max_diff.max(d);
        }
        eprintln!("update vs rebuild: max diff {max_diff:e}");
        assert!(max_diff < 1e-6, "{max_diff}");
    }

    #[test]
    fn wide_sweep_always_solves_within_constraints() {
        let mut mpc = paper_mpc();
        let n = mpc.cfg.horizon;
        let mut worst: f64 = 0.0;
        for i in 0..200 {
            let t = i as f64;
            let x0 = [
                2.0 * (1.3 * t).sin(),
                1.0 * (0.7 * t).cos(),
                0.5 * (0.37 * t).sin(),
                0.5 * (0.91 * t).cos(),
            ];
            let vx = 0.5 + 24.5 * (0.5 + 0.5 * (0.23 * t).sin());
            let kappa: Vec<f64> = (0..n).map(|k| 0.1 * (0.11 * t + 0.2 * k as f64).sin()).collect();
            let prev = 0.6 * (0.53 * t).sin();
            let dt = if i % 3 == 0 { 0.01 } else { 0.02 };
            let sol = mpc.solve(x0, vx, &kappa, prev, dt);
            assert_eq!(sol.status, SolveStatus::Solved, "case {i}");
            check_constraints(&mpc, &sol.u, prev, dt, 1e-7);
            worst = worst.max(utilisation(&mpc, &sol.u, prev, dt));
        }
        assert!(worst > 0.999, "the sweep should hit constraints");
        assert_eq!(mpc.fallbacks, 0);
    }

    #[test]
    fn steering_signs() {
        let mut mpc = paper_mpc();
        let n = mpc.cfg.horizon;
        // Left of the road on a straight: steer right.
        let sol = mpc.solve([0.3, 0.0, 0.0, 0.0], 10.0, &vec![0.0; n], 0.0, 0.02);
        assert!(sol.u[0] < 0.0, "{}", sol.u[0]);
        // Right of the road: steer left.
        let sol = mpc.solve([-0.3, 0.0, 0.0, 0.0], 10.0, &vec![0.0; n], 0.0, 0.02);
        assert!(sol.u[0] > 0.0, "{}", sol.u[0]);
        // Left curve, zero error: steer left; right curve: steer right.
        let sol = mpc.solve([0.0; 4], 10.0, &vec![1.0 / 30.0; n], 0.0, 0.02);
        assert!(sol.u[0] > 0.0, "{}", sol.u[0]);
        let sol = mpc.solve([0.0; 4], 10.0, &vec![-1.0 / 30.0; n], 0.0, 0.02);
        assert!(sol.u[0] < 0.0, "{}", sol.u[0]);
        // Heading to the left of the road: steer right.
        let sol = mpc.solve([0.0, 0.0, 0.05, 0.0], 10.0, &vec![0.0; n], 0.0, 0.02);
        assert!(sol.u[0] < 0.0, "{}", sol.u[0]);
    }

    /// The model's steady state on a constant curve: e_y' = e_psi' = 0, solve the two
    /// remaining rows of A x + B1 delta + B2 w = 0 for (e_psi, delta).
    fn model_steady_state(p: &LinearBicycle, vx: f64, kappa: f64) -> (f64, f64) {
        let m = error_model(p, vx);
        let w = vx * kappa;
        let lhs = nalgebra::Matrix2::new(m.a[(1, 2)], m.b1[1], m.a[(3, 2)], m.b1[3]);
        let rhs = nalgebra::Vector2::new(-m.b2[1] * w, -m.b2[3] * w);
        let sol = lhs.lu().solve(&rhs).expect("regular");
        (sol[0], sol[1])
    }

    #[test]
    fn steady_state_cornering() {
        let mut mpc = paper_mpc();
        let p = mpc.model;
        let n = mpc.cfg.horizon;
        let l = p.a + p.b;
        let k_us = p.understeer_gradient();
        for &(vx, kappa) in &[(10.0, 1.0 / 30.0), (5.0, 1.0 / 15.0), (15.0, -1.0 / 50.0)] {
            let expected = l * kappa + k_us * vx * vx * kappa;
            let (e_psi, delta_ss) = model_steady_state(&p, vx, kappa);
            // The model's steady state is the bicycle's steady-state steer (exactly).
            assert!((delta_ss - expected).abs() < 1e-9 * expected.abs(), "{delta_ss} vs {expected}");
            // And its sideslip-induced heading error: e_psi = -b kappa + a m vx^2 kappa / (Cr L).
            let e_psi_th = -p.b * kappa + p.a * p.mass * vx * vx * kappa / (p.cr * l);
            assert!((e_psi - e_psi_th).abs() < 1e-9 * e_psi_th.abs().max(1e-3));
            // Discrete model: the steady state is a fixed point.
            let d = discretise(&error_model(&p, vx), mpc.cfg.step);
            let x = Vec4::new(0.0, 0.0, e_psi, 0.0);
            let x1 = d.ad * x + d.bd1 * delta_ss + d.bd2 * (vx * kappa);
            assert!((x1 - x).abs().max() < 1e-10);

            let sol = mpc.solve([0.0, 0.0, e_psi, 0.0], vx, &vec![kappa; n], delta_ss, 0.02);
            let ratio = sol.u[0] / expected;
            eprintln!(
                "vx {vx} kappa {kappa:.4}: delta_0 {:.5} expected {expected:.5} ratio {ratio:.4}",
                sol.u[0]
            );
            assert!((ratio - 1.0).abs() < 0.10, "ratio {ratio}");
        }
    }

    #[test]
    fn constraint_matrix_layout() {
        let n = 5;
        let g = constraint_matrix(n);
        assert!(g.check_format().is_ok());
        let u = [0.1, -0.2, 0.3, 0.05, 0.0];
        let mut gu = vec![0.0; 4 * n];
        for (j, uj) in u.iter().enumerate() {
            for idx in g.colptr[j]..g.colptr[j + 1] {
                gu[g.rowval[idx]] += g.nzval[idx] * uj;
            }
        }
        for k in 0..n {
            let du = if k == 0 { u[0] } else { u[k] - u[k - 1] };
            assert_eq!(gu[k], u[k]);
            assert_eq!(gu[n + k], -u[k]);
            assert!((gu[2 * n + k] - du).abs() < 1e-15);
            assert!((gu[3 * n + k] + du).abs() < 1e-15);
        }
        let p = upper_csc(3, vec![1.0; 6]);
        assert!(p.check_format().is_ok() && p.is_triu());
        // The dense helpers are the same matrix and its transpose: G u, and <G u, z> = <u, G' z>.
        assert_eq!(constraint_rows(&u).iter().zip(&gu).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max), 0.0);
        let z: Vec<f64> = (0..4 * n).map(|i| (i as f64 * 0.37).sin()).collect();
        let lhs: f64 = gu.iter().zip(&z).map(|(a, b)| a * b).sum();
        let rhs: f64 = u.iter().zip(constraint_adjoint(&z)).map(|(a, b)| a * b).sum();
        assert!((lhs - rhs).abs() < 1e-14, "{lhs} vs {rhs}");
    }

    #[test]
    fn predicted_states_follow_the_model() {
        let mut mpc = paper_mpc();
        let n = mpc.cfg.horizon;
        let kappa: Vec<f64> = (0..n).map(|k| 0.01 + 0.001 * k as f64).collect();
        let x0 = [0.3, 0.0, 0.05, 0.0];
        let vx = 10.0;
        let sol = mpc.solve(x0, vx, &kappa, 0.0, 0.02);
        let d = discretise(&error_model(&mpc.model, vx), mpc.cfg.step);
        let mut x = Vec4::from_column_slice(&x0);
        for (k, kap) in kappa.iter().enumerate() {
            x = d.ad * x + d.bd1 * sol.u[k] + d.bd2 * (vx * kap);
            let p = Vec4::from_column_slice(&sol.x[k]);
            assert!((p - x).abs().max() < 1e-9, "step {k}");
        }
    }
}
