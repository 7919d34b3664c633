//! Named cars (vehicle presets, `vehicle = "name"` in a scenario): the paper's car and the three
//! passenger-car parameter sets of the CommonRoad vehicle models (Althoff et al., "CommonRoad:
//! Vehicle Models", `parameters_vehicle1..3`; values from the DOT vehicle dynamics database,
//! in US units there, converted here with CommonRoad's own factors).
//!
//! What carries over from a CommonRoad set: total mass `m`, yaw inertia `I_z` (CommonRoad's
//! sprung-mass value), axle distances `a`, `b`, CG height `h_cg`, track widths `T_f`, `T_r`,
//! the steering limits (`steering.max`, `steering.v_max`) and the lateral tyre. CommonRoad's
//! tyre is the Pacejka MF 5.2 lateral formula with all scaling factors 1 and camber 0 (its
//! `tire_model.formula_lateral`): `F_y = D sin(C atan(B a - E (B a - atan(B a))))` with
//! `C = p_cy1`, `D = p_dy1 F_z`, `E = p_ey1` and `B = K_y / (C D)`, `K_y = |p_ky1| F_z` (the
//! sign is CommonRoad's axis convention). At zero camber the shifts `S_hy`, `S_vy` vanish, so
//! this *is* our tyre ([`super::tyre`]) with `b = |p_ky1| / (p_cy1 p_dy1)`, `c = p_cy1`,
//! `e = p_ey1`, `mu = p_dy1`, front and rear alike (the sets share one tyre). Not in a
//! CommonRoad set, and taken from the paper's car: aerodynamic drag, rolling resistance and the
//! steering lag's time constant.

use crate::vehicle::{LinearLoadTyre, SteeringConfig, TyreConfig, VehicleConfig};

/// CommonRoad's mass factor: `[lb s^2 / ft]` to kg.
const LB_SEC2_PER_FT: f64 = 4.4482216152605 / 0.3048;
/// CommonRoad's inertia factor: `[lb ft s^2]` to kg m^2.
const LB_FT_SEC2: f64 = 4.4482216152605 * 0.3048;
/// Feet to metres.
const FT: f64 = 0.3048;

/// The names of the presets, with one line each, in the order `lpt` lists them.
pub const PRESETS: [(&str, &str); 5] = [
    (
        "paper",
        "the paper's car on the linear-in-load tyres of the earlier results: 2000 kg, a = 1.4 m, b = 1.6 m",
    ),
    (
        "paper-load-sensitive",
        "the paper's car as scenarios/paper.toml writes it: the same on load-sensitive magic-formula tyres",
    ),
    ("commonroad-ford-escort", "CommonRoad vehicle 1, Ford Escort: 1226 kg, a = 0.88 m, b = 1.51 m"),
    ("commonroad-bmw-320i", "CommonRoad vehicle 2, BMW 320i: 1093 kg, a = 1.16 m, b = 1.42 m"),
    ("commonroad-vw-vanagon", "CommonRoad vehicle 3, VW Vanagon: 1479 kg, a = 1.15 m, b = 1.32 m"),
];

/// CommonRoad's lateral tyre (all three sets): p_cy1, p_dy1, p_ey1, p_ky1.
const COMMONROAD_TYRE: [f64; 4] = [1.3507, 1.0489, -0.0074722, -21.92];

/// The paper's car, as `scenarios/paper.toml` writes it.
pub fn paper() -> VehicleConfig {
    VehicleConfig {
        mass: 2000.0,
        yaw_inertia: 4000.0,
        cg_to_front: 1.4,
        cg_to_rear: 1.6,
        cg_height: 0.35,
        track_front: 1.4,
        track_rear: 1.4,
        drag_rho_cd_a: 0.8,
        rolling_resistance: 0.015,
        tyre_front: TyreConfig::LinearLoad(LinearLoadTyre { b: 10.0, c: 1.9, e: 0.97, mu: 1.0 }),
        tyre_rear: TyreConfig::LinearLoad(LinearLoadTyre { b: 12.0, c: 1.9, e: 0.97, mu: 1.0 }),
        steering: SteeringConfig { time_constant: 0.05, max_rate: 0.8, max_angle: 0.6 },
        roll_stiffness_front: None,
        friction_slope_exponent: None,
        preset: None,
    }
}

/// The paper's car on the load-sensitive twins of its tyres
/// ([`LinearLoadTyre::load_sensitive_at`] the static wheel loads), as `scenarios/paper.toml`
/// writes it.
pub fn paper_load_sensitive() -> VehicleConfig {
    let car = paper();
    let l = car.cg_to_front + car.cg_to_rear;
    let static_load = |to_other_axle: f64| car.mass * super::GRAVITY * to_other_axle / (2.0 * l);
    let twin = |t: &TyreConfig, fz: f64| match t {
        TyreConfig::LinearLoad(t) => TyreConfig::MagicFormula(crate::vehicle::MagicFormulaTyre {
            source: None,
            ..t.load_sensitive_at(fz)
        }),
        other => other.clone(),
    };
    VehicleConfig {
        tyre_front: twin(&car.tyre_front, static_load(car.cg_to_rear)),
        tyre_rear: twin(&car.tyre_rear, static_load(car.cg_to_front)),
        ..car
    }
}

/// Our tyre from CommonRoad's MF 5.2 lateral coefficients (module documentation).
pub fn commonroad_tyre([p_cy1, p_dy1, p_ey1, p_ky1]: [f64; 4]) -> TyreConfig {
    TyreConfig::LinearLoad(LinearLoadTyre { b: p_ky1.abs() / (p_cy1 * p_dy1), c: p_cy1, e: p_ey1, mu: p_dy1 })
}

/// A CommonRoad set in its own units: mass `[lb s^2/ft]`, `I_z [lb ft s^2]`, `a`, `b`, `h_cg`,
/// `T_f`, `T_r` in ft, and the steering limit (rad) and rate (rad/s).
struct CommonRoadSet {
    mass: f64,
    i_z: f64,
    a: f64,
    b: f64,
    h_cg: f64,
    t_f: f64,
    t_r: f64,
    steer_max: f64,
    steer_rate: f64,
}

impl CommonRoadSet {
    fn vehicle(&self) -> VehicleConfig {
        let tyre = commonroad_tyre(COMMONROAD_TYRE);
        let paper = paper();
        VehicleConfig {
            mass: self.mass * LB_SEC2_PER_FT,
            yaw_inertia: self.i_z * LB_FT_SEC2,
            cg_to_front: self.a * FT,
            cg_to_rear: self.b * FT,
            cg_height: self.h_cg * FT,
            track_front: self.t_f * FT,
            track_rear: self.t_r * FT,
            tyre_front: tyre.clone(),
            tyre_rear: tyre,
            steering: SteeringConfig {
                max_rate: self.steer_rate,
                max_angle: self.steer_max,
                ..paper.steering
            },
            ..paper
        }
    }
}

/// The preset called `name`, with `preset` set to it; `None` for an unknown name.
pub fn preset(name: &str) -> Option<VehicleConfig> {
    let set = |mass, i_z, a, b, h_cg, t_f, t_r, steer_max| CommonRoadSet {
        mass,
        i_z,
        a,
        b,
        h_cg,
        t_f,
        t_r,
        steer_max,
        steer_rate: 0.4,
    };
    let mut v = match name {
        "paper" => paper(),
        "paper-load-sensitive" => paper_load_sensitive(),
        "commonroad-ford-escort" => set(84.0, 1135.0, 2.9, 4.95, 1.83, 4.56, 4.67, 0.910).vehicle(),
        "commonroad-bmw-320i" => {
            set(74.91452, 1321.416, 3.793293, 4.667707, 1.886053, 4.55, 4.475, 1.066).vehicle()
        }
        "commonroad-vw-vanagon" => {
            set(101.3367, 1824.078, 3.775563, 4.334437, 2.453467, 5.165, 5.065, 1.023).vehicle()
        }
        _ => return None,
    };
    v.preset = Some(name.to_string());
    Some(v)
}

/// `"a, b, c"`: the preset names, for error messages.
pub fn names() -> String {
    PRESETS.iter().map(|(n, _)| *n).collect::<Vec<_>>().join(", ")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_listed_preset_exists_and_validates() {
        for (name, _) in PRESETS {
            let mut s = crate::testing::paper();
            s.vehicle = preset(name).unwrap();
            let mut c = lpt_base::settings::Checker::default();
            s.check(&mut c);
            c.done().unwrap_or_else(|e| panic!("{name}: {e:?}"));
            assert_eq!(s.vehicle.preset.as_deref(), Some(name));
        }
        assert!(preset("tesla").is_none());
    }

    #[test]
    fn the_paper_preset_is_the_paper_scenario_car() {
        let mut v = preset("paper-load-sensitive").unwrap();
        v.preset = None;
        let shipped = crate::testing::paper().vehicle;
        let close = |a: &TyreConfig, b: &TyreConfig| match (a, b) {
            (TyreConfig::MagicFormula(a), TyreConfig::MagicFormula(b)) => {
                let rel = |x: f64, y: f64| (x - y).abs() <= 1e-12 * y.abs();
                rel(a.fz0, b.fz0) && rel(a.pky1, b.pky1) && rel(a.pdy2, b.pdy2) && a.pky2 == b.pky2
            }
            _ => false,
        };
        assert!(
            close(&v.tyre_front, &shipped.tyre_front) && close(&v.tyre_rear, &shipped.tyre_rear),
            "{v:?}"
        );
        let linear = preset("paper").unwrap();
        let same_car = VehicleConfig {
            tyre_front: linear.tyre_front.clone(),
            tyre_rear: linear.tyre_rear.clone(),
            ..shipped
        };
        assert_eq!(
            VehicleConfig { preset: None, ..linear },
            same_car,
            "paper is the same car on the linear tyres"
        );
    }

    /// The BMW 320i against CommonRoad's converted values (`parameters_vehicle2`, SI).
    #[test]
    fn commonroad_bmw_carries_its_si_values() {
        let v = preset("commonroad-bmw-320i").unwrap();
        let close = |a: f64, b: f64, tol: f64| assert!((a - b).abs() < tol, "{a} vs {b}");
        close(v.mass, 1093.295, 0.01);
        close(v.yaw_inertia, 1791.600, 0.01);
        close(v.cg_to_front, 1.156196, 1e-5);
        close(v.cg_to_rear, 1.422717, 1e-5);
        close(v.cg_height, 0.574869, 1e-5);
        close(v.track_front, 1.38684, 1e-5);
        close(v.steering.max_angle, 1.066, 1e-12);
    }

    /// The mapped tyre reproduces CommonRoad's `formula_lateral` (camber 0) at several slips
    /// and loads, and its slope at zero is `|p_ky1| F_z`.
    #[test]
    fn mapped_tyre_matches_commonroads_formula() {
        let [p_cy1, p_dy1, p_ey1, p_ky1] = COMMONROAD_TYRE;
        let tyre = commonroad_tyre(COMMONROAD_TYRE);
        for fz in [1500.0, 3000.0, 5000.0] {
            for alpha in [-0.3, -0.05, 0.01, 0.08, 0.2, 0.5] {
                let (c, d, e) = (p_cy1, p_dy1 * fz, p_ey1);
                let b = p_ky1.abs() * fz / (c * d);
                let x: f64 = b * alpha;
                let commonroad = d * (c * (x - e * (x - x.atan())).atan()).sin();
                let ours = tyre.lateral_force(alpha, fz);
                assert!((ours - commonroad).abs() < 1e-9 * fz, "Fz {fz} a {alpha}: {ours} vs {commonroad}");
            }
            let k = tyre.cornering_stiffness(fz);
            assert!((k - p_ky1.abs() * fz).abs() < 1e-9 * fz);
        }
    }
}
