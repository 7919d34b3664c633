//! The 3-DOF dual-track plant ("high-fidelity" model).
//!
//! # State and inputs
//! Body states X, Y (CG position in the world), psi (heading, unwrapped), vx, vy (body-frame
//! CG velocity), r (yaw rate), plus the steering actuator's road-wheel angle delta. Inputs are
//! zero-order held: the road-wheel angle command and the total longitudinal force request.
//!
//! # Wheels
//! Index order [`FL`], [`FR`], [`RL`], [`RR`] at body positions (a, +tf/2), (a, -tf/2),
//! (-b, +tr/2), (-b, -tr/2). The front wheels are steered by delta, the rear ones are not.
//! The velocity of wheel i in the body frame is (vx - r y_i, vy + r x_i) and its slip angle is
//! alpha_i = delta_i - atan2(vy_i, max(vx_i, min_slip_speed)) (the low-speed guard keeps the
//! slip bounded when the wheel is nearly at rest). The guard is not a full low-speed model:
//! a car at rest with steered wheels would creep sideways at about min_slip_speed tan(delta);
//! episodes start at their reference speed, well above the guard.
//!
//! # Normal loads (quasi-static)
//! Fz_front = m (g b - ax h) / L, Fz_rear = m (g a + ax h) / L, and per axle a lateral transfer
//! with the roll moment m ay h shared by the roll-stiffness distribution: the front axle's share
//! `phi` (`vehicle.roll_stiffness_front`; by default the static-load share b / L):
//! Fz_fl,fr = Fz_front / 2 -/+ m ay h phi / tf, Fz_rl,rr = Fz_rear / 2 -/+ m ay h (1 - phi) / tr
//! (with the default, (a / L) for the rear), each clamped at 0. To avoid the algebraic loop (the loads depend on the accelerations that
//! depend on the loads) the accelerations used for the transfer are estimates from the current
//! state and input: **ay = vx r** (the steady-state centripetal part of vy' + vx r) and
//! **ax = (force_cmd - resistance) / m** (the requested net longitudinal acceleration).
//!
//! # Tyre forces
//! Lateral: the tyre ([`crate::vehicle::tyre`], linear in the load or load-sensitive) per wheel
//! with its own load. Longitudinal:
//! the request `force_cmd` split over the four wheels in proportion to normal load, each limited
//! by the friction ellipse |Fx_i| <= sqrt((mu(Fz_i) Fz_i)^2 - Fy_i^2) (the lateral force has
//! priority). Wheel-frame forces are rotated by delta_i into the body frame.
//!
//! # Road friction
//! On a road of relative friction f (`road.friction`, a section's `friction`; 1 is the surface
//! the tyre coefficients describe) every tyre curve is scaled by the similarity rule
//! Fy_f(alpha, Fz) = f Fy(alpha f^(k-1), Fz) and the friction ellipse's radius by f: the peak
//! force falls in proportion to f and the cornering stiffness (the slope at zero slip) becomes
//! f^k Ky, with k = `vehicle.friction_slope_exponent` (default 0: the slope is kept and only
//! the grip falls, as Pacejka's lambda_mu scales mu alone; 1: the whole curve shrinks with f, as
//! the linear-in-load tyre's `mu` does). At f = 1 the forces are the same bit for bit.
//!
//! # Equations of motion
//! m (vx' - vy r) = sum Fx - F_res, m (vy' + vx r) = sum Fy, Iz r' = sum (x_i Fy_i - y_i Fx_i)
//! (body-frame forces), X' = vx cos psi - vy sin psi, Y' = vx sin psi + vy cos psi, psi' = r,
//! with F_res = 0.5 rho Cd A vx |vx| + c_rr m g tanh(vx / 0.5).
//!
//! # Steering actuator
//! delta' = clamp((clamp(delta_cmd, +-max_angle) - delta) / time_constant, +-max_rate), and
//! |delta| <= max_angle is enforced after every step.

use super::GRAVITY;
use crate::vehicle::VehicleConfig;

/// Index of the front-left wheel.
pub const FL: usize = 0;
/// Index of the front-right wheel.
pub const FR: usize = 1;
/// Index of the rear-left wheel.
pub const RL: usize = 2;
/// Index of the rear-right wheel.
pub const RR: usize = 3;
/// Wheel names in index order.
pub const WHEEL_NAMES: [&str; 4] = ["FL", "FR", "RL", "RR"];

/// Speed scale of the smooth sign of the rolling resistance, m/s.
const ROLLING_SIGN_SPEED: f64 = 0.5;

/// Plant state in ISO 8855 axes. `delta` is the road-wheel angle after the actuator.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct VehicleState {
    pub x: f64,
    pub y: f64,
    pub psi: f64,
    pub vx: f64,
    pub vy: f64,
    pub r: f64,
    pub delta: f64,
}

impl VehicleState {
    /// `self + h * k`, component-wise (an RK4 stage).
    #[inline]
    fn add_scaled(&self, k: &VehicleState, h: f64) -> VehicleState {
        VehicleState {
            x: self.x + h * k.x,
            y: self.y + h * k.y,
            psi: self.psi + h * k.psi,
            vx: self.vx + h * k.vx,
            vy: self.vy + h * k.vy,
            r: self.r + h * k.r,
            delta: self.delta + h * k.delta,
        }
    }

    /// True if every component is finite.
    pub fn is_finite(&self) -> bool {
        [self.x, self.y, self.psi, self.vx, self.vy, self.r, self.delta].iter().all(|v| v.is_finite())
    }
}

/// Zero-order-held inputs: steering command (road-wheel angle, rad) and total longitudinal
/// force request (N, positive drives).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PlantInput {
    pub delta_cmd: f64,
    pub force_cmd: f64,
}

/// Per-wheel breakdown of the tyre forces at one state and input (index order FL, FR, RL, RR).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct WheelForces {
    /// Normal loads, N (>= 0).
    pub fz: [f64; 4],
    /// Slip angles, rad.
    pub alpha: [f64; 4],
    /// Lateral tyre forces in the wheel frame, N.
    pub fy: [f64; 4],
    /// Longitudinal tyre forces in the wheel frame after the friction ellipse, N.
    pub fx: [f64; 4],
    /// Sum of the tyres' body-frame x forces (resistance not included), N.
    pub sum_fx: f64,
    /// Sum of the tyres' body-frame y forces, N.
    pub sum_fy: f64,
    /// Yaw moment of the tyre forces about the CG, N m.
    pub mz: f64,
}

/// The plant with its parameters.
#[derive(Debug, Clone)]
pub struct Plant {
    pub cfg: VehicleConfig,
    pub min_slip_speed: f64,
    /// The road's relative friction f under the car (module docs, "Road friction").
    friction: f64,
    /// The slip angle's factor f^(k-1) of the similarity rule at [`Plant::friction`].
    slip_scale: f64,
}

impl Plant {
    pub fn new(cfg: &VehicleConfig, min_slip_speed: f64) -> Self {
        Plant { cfg: cfg.clone(), min_slip_speed, friction: 1.0, slip_scale: 1.0 }
    }

    /// The road's relative friction under the car.
    pub fn friction(&self) -> f64 {
        self.friction
    }

    /// Set the road's relative friction under the car (module docs, "Road friction").
    pub fn set_friction(&mut self, f: f64) {
        if f != self.friction {
            self.friction = f;
            self.slip_scale = if f == 1.0 { 1.0 } else { f.powf(self.cfg.friction_slope_exponent() - 1.0) };
        }
    }

    /// Wheelbase L = a + b, m.
    pub fn wheelbase(&self) -> f64 {
        self.cfg.cg_to_front + self.cfg.cg_to_rear
    }

    /// Wheel positions (x_i, y_i) relative to the CG in the body frame, order FL, FR, RL, RR.
    pub fn wheel_positions(&self) -> [(f64, f64); 4] {
        let c = &self.cfg;
        let (a, b) = (c.cg_to_front, c.cg_to_rear);
        let (hf, hr) = (0.5 * c.track_front, 0.5 * c.track_rear);
        [(a, hf), (a, -hf), (-b, hr), (-b, -hr)]
    }

    /// Quasi-static normal loads, N, order FL, FR, RL, RR, for longitudinal acceleration `ax`
    /// and lateral acceleration `ay` (m/s^2). See the module docs for the formulas. Each load
    /// is clamped at 0; at ax = ay = 0 they sum to m g.
    #[inline]
    pub fn normal_loads(&self, ax: f64, ay: f64) -> [f64; 4] {
        let c = &self.cfg;
        let m = c.mass;
        let (a, b, h) = (c.cg_to_front, c.cg_to_rear, c.cg_height);
        let l = a + b;
        let front = m * (GRAVITY * b - ax * h) / l;
        let rear = m * (GRAVITY * a + ax * h) / l;
        let roll = m * ay * h;
        let (front_share, rear_share) = match c.roll_stiffness_front {
            None => (b / l, a / l),
            Some(share) => (share, 1.0 - share),
        };
        let dfront = roll * front_share / c.track_front;
        let drear = roll * rear_share / c.track_rear;
        [
            (0.5 * front - dfront).max(0.0),
            (0.5 * front + dfront).max(0.0),
            (0.5 * rear - drear).max(0.0),
            (0.5 * rear + drear).max(0.0),
        ]
    }

    /// Per-wheel loads, slip angles and forces at state `s` with input `u`.
    pub fn wheel_forces(&self, s: &VehicleState, u: &PlantInput) -> WheelForces {
        self.forces(s, u, self.resistance(s.vx))
    }

    #[inline]
    fn forces(&self, s: &VehicleState, u: &PlantInput, resistance: f64) -> WheelForces {
        let c = &self.cfg;
        let ax = (u.force_cmd - resistance) / c.mass;
        let ay = s.vx * s.r;
        let fz = self.normal_loads(ax, ay);
        let fz_sum = fz[0] + fz[1] + fz[2] + fz[3];
        let pos = self.wheel_positions();
        let (sd, cd) = s.delta.sin_cos();
        let mut out = WheelForces { fz, ..WheelForces::default() };
        for i in 0..4 {
            let front = i < 2;
            let (xi, yi) = pos[i];
            let tyre = if front { &c.tyre_front } else { &c.tyre_rear };
            let vxw = s.vx - s.r * yi;
            let vyw = s.vy + s.r * xi;
            let steer = if front { s.delta } else { 0.0 };
            let alpha = steer - vyw.atan2(vxw.max(self.min_slip_speed));
            let fy = self.friction * tyre.lateral_force(alpha * self.slip_scale, fz[i]);
            let share = if fz_sum > 0.0 { u.force_cmd * (fz[i] / fz_sum) } else { 0.0 };
            let cap = self.friction * tyre.mu(fz[i]) * fz[i];
            let limit = (cap * cap - fy * fy).max(0.0).sqrt();
            let fx = share.clamp(-limit, limit);
            let (fxb, fyb) = if front { (fx * cd - fy * sd, fx * sd + fy * cd) } else { (fx, fy) };
            out.alpha[i] = alpha;
            out.fy[i] = fy;
            out.fx[i] = fx;
            out.sum_fx += fxb;
            out.sum_fy += fyb;
            out.mz += xi * fyb - yi * fxb;
        }
        out
    }

    /// Road-wheel angle rate of the actuator: first-order lag towards the saturated command,
    /// rate limited.
    #[inline]
    pub fn steering_rate(&self, delta: f64, delta_cmd: f64) -> f64 {
        let st = &self.cfg.steering;
        let target = delta_cmd.clamp(-st.max_angle, st.max_angle);
        ((target - delta) / st.time_constant).clamp(-st.max_rate, st.max_rate)
    }

    /// Time derivative of the state.
    #[inline]
    pub fn derivative(&self, s: &VehicleState, u: &PlantInput) -> VehicleState {
        let c = &self.cfg;
        let res = self.resistance(s.vx);
        let w = self.forces(s, u, res);
        let (sp, cp) = s.psi.sin_cos();
        VehicleState {
            x: s.vx * cp - s.vy * sp,
            y: s.vx * sp + s.vy * cp,
            psi: s.r,
            vx: s.vy * s.r + (w.sum_fx - res) / c.mass,
            vy: -s.vx * s.r + w.sum_fy / c.mass,
            r: w.mz / c.yaw_inertia,
            delta: self.steering_rate(s.delta, u.delta_cmd),
        }
    }

    /// Lateral acceleration of the CG, m/s^2: ay = vy' + vx r = sum Fy / m.
    pub fn lateral_acceleration(&self, s: &VehicleState, u: &PlantInput) -> f64 {
        self.wheel_forces(s, u).sum_fy / self.cfg.mass
    }

    /// One RK4 step of length dt (input held constant), then |delta| <= max_angle enforced.
    #[inline]
    pub fn step(&self, s: &mut VehicleState, u: &PlantInput, dt: f64) {
        let k1 = self.derivative(s, u);
        let k2 = self.derivative(&s.add_scaled(&k1, 0.5 * dt), u);
        let k3 = self.derivative(&s.add_scaled(&k2, 0.5 * dt), u);
        let k4 = self.derivative(&s.add_scaled(&k3, dt), u);
        let h = dt / 6.0;
        let comb = |a: f64, b: f64, c: f64, d: f64| h * (a + 2.0 * (b + c) + d);
        s.x += comb(k1.x, k2.x, k3.x, k4.x);
        s.y += comb(k1.y, k2.y, k3.y, k4.y);
        s.psi += comb(k1.psi, k2.psi, k3.psi, k4.psi);
        s.vx += comb(k1.vx, k2.vx, k3.vx, k4.vx);
        s.vy += comb(k1.vy, k2.vy, k3.vy, k4.vy);
        s.r += comb(k1.r, k2.r, k3.r, k4.r);
        s.delta += comb(k1.delta, k2.delta, k3.delta, k4.delta);
        let max = self.cfg.steering.max_angle;
        s.delta = s.delta.clamp(-max, max);
    }

    /// Resistive force at speed vx (drag + rolling), N, positive opposing motion:
    /// 0.5 rho Cd A vx |vx| + c_rr m g tanh(vx / 0.5) (a smooth sign, zero at rest).
    #[inline]
    pub fn resistance(&self, vx: f64) -> f64 {
        let c = &self.cfg;
        0.5 * c.drag_rho_cd_a * vx * vx.abs()
            + c.rolling_resistance * c.mass * GRAVITY * saturating_tanh(vx / ROLLING_SIGN_SPEED)
    }
}

/// `tanh(x)`, with `tanh(x) = +-1` taken as given for `|x| >= 19.5`: there `1 - tanh|x| =
/// 2 / (e^{2|x|} + 1) < 2^-55`, so every faithfully rounded `tanh` returns exactly `+-1` and so
/// does this, without the `expm1` call (the plant's rolling-resistance sign at driving speeds).
#[inline]
fn saturating_tanh(x: f64) -> f64 {
    if x.abs() >= 19.5 { 1.0f64.copysign(x) } else { x.tanh() }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::SimConfig;

    /// The shortcut returns what `tanh` does, bit for bit, on both sides of its threshold.
    #[test]
    fn saturating_tanh_is_tanh() {
        for k in 0..=200_000 {
            let x = k as f64 * 2e-4; // 0 ..= 40
            for x in [x, -x] {
                assert_eq!(saturating_tanh(x).to_bits(), x.tanh().to_bits(), "x = {x}");
            }
        }
        for x in [19.5, 19.499_999_999, 1e300, f64::INFINITY, f64::NEG_INFINITY] {
            assert_eq!(saturating_tanh(x).to_bits(), x.tanh().to_bits(), "x = {x}");
        }
        assert!(saturating_tanh(f64::NAN).is_nan());
    }
    use crate::vehicle::bicycle::LinearBicycle;
    use crate::vehicle::speed::SpeedController;

    fn paper_plant() -> (SimConfig, Plant) {
        let sc = crate::testing::paper();
        let p = Plant::new(&sc.vehicle, sc.simulation.min_slip_speed);
        (sc, p)
    }

    /// Drives from straight at `v0` with the speed controller holding `v_ref` and a constant
    /// steering command; returns the final state and the peak |ay| seen at the RK4 steps.
    fn drive(sc: &SimConfig, v0: f64, v_ref: f64, delta_cmd: f64, duration: f64) -> (VehicleState, f64) {
        drive_on(sc, 1.0, v0, v_ref, delta_cmd, duration)
    }

    /// [`drive`] on a road of relative friction `f`.
    fn drive_on(
        sc: &SimConfig,
        f: f64,
        v0: f64,
        v_ref: f64,
        delta_cmd: f64,
        duration: f64,
    ) -> (VehicleState, f64) {
        let mut p = Plant::new(&sc.vehicle, sc.simulation.min_slip_speed);
        p.set_friction(f);
        let mut spd = SpeedController::new(&sc.speed_control);
        let dt = sc.simulation.dt;
        let cp = sc.simulation.control_period;
        let n = (cp / dt).round() as usize;
        let periods = (duration / cp).round() as usize;
        let mut s = VehicleState { vx: v0, ..VehicleState::default() };
        let mut peak = 0.0_f64;
        for _ in 0..periods {
            let force = spd.force(v_ref, s.vx, cp, p.cfg.mass, p.resistance(s.vx));
            let u = PlantInput { delta_cmd, force_cmd: force };
            for _ in 0..n {
                p.step(&mut s, &u, dt);
                peak = peak.max(p.lateral_acceleration(&s, &u).abs());
            }
        }
        (s, peak)
    }

    #[test]
    fn static_loads_sum_to_weight() {
        let (sc, p) = paper_plant();
        let w = p.wheel_forces(&VehicleState::default(), &PlantInput::default());
        let sum: f64 = w.fz.iter().sum();
        let mg = sc.vehicle.mass * GRAVITY;
        assert!((sum - mg).abs() < 1e-9 * mg, "sum {sum} vs m g {mg}");
        // Static front/rear split b/L and a/L, left = right.
        let l = p.wheelbase();
        assert!((w.fz[FL] - mg * sc.vehicle.cg_to_rear / (2.0 * l)).abs() < 1e-9);
        assert!((w.fz[RR] - mg * sc.vehicle.cg_to_front / (2.0 * l)).abs() < 1e-9);
        assert_eq!(w.fz[FL], w.fz[FR]);
        assert_eq!(w.fz[RL], w.fz[RR]);
        // Load transfer conserves the total as long as no wheel lifts.
        let moved = p.normal_loads(2.0, -4.0);
        assert!((moved.iter().sum::<f64>() - mg).abs() < 1e-9 * mg);
    }

    #[test]
    fn left_turn_moves_load_to_the_right_wheels() {
        let (_, p) = paper_plant();
        // Left turn: r > 0, ay = vx r > 0.
        let s = VehicleState { vx: 10.0, r: 0.5, delta: 0.1, ..VehicleState::default() };
        let u = PlantInput { delta_cmd: 0.1, force_cmd: p.resistance(10.0) };
        let w = p.wheel_forces(&s, &u);
        assert!(w.fz[FR] > w.fz[FL], "front: {:?}", w.fz);
        assert!(w.fz[RR] > w.fz[RL], "rear: {:?}", w.fz);
        // Braking moves load forward.
        let braking = p.normal_loads(-5.0, 0.0);
        let static_ = p.normal_loads(0.0, 0.0);
        assert!(braking[FL] > static_[FL] && braking[RL] < static_[RL]);
    }

    #[test]
    fn positive_steer_gives_positive_yaw_rate_and_force() {
        let (_, p) = paper_plant();
        let s = VehicleState { vx: 10.0, delta: 0.05, ..VehicleState::default() };
        let u = PlantInput { delta_cmd: 0.05, force_cmd: 0.0 };
        let d = p.derivative(&s, &u);
        assert!(d.r > 0.0 && d.vy > 0.0, "{d:?}");
        let w = p.wheel_forces(&s, &u);
        assert!(w.alpha[FL] > 0.0 && w.fy[FL] > 0.0);
        assert_eq!(w.alpha[RL], 0.0);
    }

    #[test]
    fn steady_state_yaw_rate_matches_linear_bicycle() {
        let (sc, _) = paper_plant();
        let bike = LinearBicycle::from_config(&sc.vehicle);
        let (v, delta) = (10.0, 0.02);
        let (s, _) = drive(&sc, v, v, delta, 10.0);
        let ay = s.vx * s.r;
        assert!(ay.abs() < 1.0, "lateral acceleration {ay} too large for a linear test");
        let theory = bike.steady_state_yaw_rate(s.vx, delta);
        let ratio = s.r / theory;
        println!(
            "yaw rate: plant {:.6} rad/s, bicycle {:.6} rad/s, ratio {ratio:.5} (vx {:.4}, ay {ay:.4})",
            s.r, theory, s.vx
        );
        assert!((ratio - 1.0).abs() < 0.05, "ratio {ratio}");
    }

    #[test]
    fn left_and_right_steps_are_mirror_images() {
        let (sc, _) = paper_plant();
        let (l, _) = drive(&sc, 12.0, 12.0, 0.08, 5.0);
        let (r, _) = drive(&sc, 12.0, 12.0, -0.08, 5.0);
        let close = |a: f64, b: f64, what: &str| {
            let scale = a.abs().max(b.abs()).max(1e-12);
            assert!((a - b).abs() <= 1e-9 * scale, "{what}: {a} vs {b}");
        };
        close(l.x, r.x, "x");
        close(l.vx, r.vx, "vx");
        close(l.y, -r.y, "y");
        close(l.psi, -r.psi, "psi");
        close(l.vy, -r.vy, "vy");
        close(l.r, -r.r, "r");
        close(l.delta, -r.delta, "delta");
        assert!(l.r > 0.1 && l.y > 1.0, "the left step must turn left: {l:?}");
    }

    /// The similarity rule: on friction f the axle curve is f Fy(alpha f^(k-1)); its slope at
    /// zero slip is f^k Ky and its peak f times the peak, for k = 0, 0.5 and 1, on both tyre
    /// models. At f = 1 the forces are the very same numbers.
    #[test]
    fn road_friction_scales_the_peak_and_the_slope_as_documented() {
        let sc = crate::testing::paper();
        let fz = 4000.0;
        for tyre in
            [sc.vehicle.tyre_front.clone(), crate::vehicle::presets::paper_load_sensitive().tyre_front]
        {
            let ky = tyre.cornering_stiffness(fz);
            let peak = |g: &dyn Fn(f64) -> f64| (1..=600).map(|i| g(i as f64 * 1e-3)).fold(0.0_f64, f64::max);
            let peak1 = peak(&|a| tyre.lateral_force(a, fz));
            for k in [0.0, 0.5, 1.0] {
                for f in [0.5, 0.8, 1.3] {
                    let car = VehicleConfig {
                        tyre_front: tyre.clone(),
                        friction_slope_exponent: Some(k),
                        ..sc.vehicle.clone()
                    };
                    let mut p = Plant::new(&car, 1.0);
                    p.set_friction(f);
                    let fy = |a: f64| p.friction * tyre.lateral_force(a * p.slip_scale, fz);
                    let h = 1e-6;
                    let slope = (fy(h) - fy(-h)) / (2.0 * h);
                    let want = f.powf(k) * ky;
                    assert!((slope - want).abs() <= 1e-6 * want, "k {k} f {f}: slope {slope} vs {want}");
                    let pk = peak(&fy);
                    assert!(
                        (pk - f * peak1).abs() <= 2e-3 * f * peak1,
                        "k {k} f {f}: peak {pk} vs {}",
                        f * peak1
                    );
                    // Through the plant's own wheel forces: a pure side-slip state.
                    let s = VehicleState { vx: 10.0, vy: -0.2, ..VehicleState::default() };
                    let u = PlantInput { delta_cmd: 0.0, force_cmd: 0.0 };
                    let w = p.wheel_forces(&s, &u);
                    let alpha = w.alpha[FL];
                    let direct = f * tyre.lateral_force(alpha * f.powf(k - 1.0), w.fz[FL]);
                    assert!((w.fy[FL] - direct).abs() <= 1e-9 * direct.abs(), "{} vs {direct}", w.fy[FL]);
                }
            }
            let mut p = Plant::new(&sc.vehicle, 1.0);
            let s = VehicleState { vx: 12.0, vy: 0.3, r: 0.2, delta: 0.05, ..VehicleState::default() };
            let u = PlantInput { delta_cmd: 0.05, force_cmd: 800.0 };
            let before = p.derivative(&s, &u);
            p.set_friction(0.7);
            p.set_friction(1.0);
            assert_eq!(before, p.derivative(&s, &u), "f = 1 again must give the same bits");
        }
    }

    /// Circling with a large steer on friction 0.6 saturates near 0.6 mu g, like the full-
    /// friction test below.
    #[test]
    fn lateral_acceleration_saturates_near_the_roads_friction() {
        let (sc, _) = paper_plant();
        let mu_g = sc.vehicle.grip_limit();
        let (_, full) = drive(&sc, 15.0, 15.0, 0.3, 5.0);
        let (_, wet) = drive_on(&sc, 0.6, 15.0, 15.0, 0.3, 5.0);
        let ratio = wet / (0.6 * mu_g);
        assert!((0.8..=1.05).contains(&ratio), "peak ay / (0.6 mu g) = {ratio}");
        assert!((wet / full - 0.6).abs() < 0.05, "wet {wet} against full {full}");
    }

    #[test]
    fn lateral_acceleration_saturates_near_mu_g() {
        let (sc, _) = paper_plant();
        let (s, peak) = drive(&sc, 15.0, 15.0, 0.3, 5.0);
        let mu_g = sc.vehicle.grip_limit();
        let ratio = peak / mu_g;
        println!("peak |ay| {peak:.4} m/s^2 = {ratio:.4} mu g (final vx {:.3})", s.vx);
        assert!(s.is_finite());
        assert!((0.8..=1.05).contains(&ratio), "peak ay / (mu g) = {ratio}");
    }

    #[test]
    fn straight_driving_stays_straight_and_reaches_reference_speed() {
        let (sc, _) = paper_plant();
        let (s, peak) = drive(&sc, 5.0, 10.0, 0.0, 20.0);
        println!("straight: vx {:.5} after 20 s", s.vx);
        assert!((s.vx - 10.0).abs() < 0.05, "vx {}", s.vx);
        assert_eq!(s.vy, 0.0);
        assert_eq!(s.r, 0.0);
        assert_eq!(s.y, 0.0);
        assert_eq!(peak, 0.0);
        assert!(s.x > 150.0);
    }

    #[test]
    fn actuator_rate_limit_saturation_and_steady_state() {
        let (sc, p) = paper_plant();
        let st = &sc.vehicle.steering;
        let dt = sc.simulation.dt;
        let u = PlantInput {
            delta_cmd: 2.0, // beyond max_angle
            force_cmd: 0.0,
        };
        // The actuator's state does not depend on the body states.
        let mut s = VehicleState::default();
        let mut prev = s.delta;
        for _ in 0..(3.0 / dt) as usize {
            p.step(&mut s, &u, dt);
            let rate = (s.delta - prev) / dt;
            assert!(rate <= st.max_rate * (1.0 + 1e-9), "rate {rate}");
            assert!(s.delta <= st.max_angle, "delta {}", s.delta);
            prev = s.delta;
        }
        assert!((s.delta - st.max_angle).abs() < 1e-6, "saturates at {}", s.delta);
        // Early on the rate limit is active: after 0.1 s delta = max_rate * 0.1.
        let mut s = VehicleState::default();
        for _ in 0..(0.1 / dt).round() as usize {
            p.step(&mut s, &u, dt);
        }
        assert!((s.delta - st.max_rate * 0.1).abs() < 1e-9, "delta {}", s.delta);
        // A small command inside the limits is reached exactly.
        let u = PlantInput { delta_cmd: -0.01, force_cmd: 0.0 };
        let mut s = VehicleState::default();
        for _ in 0..(1.0 / dt) as usize {
            p.step(&mut s, &u, dt);
        }
        assert!((s.delta + 0.01).abs() < 1e-9, "delta {}", s.delta);
    }

    #[test]
    fn resistance_opposes_motion_and_vanishes_at_rest() {
        let (_, p) = paper_plant();
        assert_eq!(p.resistance(0.0), 0.0);
        assert!(p.resistance(10.0) > 0.0);
        assert_eq!(p.resistance(-10.0), -p.resistance(10.0));
        let drag = 0.5 * p.cfg.drag_rho_cd_a * 100.0;
        let roll = p.cfg.rolling_resistance * p.cfg.mass * GRAVITY;
        assert!((p.resistance(10.0) - drag - roll).abs() < 1e-6 * roll);
    }

    #[test]
    fn friction_ellipse_limits_drive_force() {
        let (_, p) = paper_plant();
        let s = VehicleState { vx: 10.0, delta: 0.3, ..VehicleState::default() };
        let u = PlantInput { delta_cmd: 0.3, force_cmd: 30_000.0 };
        let w = p.wheel_forces(&s, &u);
        for i in 0..4 {
            let mu = if i < 2 { p.cfg.tyre_front.mu(w.fz[i]) } else { p.cfg.tyre_rear.mu(w.fz[i]) };
            let total = w.fx[i].hypot(w.fy[i]);
            assert!(total <= mu * w.fz[i] * (1.0 + 1e-9), "wheel {i}: {total} > mu Fz");
        }
        assert!(w.fx.iter().sum::<f64>() < 30_000.0);
    }
}
