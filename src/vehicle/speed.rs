//! PI speed controller. (Skeleton.)

use crate::scenario::SpeedControlConfig;

/// PI speed controller: a = kp (v_ref - v) + ki int (v_ref - v) dt, clamped, with
/// anti-windup; force = m a + resistance feed-forward.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SpeedController {
    pub cfg: SpeedControlConfig,
    pub integral: f64,
}

impl SpeedController {
    pub fn new(cfg: &SpeedControlConfig) -> Self {
        SpeedController {
            cfg: cfg.clone(),
            integral: 0.0,
        }
    }

    /// Longitudinal force request, N, for one control period `dt`.
    pub fn force(&mut self, v_ref: f64, vx: f64, dt: f64, mass: f64, resistance: f64) -> f64 {
        let _ = (v_ref, vx, dt, mass, resistance);
        todo!()
    }
}
