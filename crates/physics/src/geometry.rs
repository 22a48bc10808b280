//! Plane geometry of a model held by cables: the pose of the floating body (surge,
//! sway, yaw), where each cable leaves the basin (its winch) and where it is made
//! fast on the body (its fairlead). The platform simulation and the force allocation
//! of the outer loop both take their cable directions from here.

use crate::error::{finite, PhysicsError};
use serde::{Deserialize, Serialize};

/// Pose of the body in the basin frame: surge `x` [m], sway `y` [m], yaw `psi` [rad].
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Pose {
    /// Surge [m].
    pub x: f64,
    /// Sway [m].
    pub y: f64,
    /// Yaw [rad], positive counter-clockwise seen from above.
    pub psi: f64,
}

impl Pose {
    /// A point given in the body frame, in the basin frame [m].
    pub fn to_basin(&self, p: [f64; 2]) -> [f64; 2] {
        let (s, c) = self.psi.sin_cos();
        [self.x + c * p[0] - s * p[1], self.y + s * p[0] + c * p[1]]
    }
}

/// The body's pose and its velocity (surge, sway speed [m/s], yaw rate [rad/s]):
/// what a motion-capture system measures.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Motion {
    /// Pose.
    pub pose: Pose,
    /// Velocity in the basin frame.
    pub vel: [f64; 3],
}

/// One cable: its winch's fixed point in the basin and its fairlead on the body.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CableGeometry {
    /// Where the cable leaves the winch, basin frame [m].
    pub anchor: [f64; 2],
    /// Where the cable is made fast, body frame [m].
    pub fairlead: [f64; 2],
}

impl CableGeometry {
    /// Checks that every coordinate is finite.
    pub fn validate(&self) -> Result<(), PhysicsError> {
        for v in self.anchor.iter().chain(&self.fairlead) {
            finite("cable.geometry", *v)?;
        }
        Ok(())
    }

    /// Cable span from winch to fairlead [m] and the unit vector along it from the
    /// fairlead towards the winch (the direction a tension pulls the body).
    pub fn span(&self, pose: &Pose) -> (f64, [f64; 2]) {
        let p = pose.to_basin(self.fairlead);
        let d = [self.anchor[0] - p[0], self.anchor[1] - p[1]];
        let l = d[0].hypot(d[1]);
        if l > 0.0 {
            (l, [d[0] / l, d[1] / l])
        } else {
            (0.0, [0.0, 0.0])
        }
    }

    /// The generalised force (surge, sway, yaw) on the body per newton of tension:
    /// the column of the allocation matrix, `[u; (R·r) × u]`.
    pub fn wrench_per_newton(&self, pose: &Pose) -> [f64; 3] {
        let (_, u) = self.span(pose);
        let (s, c) = pose.psi.sin_cos();
        let r = [
            c * self.fairlead[0] - s * self.fairlead[1],
            s * self.fairlead[0] + c * self.fairlead[1],
        ];
        [u[0], u[1], r[0] * u[1] - r[1] * u[0]]
    }

    /// The rate at which the cable span grows when the body moves with `vel`
    /// (surge, sway speed [m/s] and yaw rate [rad/s]) [m/s].
    pub fn span_rate(&self, pose: &Pose, vel: [f64; 3]) -> f64 {
        // the span shortens as the fairlead moves towards the winch
        let a = self.wrench_per_newton(pose);
        -(a[0] * vel[0] + a[1] * vel[1] + a[2] * vel[2])
    }
}

/// The allocation matrix: column `i` is the wrench of a unit tension in cable `i`.
pub fn allocation_matrix(pose: &Pose, cables: &[CableGeometry]) -> Vec<[f64; 3]> {
    cables.iter().map(|c| c.wrench_per_newton(pose)).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn square() -> Vec<CableGeometry> {
        // four winches at the corners of a 4 m square, fairleads at ±0.25 m: the lab's
        // layout with radial cables
        let g: Vec<CableGeometry> = crate::platform::lab_winches_with(4, 0.0)
            .iter()
            .map(|w| w.geometry)
            .collect();
        assert_eq!(g[0].anchor, [2.0, 2.0]);
        assert_eq!(g[2].fairlead, [-0.25, -0.25]);
        g
    }

    #[test]
    fn symmetric_cables_cancel_at_rest() {
        let a = allocation_matrix(&Pose::default(), &square());
        for j in 0..3 {
            let sum: f64 = a.iter().map(|c| c[j]).sum();
            assert!(sum.abs() < 1e-12, "component {j}: {sum}");
        }
        // a radial cable exerts no yaw moment
        assert!(a[0][2].abs() < 1e-12);
    }

    #[test]
    fn span_rate_is_the_derivative_of_the_span() {
        let c = square()[1];
        let pose = Pose {
            x: 0.1,
            y: -0.05,
            psi: 0.2,
        };
        let vel = [0.3, -0.2, 0.4];
        let h = 1e-6;
        let moved = Pose {
            x: pose.x + vel[0] * h,
            y: pose.y + vel[1] * h,
            psi: pose.psi + vel[2] * h,
        };
        let numeric = (c.span(&moved).0 - c.span(&pose).0) / h;
        assert!((numeric - c.span_rate(&pose, vel)).abs() < 1e-5);
    }

    #[test]
    fn yaw_moment_is_r_cross_f() {
        let c = CableGeometry {
            anchor: [0.5, 3.0],
            fairlead: [0.5, 0.0],
        };
        // cable straight along +y from a fairlead at +x: moment +0.5 N·m per N
        let w = c.wrench_per_newton(&Pose::default());
        assert!((w[0]).abs() < 1e-12 && (w[1] - 1.0).abs() < 1e-12);
        assert!((w[2] - 0.5).abs() < 1e-12);
    }
}
