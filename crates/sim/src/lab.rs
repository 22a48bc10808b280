//! The lab's simulated world: the moored platform of [`physics::MooredPlatform`] with
//! its 1 to 8 winches, sampled and driven as [`Plant`](crate::Plant) samples and drives
//! the paper's rig: physics at `physics_rate`, one DAQ sampling every winch at the DAQ
//! rate with one seeded phase (Figure 10: not synchronised with the control cycle), a
//! load cell and quantised encoders per winch, a command queue per winch with
//! τ_cc = T_d, and a motion-capture reading of the body at each DAQ sample.

use crate::closed_loop::{grid, SimError};
use crate::World;
use control::SensorSample;
use physics::{
    lab_winches, quantize, ForceSensor, LabWinch, MooredPlatform, Motion, PhysicsError,
    PlatformParams, SensorParams, WaveParams, WinchState, LAB_PRETENSION,
};
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;

/// The motion-capture system: white noise and a resolution on the measured pose. The
/// velocity is reported as it truly is.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MotionCapture {
    /// Standard deviation of the surge and sway noise [m].
    pub position_std: f64,
    /// Standard deviation of the yaw noise [rad].
    pub yaw_std: f64,
    /// Resolution of surge and sway [m] (0: none).
    pub position_resolution: f64,
    /// Resolution of yaw [rad] (0: none).
    pub yaw_resolution: f64,
}

impl MotionCapture {
    /// A lab optical system: 0.1 mm and 0.01° of noise, 0.01 mm and 0.001° resolution.
    pub fn lab() -> Self {
        MotionCapture {
            position_std: 1e-4,
            yaw_std: 0.01f64.to_radians(),
            position_resolution: 1e-5,
            yaw_resolution: 0.001f64.to_radians(),
        }
    }

    /// Checks every parameter.
    pub fn validate(&self) -> Result<(), PhysicsError> {
        for (name, v) in [
            ("motion_capture.position_std", self.position_std),
            ("motion_capture.yaw_std", self.yaw_std),
            (
                "motion_capture.position_resolution",
                self.position_resolution,
            ),
            ("motion_capture.yaw_resolution", self.yaw_resolution),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(PhysicsError::InvalidParameter {
                    name,
                    value: v,
                    reason: "must be finite and >= 0",
                });
            }
        }
        Ok(())
    }

    /// The reading of `truth`, with noise from `rng`.
    fn measure(&self, truth: Motion, rng: &mut dsp::Rng) -> Motion {
        let q = |v: f64, res: f64| {
            if res > 0.0 {
                (v / res).round() * res
            } else {
                v
            }
        };
        let mut m = truth;
        m.pose.x = q(
            m.pose.x + self.position_std * rng.normal(),
            self.position_resolution,
        );
        m.pose.y = q(
            m.pose.y + self.position_std * rng.normal(),
            self.position_resolution,
        );
        m.pose.psi = q(
            m.pose.psi + self.yaw_std * rng.normal(),
            self.yaw_resolution,
        );
        m
    }
}

/// Everything that defines a lab world.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LabScenario {
    /// Simulated duration [s].
    pub duration: f64,
    /// Seed of every random source.
    pub seed: u64,
    /// Control cycle time `T_d` [s]: a whole number of DAQ samples.
    pub td: f64,
    /// Physics step rate [Hz]; a whole multiple of the DAQ rate (2× is the norm).
    pub physics_rate: f64,
    /// The floating body and its cables (default: [`PlatformParams::lab`]).
    #[serde(default)]
    pub platform: PlatformParams,
    /// The sea state (default: [`WaveParams::lab`]).
    #[serde(default)]
    pub waves: WaveParams,
    /// The winches, 1 to 8; winch `i` is the deployment's winch `i`.
    pub winches: Vec<LabWinch>,
    /// Sensors and DAQ, the same for every winch (default: [`SensorParams::paper`]).
    #[serde(default = "SensorParams::paper")]
    pub sensors: SensorParams,
    /// The tension each winch holds at rest at the start [N], one per winch.
    pub initial_tension: Vec<f64>,
    /// The motion-capture system; `None`: the body's motion is read exactly.
    #[serde(default)]
    pub motion_capture: Option<MotionCapture>,
}

impl LabScenario {
    /// The lab with `n` winches ([`lab_winches`]) for `duration` seconds: the lab's
    /// platform and sea state, [`LAB_PRETENSION`] on every cable, the paper's sensors
    /// and timing (DAQ 1200 Hz, physics 2400 Hz, `T_d` = 5 ms) and the lab's motion
    /// capture.
    pub fn lab(n: usize, duration: f64, seed: u64) -> Self {
        LabScenario {
            duration,
            seed,
            td: 0.005,
            physics_rate: 2400.0,
            platform: PlatformParams::lab(),
            waves: WaveParams::lab(),
            winches: lab_winches(n),
            sensors: SensorParams::paper(),
            initial_tension: vec![LAB_PRETENSION; n],
            motion_capture: Some(MotionCapture::lab()),
        }
    }
}

/// The lab's world without its controllers: the platform, its winches and drives, a
/// load cell and encoders per winch, the DAQ, the motion capture and the output timing
/// of Figure 10. The fake-hardware process drives it cycle by cycle through [`World`].
#[derive(Clone, Debug)]
pub struct LabPlant {
    dt: f64,
    sub: usize,
    cyc: usize,
    phase: usize,
    steps: usize,
    step: usize,
    sensors: SensorParams,
    platform: MooredPlatform,
    load_cells: Vec<ForceSensor>,
    samples: Vec<SensorSample>,
    applied: Vec<f64>,
    queues: Vec<VecDeque<(usize, f64)>>,
    motion_capture: Option<MotionCapture>,
    mocap_rng: dsp::Rng,
    motion: Motion,
}

impl LabPlant {
    /// Builds the world of a scenario at rest, at cycle 0. Timing errors are the same
    /// as [`Plant::new`](crate::Plant::new)'s (`duration`, `physics_rate`, `td`);
    /// physical ones name their key (`platform.*`, `waves.*`, `winches`,
    /// `initial_tension`, `sensors.*`, `motion_capture.*`, or the key within a winch).
    pub fn new(s: &LabScenario) -> Result<LabPlant, SimError> {
        s.sensors.validate()?;
        let (dt, sub, cyc) = grid(s.duration, s.physics_rate, s.sensors.daq_rate, s.td)?;
        if let Some(m) = &s.motion_capture {
            m.validate()?;
        }
        let mut root = dsp::Rng::new(s.seed);
        let (platform, shafts) = MooredPlatform::new(
            s.platform,
            s.waves,
            &s.winches,
            dt,
            &s.initial_tension,
            root.next_u64(),
        )?;
        let n = s.winches.len();
        let mut load_cells = Vec::with_capacity(n);
        let mut samples = Vec::with_capacity(n);
        for (i, (w, &f0)) in s.winches.iter().zip(&s.initial_tension).enumerate() {
            let bias = w.actuator.effects.force_sensor_bias.map_or(0.0, |b| b.b0);
            load_cells.push(ForceSensor::new(
                &s.sensors,
                bias,
                s.physics_rate,
                f0,
                root.split(10 + i as u64),
            )?);
            let st = platform.winch(i);
            samples.push(SensorSample {
                theta_w: quantize(st.theta_w, s.sensors.drum_encoder_counts),
                theta_s: quantize(st.theta_s, s.sensors.motor_encoder_counts),
                f: f0 + bias,
                valid: true,
            });
        }
        // the DAQ / control phase of this run (Figure 10: not synchronised)
        let phase = (root.next_u64() % sub as u64) as usize;
        let mut mocap_rng = root.split(100);
        let motion = match &s.motion_capture {
            Some(m) => m.measure(platform.motion(), &mut mocap_rng),
            None => platform.motion(),
        };
        Ok(LabPlant {
            dt,
            sub,
            cyc,
            phase,
            steps: (s.duration * s.physics_rate).round() as usize,
            step: 0,
            sensors: s.sensors,
            platform,
            load_cells,
            samples,
            applied: shafts,
            queues: (0..n).map(|_| VecDeque::with_capacity(64)).collect(),
            motion_capture: s.motion_capture,
            mocap_rng,
            motion,
        })
    }

    /// The simulated platform: the truth behind the measurements.
    pub fn platform(&self) -> &MooredPlatform {
        &self.platform
    }

    /// Age of the DAQ sample a cycle reads, at its start [s].
    pub fn sample_age(&self) -> f64 {
        ((self.sub - 1 - self.phase) % self.sub) as f64 * self.dt
    }

    fn physics_step(&mut self) {
        let step = self.step;
        for (q, applied) in self.queues.iter_mut().zip(&mut self.applied) {
            while q.front().is_some_and(|&(at, _)| at <= step) {
                *applied = q.pop_front().map_or(*applied, |c| c.1);
            }
        }
        self.platform.step(&self.applied);
        let daq = (step + self.sub - self.phase).is_multiple_of(self.sub);
        for (i, (cell, sample)) in self
            .load_cells
            .iter_mut()
            .zip(&mut self.samples)
            .enumerate()
        {
            let w = self.platform.winch(i);
            let f_meas = cell.step(w.f);
            if daq {
                *sample = SensorSample {
                    theta_w: quantize(w.theta_w, self.sensors.drum_encoder_counts),
                    theta_s: quantize(w.theta_s, self.sensors.motor_encoder_counts),
                    f: f_meas,
                    valid: true,
                };
            }
        }
        if daq {
            let truth = self.platform.motion();
            self.motion = match &self.motion_capture {
                Some(m) => m.measure(truth, &mut self.mocap_rng),
                None => truth,
            };
        }
        self.step += 1;
    }
}

/// An unusable sample, for a winch that does not exist.
const NO_SAMPLE: SensorSample = SensorSample {
    theta_w: f64::NAN,
    theta_s: f64::NAN,
    f: f64::NAN,
    valid: false,
};

/// Winch `i` of the lab. Asking for a winch that does not exist gives an invalid
/// sample, a zero state and NaN commands; commanding it does nothing.
impl World for LabPlant {
    fn winches(&self) -> usize {
        self.applied.len()
    }
    fn cycle(&self) -> u64 {
        (self.step / self.cyc) as u64
    }
    fn total_cycles(&self) -> u64 {
        self.steps.div_ceil(self.cyc) as u64
    }
    fn time(&self) -> f64 {
        self.step as f64 * self.dt
    }
    fn finished(&self) -> bool {
        self.step >= self.steps
    }
    fn sample(&self, i: usize) -> SensorSample {
        self.samples.get(i).copied().unwrap_or(NO_SAMPLE)
    }
    fn winch_state(&self, i: usize) -> WinchState {
        self.platform.winch(i)
    }
    fn servo_input(&self, i: usize) -> f64 {
        match (
            self.queues.get(i).and_then(|q| q.front()),
            self.applied.get(i),
        ) {
            (Some(&(at, th)), _) if at <= self.step => th,
            (_, Some(&a)) => a,
            _ => f64::NAN,
        }
    }
    fn applied(&self, i: usize) -> f64 {
        self.applied.get(i).copied().unwrap_or(f64::NAN)
    }
    fn command(&mut self, i: usize, theta_c: f64) {
        let due = self.step + self.cyc;
        if let Some(q) = self.queues.get_mut(i) {
            q.push_back((due, theta_c));
        }
    }
    fn advance(&mut self) {
        let end = (self.step + self.cyc).min(self.steps);
        while self.step < end {
            self.physics_step();
        }
    }
    fn motion(&self) -> Option<Motion> {
        Some(self.motion)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Runs `s` with the ideal force controller "hold the spring deflection": each
    /// shaft command is the measured drum angle plus its offset at rest. Returns the
    /// samples and motion of every cycle, and the true tension range.
    fn hold(s: &LabScenario) -> (Vec<SensorSample>, Vec<Motion>, f64, f64) {
        let mut plant = LabPlant::new(s).unwrap();
        let w: &mut dyn World = &mut plant;
        let n = w.winches();
        let offset: Vec<f64> = (0..n).map(|i| w.applied(i) - w.sample(i).theta_w).collect();
        let (mut samples, mut motions) = (Vec::new(), Vec::new());
        let (mut fmin, mut fmax) = (f64::MAX, f64::MIN);
        let mut cycles = 0;
        while !w.finished() {
            assert_eq!(w.cycle(), cycles);
            for (i, off) in offset.iter().enumerate() {
                let sample = w.sample(i);
                assert!(sample.is_usable());
                samples.push(sample);
                w.command(i, sample.theta_w + off);
                let f = w.winch_state(i).f;
                fmin = fmin.min(f);
                fmax = fmax.max(f);
            }
            motions.push(w.motion().unwrap());
            w.advance();
            cycles += 1;
        }
        assert_eq!(cycles, w.total_cycles());
        (samples, motions, fmin, fmax)
    }

    #[test]
    fn holding_the_spring_keeps_every_tension_in_a_band() {
        let s = LabScenario::lab(4, 6.0, 1);
        let (samples, motions, fmin, fmax) = hold(&s);
        assert!(fmin > 7.0 && fmax < 9.0, "true tension {fmin}..{fmax} N");
        let measured = samples.iter().map(|s| s.f);
        assert!(measured.clone().all(|f| f > 6.5 && f < 9.5));
        // the waves move the body, softly moored by constant tensions
        let x = motions.iter().map(|m| m.pose.x.abs()).fold(0.0, f64::max);
        assert!(x > 5e-3 && x < 0.2, "surge {x} m");
    }

    #[test]
    fn a_world_is_deterministic_for_its_seed() {
        let a = hold(&LabScenario::lab(3, 2.0, 5));
        let b = hold(&LabScenario::lab(3, 2.0, 5));
        assert_eq!(a.0, b.0);
        assert_eq!(a.1, b.1);
        let c = hold(&LabScenario::lab(3, 2.0, 6));
        assert_ne!(a.1, c.1);
        assert_ne!(
            a.0.iter().map(|s| s.f).collect::<Vec<_>>(),
            c.0.iter().map(|s| s.f).collect::<Vec<_>>()
        );
    }

    #[test]
    fn commands_reach_the_servo_one_cycle_later() {
        let mut s = LabScenario::lab(2, 1.0, 1);
        s.waves = WaveParams::calm();
        let mut p = LabPlant::new(&s).unwrap();
        let th0 = p.applied(1);
        p.command(1, th0 + 0.1);
        assert_eq!(p.servo_input(1), th0);
        p.advance();
        // due now: the drive reports it as its target, the servo input takes it next step
        assert_eq!(p.applied(1), th0);
        assert_eq!(p.servo_input(1), th0 + 0.1);
        p.advance();
        assert_eq!(p.applied(1), th0 + 0.1);
        assert_eq!(p.applied(0), p.servo_input(0));
        // a winch that does not exist
        assert!(!p.sample(5).valid && p.applied(5).is_nan() && p.servo_input(5).is_nan());
        p.command(5, 1.0);
        assert_eq!(p.winches(), 2);
    }

    #[test]
    fn motion_capture_reads_the_body_at_the_daq_sample() {
        let mut s = LabScenario::lab(4, 2.0, 2);
        s.motion_capture = None;
        let mut p = LabPlant::new(&s).unwrap();
        for _ in 0..200 {
            p.advance();
        }
        // the last DAQ sample was taken `sample_age` before the cycle start; with exact
        // capture and the physics step between them the reading is the true motion then
        let m = p.motion().unwrap();
        let truth = p.platform().motion();
        if p.sample_age() == 0.0 {
            assert_eq!(m, truth);
        }
        assert!((m.pose.x - truth.pose.x).abs() < 1e-3);
        // with the lab's system: resolution steps of 0.01 mm
        let mut p = LabPlant::new(&LabScenario::lab(4, 2.0, 2)).unwrap();
        for _ in 0..200 {
            p.advance();
        }
        let m = p.motion().unwrap();
        let steps = m.pose.x / 1e-5;
        assert!((steps - steps.round()).abs() < 1e-6, "{}", m.pose.x);
        assert!((m.pose.x - p.platform().motion().pose.x).abs() < 1e-3);
    }

    #[test]
    fn bad_scenarios_are_named_errors() {
        let err = |s: LabScenario| LabPlant::new(&s).unwrap_err().to_string();
        let mut s = LabScenario::lab(4, 1.0, 1);
        s.td = 0.0051;
        assert!(err(s).contains("`td`"));
        let mut s = LabScenario::lab(4, 1.0, 1);
        s.physics_rate = 2000.0;
        assert!(err(s).contains("physics_rate"));
        let mut s = LabScenario::lab(4, 1.0, 1);
        s.duration = f64::NAN;
        assert!(err(s).contains("duration"));
        let mut s = LabScenario::lab(4, 1.0, 1);
        s.platform.cable_ea = 0.0;
        assert!(err(s).contains("platform.cable_ea"));
        let mut s = LabScenario::lab(4, 1.0, 1);
        s.waves.ramp = -1.0;
        assert!(err(s).contains("waves.ramp"));
        let mut s = LabScenario::lab(4, 1.0, 1);
        s.initial_tension.pop();
        assert!(err(s).contains("initial_tension"));
        assert!(err(LabScenario::lab(0, 1.0, 1)).contains("`winches`"));
        assert!(err(LabScenario::lab(9, 1.0, 1)).contains("`winches`"));
        let mut s = LabScenario::lab(4, 1.0, 1);
        s.motion_capture = Some(MotionCapture {
            yaw_std: -1.0,
            ..MotionCapture::lab()
        });
        assert!(err(s).contains("motion_capture.yaw_std"));
        let mut s = LabScenario::lab(4, 1.0, 1);
        s.sensors.aa_order = 0;
        assert!(err(s).contains("sensors.aa_order"));
        let mut s = LabScenario::lab(4, 1.0, 1);
        s.winches[3].actuator.effects.lumped_disturbance =
            Some(physics::effects::LumpedDisturbance {
                std: 0.01,
                correlation_time: 0.0,
            });
        assert!(err(s).contains("effects.lumped_disturbance.correlation_time"));
    }

    #[test]
    fn eight_winches_at_1_khz_run_far_faster_than_real_time() {
        let mut s = LabScenario::lab(8, 2.0, 3);
        s.td = 0.001;
        s.physics_rate = 4000.0;
        s.sensors.daq_rate = 2000.0;
        let started = std::time::Instant::now();
        let (_, motions, fmin, fmax) = hold(&s);
        let wall = started.elapsed().as_secs_f64();
        assert_eq!(motions.len(), 2000);
        assert!(fmin > 7.0 && fmax < 9.0, "{fmin}..{fmax}");
        println!(
            "8 winches, 1 kHz cycle, 4 kHz physics: {:.1} µs per cycle ({:.0}× real time)",
            wall / 2000.0 * 1e6,
            2.0 / wall
        );
    }

    #[test]
    fn a_config_names_only_what_differs_from_the_lab() {
        let winches: Vec<String> = lab_winches(4)
            .iter()
            .map(|w| {
                format!(
                    "[[winches]]\ngeometry = {{ anchor = {:?}, fairlead = {:?} }}\n",
                    w.geometry.anchor, w.geometry.fairlead
                )
            })
            .collect();
        let text = format!(
            "duration = 2.0\nseed = 1\ntd = 0.005\nphysics_rate = 2400.0\n\
             initial_tension = [8.0, 8.0, 8.0, 8.0]\n\
             [platform]\nmass = 12.0\n[waves]\nsignificant_force = 2.0\n{}",
            winches.concat()
        );
        let s: LabScenario = toml::from_str(&text).unwrap();
        let mut want = LabScenario::lab(4, 2.0, 1);
        want.platform.mass = 12.0;
        want.waves.significant_force = 2.0;
        want.motion_capture = None;
        assert_eq!(s, want);
        assert!(LabPlant::new(&s).is_ok());
        // a misspelt key is refused
        let bad = text.replace("mass = 12.0", "mas = 12.0");
        let e = toml::from_str::<LabScenario>(&bad).unwrap_err().to_string();
        assert!(e.contains("mas"), "{e}");
    }
}
