//! The outer loop's numerical substructure for real-time hybrid model testing: the
//! loads of the missing mooring of a floating model, and the cable tensions the
//! winches must apply to reproduce them. Pure: no I/O, no clock, no threads; no
//! panic on bad input (typed errors); no allocation in the per-cycle path;
//! deterministic (same inputs → same bits).
//!
//! * [`Mooring`] ([`MooringParams`]: `linear` or `catenary`) turns the body's measured
//!   [`physics::Motion`] into the reference load `w_ref = (surge, sway, yaw)`;
//!   [`catenary`] solves one elastic catenary line (equations and sources there).
//! * [`Allocator`] ([`AllocationParams`]) turns a wrench into tensions within
//!   `[f_min, f_max]` through one strictly convex box QP ([`allocation`]), solved
//!   exactly by a small active-set method ([`boxqp`]).
//! * [`OuterLoop`] is the stateful cycle: smoothing of `w_ref`, allocation, a rate
//!   limit per winch, holding on a missing measurement, the infeasibility report.
//!
//! Cable directions come from [`physics::CableGeometry`] (`span`,
//! `wrench_per_newton`, `span_rate`) and the allocation matrix is
//! [`physics::allocation_matrix`]'s.
//!
//! # Configuration
//!
//! [`OuterLoopParams`] is the `[mooring]` and `[allocation]` sections of a deployment
//! file; every struct rejects unknown keys and fills missing ones from its lab
//! defaults ([`MooringParams::lab`], [`AllocationParams::lab`]); `validate()` errors
//! name the dotted key (`allocation.f_min`, `mooring.lines[2].length`).
//!
//! ```toml
//! [mooring]
//! kind = "catenary"          # or "linear"
//! water_depth = 3.0          # m, seabed below the still water line
//! fairlead_depth = 0.0       # m
//! [[mooring.lines]]          # one table per virtual line
//! anchor = [25.0, 25.0]      # basin frame, m
//! fairlead = [0.25, 0.25]    # body frame, m
//! length = 36.0              # unstretched, m
//! weight = 1.0               # submerged, N/m
//! ea = 5e4                   # N
//! damping = 0.0              # N·s/m, optional
//! # … three more lines at (−25, 25), (−25, −25), (25, −25)
//!
//! # or, linear:
//! # [mooring]
//! # kind = "linear"
//! # equilibrium = [0.0, 0.0, 0.0]   # x m, y m, psi rad
//! # stiffness = [25.0, 25.0, 7.0]   # diagonal, or a full [[…], […], […]]
//! # damping = [2.0, 2.0, 0.2]
//! # mean_load = [0.0, 0.0, 0.0]     # N, N, N·m
//!
//! [allocation]
//! f_min = 2.0                # N
//! f_max = 15.0               # N
//! f_pre = 8.0                # N, preferred tension
//! # weights = [1.0, 1.0, 1.0, 1.0]  # optional, one per winch
//! rho = 1e6                  # residual weight (dimensionless)
//! moment_arm = 0.35          # m, yaw residual / moment_arm counts in N
//! smoothing_time = 0.02      # s, low pass on w_ref
//! rate_limit = 40.0          # N/s per winch
//! tol = 0.01                 # N, feasibility tolerance
//! ```

#![warn(missing_docs)]
// `!(x > 0.0)` is how a check rejects NaN along with the out-of-range values.
#![allow(clippy::neg_cmp_op_on_partial_ord)]
// Small dense linear algebra reads best with explicit indices.
#![allow(clippy::needless_range_loop)]

pub mod allocation;
pub mod boxqp;
pub mod catenary;
pub mod error;
pub mod mooring;
pub mod outer;

pub use allocation::{Allocation, AllocationParams, Allocator, Saturation, MAX_CABLES};
pub use catenary::{CatenaryError, ElasticLine, LineRegime, LineState};
pub use error::{AllocationError, ConfigError, MooringError};
pub use mooring::{CatenaryLine, CatenaryMooring, Gain3, LinearMooring, Mooring, MooringParams};
pub use outer::{OuterLoop, OuterLoopParams, Output, Reason};

/// Reference cable layouts for tests and benchmarks (this crate's and others').
pub mod fixtures {
    use physics::CableGeometry;

    /// Four winches at the corners of a 4 m square, fairleads at (±0.25, ±0.25) m;
    /// winch 0 at (+, +), then counter-clockwise (radial cables: no yaw authority at
    /// rest).
    pub fn square() -> Vec<CableGeometry> {
        [(1.0, 1.0), (-1.0, 1.0), (-1.0, -1.0), (1.0, -1.0)]
            .iter()
            .map(|&(sx, sy)| CableGeometry {
                anchor: [2.0 * sx, 2.0 * sy],
                fairlead: [0.25 * sx, 0.25 * sy],
            })
            .collect()
    }

    /// Eight winches: two per corner fairlead, to points on the square's sides, so
    /// that the cables are not radial and give yaw authority at rest.
    pub fn eight() -> Vec<CableGeometry> {
        let mut c = Vec::new();
        for &(sx, sy) in &[(1.0, 1.0), (-1.0, 1.0), (-1.0, -1.0), (1.0, -1.0)] {
            for anchor in [[2.0 * sx, sy], [sx, 2.0 * sy]] {
                c.push(CableGeometry {
                    anchor,
                    fairlead: [0.25 * sx, 0.25 * sy],
                });
            }
        }
        c
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn config_round_trips_through_toml_and_rejects_unknown_keys() {
        use crate::{MooringParams, OuterLoopParams};
        let p = OuterLoopParams::lab();
        let text = toml::to_string(&p).unwrap();
        let back: OuterLoopParams = toml::from_str(&text).unwrap();
        assert_eq!(back, p);
        let lin = OuterLoopParams {
            mooring: MooringParams::lab_linear(),
            ..OuterLoopParams::lab()
        };
        let back: OuterLoopParams = toml::from_str(&toml::to_string(&lin).unwrap()).unwrap();
        assert_eq!(back, lin);

        let doc = r#"
            [mooring]
            kind = "linear"
            stiffness = [[30, 0, 0], [0, 30, 0], [0, 0, 5]]
            [allocation]
            f_max = 14.0
        "#;
        let p: OuterLoopParams = toml::from_str(doc).unwrap();
        p.validate().unwrap();
        match &p.mooring {
            MooringParams::Linear(l) => {
                assert_eq!(l.stiffness.matrix()[2][2], 5.0);
                assert_eq!(l.damping, crate::LinearMooring::lab().damping);
            }
            _ => panic!("linear expected"),
        }
        assert_eq!(p.allocation.f_max, 14.0);
        assert_eq!(p.allocation.f_min, 2.0);

        let doc = r#"
            [mooring]
            kind = "catenary"
            water_depth = 2.5
            [[mooring.lines]]
            anchor = [30.0, 0.0]
            fairlead = [0.3, 0.0]
            length = 31.0
            weight = 0.8
            ea = 1e4
        "#;
        let p: OuterLoopParams = toml::from_str(doc).unwrap();
        p.validate().unwrap();
        match &p.mooring {
            MooringParams::Catenary(c) => {
                assert_eq!(c.lines.len(), 1);
                assert_eq!(c.lines[0].damping, 0.0);
            }
            _ => panic!("catenary expected"),
        }

        for bad in [
            "[allocation]\nf_mni = 2.0\n",
            "[mooring]\nkind = \"linear\"\nstifness = [1.0, 1.0, 1.0]\n",
            "[mooring]\nkind = \"catenary\"\n[[mooring.lines]]\nanchor = [1.0, 0.0]\n\
             fairlead = [0.0, 0.0]\nlength = 5.0\nweight = 1.0\nea = 1.0\nextra = 1\n",
            "[mooring]\nkind = \"spring\"\n",
            "[moorings]\n",
        ] {
            assert!(toml::from_str::<OuterLoopParams>(bad).is_err(), "{bad}");
        }
        let bad = "[allocation]\nf_min = 9.0\n";
        let p: OuterLoopParams = toml::from_str(bad).unwrap();
        assert_eq!(p.validate().unwrap_err().key(), "allocation.f_pre");
    }
}
