//! Hindsight relabelling (paper III, eq. 5): the driven trajectory is taken as the reference
//! path, so every sample is perfect tracking.
//!
//! For step k with pose (X_k, Y_k, psi_k) and arc length s_k along the driven path, the preview
//! point P is the path point at s_k + L (L = lookahead, linear interpolation between logged
//! positions), expressed in the vehicle frame:
//!
//!   x_ref =  cos(psi_k) (P_x - X_k) + sin(psi_k) (P_y - Y_k)
//!   y_ref = -sin(psi_k) (P_x - X_k) + cos(psi_k) (P_y - Y_k)
//!
//! The state is s_k = [x_ref, y_ref, vx, vy, r] and the action a_k = the commanded steering.
//! Steps whose preview point would lie beyond the end of the log are dropped.
//!
//! A kick during the run (see [`lpt_sim::excitation`]) breaks the driven path: the log between
//! two breaks is one path, relabelled on its own, so no preview point spans a jump.

use lpt_sim::vehicle::VehicleState;

/// One logged plant state and the steering command applied there.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LoggedStep {
    pub state: VehicleState,
    pub delta_cmd: f64,
}

/// Express a world point in the vehicle frame of pose (x, y, psi).
pub fn to_vehicle_frame(x: f64, y: f64, psi: f64, px: f64, py: f64) -> [f64; 2] {
    let (s, c) = psi.sin_cos();
    let (dx, dy) = (px - x, py - y);
    [c * dx + s * dy, -s * dx + c * dy]
}

/// Relabel a log into (state, action) pairs with preview distance `lookahead` (m).
pub fn relabel(log: &[LoggedStep], lookahead: f64) -> Vec<([f64; 5], f64)> {
    if log.len() < 2 {
        return Vec::new();
    }
    let mut arc = Vec::with_capacity(log.len());
    arc.push(0.0);
    for w in log.windows(2) {
        let (p, q) = (&w[0].state, &w[1].state);
        let d = ((q.x - p.x).powi(2) + (q.y - p.y).powi(2)).sqrt();
        arc.push(arc.last().copied().unwrap_or(0.0) + d);
    }
    let total = *arc.last().unwrap_or(&0.0);
    let mut out = Vec::with_capacity(log.len());
    let mut j = 0; // segment index, advances monotonically
    for (k, step) in log.iter().enumerate() {
        let target = arc[k] + lookahead;
        if target > total {
            break;
        }
        while j + 1 < arc.len() - 1 && arc[j + 1] < target {
            j += 1;
        }
        let seg = (arc[j + 1] - arc[j]).max(1e-12);
        let u = ((target - arc[j]) / seg).clamp(0.0, 1.0);
        let (p, q, st) = (&log[j].state, &log[j + 1].state, &step.state);
        let px = p.x + u * (q.x - p.x);
        let py = p.y + u * (q.y - p.y);
        let [x_ref, y_ref] = to_vehicle_frame(st.x, st.y, st.psi, px, py);
        out.push(([x_ref, y_ref, st.vx, st.vy, st.r], step.delta_cmd));
    }
    out
}

/// Relabel a log whose path breaks before the rows listed in `breaks` (sorted indices): each
/// unbroken piece is relabelled by [`relabel`] and the pieces are concatenated in order, each
/// sample with the log row it was made at. With no breaks the samples are exactly
/// `relabel(log, lookahead)`, at rows 0, 1, ...
pub fn relabel_segments(log: &[LoggedStep], breaks: &[usize], lookahead: f64) -> Vec<(usize, [f64; 5], f64)> {
    let mut out = Vec::with_capacity(log.len());
    let mut start = 0;
    for &b in breaks.iter().chain(std::iter::once(&log.len())) {
        let b = b.clamp(start, log.len());
        out.extend(
            relabel(&log[start..b], lookahead).into_iter().enumerate().map(|(i, (s, a))| (start + i, s, a)),
        );
        start = b;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A vehicle driving a counter-clockwise circle of radius R, heading tangent, logged every
    /// `ds` metres: the preview point at arc L is at angle theta = L / R on the circle, i.e. in the
    /// vehicle frame x = R sin(theta), y = R (1 - cos(theta)) (chord geometry; the polyline
    /// interpolation error is O(ds^2 / R)).
    #[test]
    fn preview_point_on_a_circle_is_where_geometry_says() {
        let (radius, ds, lookahead) = (20.0, 0.05, 2.0);
        let log: Vec<LoggedStep> = (0..2000)
            .map(|i| {
                let th = i as f64 * ds / radius;
                let state = VehicleState {
                    x: radius * th.sin(),
                    y: radius * (1.0 - th.cos()),
                    psi: th,
                    vx: 10.0,
                    vy: 0.1,
                    r: 0.5,
                    delta: 0.0,
                };
                LoggedStep { state, delta_cmd: 0.15 }
            })
            .collect();
        let samples = relabel(&log, lookahead);
        // Chord-based arc differs from the true arc by O(ds^2/R^2); allow 1 mm.
        let th = lookahead / radius;
        let (ex, ey) = (radius * th.sin(), radius * (1.0 - th.cos()));
        assert!(samples.len() > 1900 && samples.len() < 2000, "{}", samples.len());
        for (state, action) in &samples {
            assert!((state[0] - ex).abs() < 1e-3, "x_ref {} vs {ex}", state[0]);
            assert!((state[1] - ey).abs() < 1e-3, "y_ref {} vs {ey}", state[1]);
            assert_eq!((state[2], state[3], state[4], *action), (10.0, 0.1, 0.5, 0.15));
        }
    }

    #[test]
    fn straight_log_previews_straight_ahead_and_drops_the_tail() {
        let log: Vec<LoggedStep> = (0..100)
            .map(|i| {
                let state = VehicleState { x: i as f64 * 0.1, y: 5.0, vx: 5.0, ..VehicleState::default() };
                LoggedStep { state, delta_cmd: 0.0 }
            })
            .collect();
        let s = relabel(&log, 2.0);
        assert_eq!(s.len(), 80); // steps 0..=79 have a point 2 m ahead within 9.9 m
        for (st, _) in &s {
            assert!((st[0] - 2.0).abs() < 1e-9 && st[1].abs() < 1e-9);
        }
    }

    /// Two straight pieces 1 m apart laterally (a kick between them): relabelled as segments,
    /// every preview point lies straight ahead on its own piece; relabelled as one path, the
    /// samples before the jump would see a point off to the side.
    #[test]
    fn a_break_keeps_previews_on_their_own_piece() {
        let log: Vec<LoggedStep> = (0..200)
            .map(|i| {
                let y = if i < 100 { 0.0 } else { 1.0 };
                let state = VehicleState { x: i as f64 * 0.1, y, vx: 5.0, ..VehicleState::default() };
                LoggedStep { state, delta_cmd: i as f64 }
            })
            .collect();
        let pieces = relabel_segments(&log, &[100], 2.0);
        assert_eq!(pieces.len(), 80 + 80);
        assert!(pieces.iter().all(|(_, st, _)| (st[0] - 2.0).abs() < 1e-9 && st[1].abs() < 1e-9));
        // Actions stay attached to their own rows: 0..=79 and 100..=179.
        let actions: Vec<f64> = pieces.iter().map(|p| p.2).collect();
        assert_eq!(actions[79], 79.0);
        assert_eq!(actions[80], 100.0);
        assert!(pieces.iter().all(|&(row, _, a)| a == row as f64), "each sample names its row");
        let whole: Vec<_> = relabel_segments(&log, &[], 2.0).into_iter().map(|(_, s, a)| (s, a)).collect();
        assert_eq!(whole, relabel(&log, 2.0));
        assert!(relabel(&log, 2.0).iter().any(|(st, _)| st[1].abs() > 0.1));
    }

    #[test]
    fn vehicle_frame_rotation() {
        let p = to_vehicle_frame(1.0, 1.0, std::f64::consts::FRAC_PI_2, 1.0, 3.0);
        assert!((p[0] - 2.0).abs() < 1e-12 && p[1].abs() < 1e-12);
        let q = to_vehicle_frame(0.0, 0.0, 0.0, 0.0, 1.0);
        assert!(q[0].abs() < 1e-12 && (q[1] - 1.0).abs() < 1e-12); // left is +y
    }
}
