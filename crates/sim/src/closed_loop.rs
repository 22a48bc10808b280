//! One simulated run: physics at `physics_rate`, the DAQ at 1200 Hz, the control cycle
//! at `T_d` with the delays of Figure 10 (τ_cc = T_d, the command held until the next
//! output), and optional artificial delay.

use control::{
    Controller, ControllerConfig, ControllerKind, Estimate, Estimator, EstimatorConfig, ParamMode,
    SensorSample,
};
use physics::{
    quantize, ActuatorModel, EeTrajectory, ForceSensor, ForceTrajectory, MassSpringRig, RigParams,
    SensorParams,
};
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;

/// Why a run could not be made.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SimError {
    /// A physical parameter is invalid.
    #[error(transparent)]
    Physics(#[from] physics::PhysicsError),
    /// An estimator or controller parameter is invalid.
    #[error(transparent)]
    Control(#[from] control::ControlError),
    /// The timing does not fit the simulation grid.
    #[error("invalid timing `{name}` = {value}: {reason}")]
    Timing {
        /// The parameter.
        name: &'static str,
        /// Its value.
        value: f64,
        /// What is required.
        reason: &'static str,
    },
}

/// Something that happens at a time during a run.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub enum Event {
    /// Switch the controller law (Test 9).
    SetController(ControllerKind),
    /// Hold each command this many extra control cycles before output (Tests 5, 8).
    ExtraDelayCycles(u32),
    /// Switch the estimator's parameter mode (IV-D c).
    SetMode(ParamMode),
    /// Switch the adaptive delay law (20) on or off (Test 7 starts it after 50 s).
    AdaptiveDelay(bool),
}

/// Everything that defines a run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Scenario {
    /// Simulated duration [s].
    pub duration: f64,
    /// Seed of every random source.
    pub seed: u64,
    /// Control cycle time `T_d` [s].
    pub td: f64,
    /// Physics step rate [Hz]; a multiple of the DAQ rate.
    pub physics_rate: f64,
    /// The rig.
    pub rig: RigParams,
    /// The true Actuator 1 (force controlled).
    pub actuator: ActuatorModel,
    /// The true Actuator 2 (motion driver).
    pub driver: ActuatorModel,
    /// Sensors and DAQ.
    pub sensors: SensorParams,
    /// Motor 2 shaft trajectory (the end-effector motion).
    pub ee: EeTrajectory,
    /// Target force of Actuator 1.
    pub force: ForceTrajectory,
    /// Estimator of Actuator 1.
    pub estimator: EstimatorConfig,
    /// Controller of Actuator 1.
    pub controller: ControllerConfig,
    /// Timed events `(t, event)`, in time order.
    pub events: Vec<(f64, Event)>,
    /// Log every n-th DAQ sample.
    pub log_every: usize,
}

/// The start times of a run's control cycles, bit for bit as the plant's clock gives
/// them ([`Plant::time`] at the cycle's start): a process that knows the scenario can
/// tell when a cycle starts before the master's tick of it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CycleTimes {
    dt: f64,
    cyc: usize,
}

impl CycleTimes {
    /// When cycle `k` starts [s].
    pub fn start(&self, k: u64) -> f64 {
        (k as usize * self.cyc) as f64 * self.dt
    }
}

impl Scenario {
    /// The start times of this scenario's control cycles.
    pub fn cycle_times(&self) -> Result<CycleTimes, SimError> {
        let (dt, _, cyc) = grid(
            self.duration,
            self.physics_rate,
            self.sensors.daq_rate,
            self.td,
        )?;
        Ok(CycleTimes { dt, cyc })
    }
}

/// The DAQ log: what a lab records at the DAQ rate, plus the simulator's truth.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct DaqLog {
    /// Sample interval of this log [s].
    pub dt: f64,
    /// Time [s].
    pub t: Vec<f64>,
    /// Shaft command as held at the servo input [rad].
    pub theta_c: Vec<f64>,
    /// Measured (quantised) motor shaft angle [rad].
    pub theta_s: Vec<f64>,
    /// Measured (quantised) drum angle [rad].
    pub theta_w: Vec<f64>,
    /// Measured (filtered, noisy) force [N].
    pub f: Vec<f64>,
    /// Target force [N].
    pub f_c: Vec<f64>,
    /// True drum speed [rad/s].
    pub true_theta_w_dot: Vec<f64>,
    /// True drum acceleration [rad/s²].
    pub true_theta_w_ddot: Vec<f64>,
    /// True force [N].
    pub true_f: Vec<f64>,
}

/// The control-cycle log: what the estimator and controller computed.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct CycleLog {
    /// Cycle start time [s].
    pub t: Vec<f64>,
    /// The DAQ sample the cycle read.
    pub sample: Vec<SensorSample>,
    /// The estimate used in the cycle.
    pub estimate: Vec<Estimate>,
    /// The command computed [rad].
    pub theta_c: Vec<f64>,
    /// True stiffness at that time [N/rad].
    pub true_k_theta_r: Vec<f64>,
    /// True offset at that time [rad].
    pub true_theta_0: Vec<f64>,
    /// Artificial extra delay in force [cycles].
    pub extra_delay: Vec<u32>,
}

/// Facts of the simulated world the paper's numbers are compared against.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Truth {
    /// The servo's own delay τ_cs of eq. (1) [s].
    pub servo_delay: f64,
    /// Age of the DAQ sample a cycle reads, at its start [s].
    pub sample_age: f64,
    /// θw→θc delay as the DAQ log sees it: sample age + τ_cc + the hold of T_d, whose
    /// centre sits (T_d − Δ)/2 after the output when sampled every Δ = 1/DAQ rate [s].
    pub tau_wc: f64,
    /// θc→θs delay as the DAQ log sees it: τ_cs + Δ/2 [s].
    pub tau_cs: f64,
    /// θw→θs delay, sample age + 1.5·T_d + τ_cs, without artificial delay [s].
    pub tau_ws: f64,
    /// Group delay of the force anti-aliasing filter at low frequency [s].
    pub tau_aa: f64,
    /// Viscous damping expressed as a delay, c_w,r/k_θ,r [s].
    pub tau_damping: f64,
}

/// A finished run.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Run {
    /// DAQ-rate log.
    pub daq: DaqLog,
    /// Control-cycle log.
    pub cycles: CycleLog,
    /// Truth.
    pub truth: Truth,
    /// Deadline-free count of cycles whose controller held instead of computing.
    pub held_cycles: u64,
}

/// The time grid of a run, checked the same way for every world: the physics step
/// [s], physics steps per DAQ sample, and physics steps per control cycle.
pub(crate) fn grid(
    duration: f64,
    physics_rate: f64,
    daq_rate: f64,
    td: f64,
) -> Result<(f64, usize, usize), SimError> {
    if !(duration.is_finite() && duration > 0.0) {
        return Err(timing("duration", duration, "must be finite and > 0"));
    }
    if !(physics_rate.is_finite() && physics_rate > 0.0) {
        return Err(timing(
            "physics_rate",
            physics_rate,
            "must be finite and > 0",
        ));
    }
    let dt = 1.0 / physics_rate;
    let sub = ratio(physics_rate, daq_rate).ok_or_else(|| {
        timing(
            "physics_rate",
            physics_rate,
            "must be a whole multiple of the DAQ rate",
        )
    })?;
    let cyc =
        ratio(td, dt).ok_or_else(|| timing("td", td, "must be a whole number of physics steps"))?;
    if cyc % sub != 0 {
        return Err(timing("td", td, "must be a whole number of DAQ samples"));
    }
    Ok((dt, sub, cyc))
}

pub(crate) fn timing(name: &'static str, value: f64, reason: &'static str) -> SimError {
    SimError::Timing {
        name,
        value,
        reason,
    }
}

/// Integer ratio `a/b`, if it is one.
pub(crate) fn ratio(a: f64, b: f64) -> Option<usize> {
    let r = a / b;
    let n = r.round();
    ((r - n).abs() < 1e-9 && n >= 1.0).then_some(n as usize)
}

/// Runs a scenario to its end.
pub fn run(s: &Scenario) -> Result<Run, SimError> {
    run_with_progress(s, &mut |_| {})
}

/// Runs a scenario, calling `progress` with the completed fraction now and then.
///
/// The loop is the one every deployment runs, in-process here: at each cycle start
/// the estimator and controller read the plant's latest DAQ sample, and the command
/// goes out at the cycle's end.
pub fn run_with_progress(s: &Scenario, progress: &mut dyn FnMut(f64)) -> Result<Run, SimError> {
    let mut plant = Plant::new(s)?;
    let mut estimator = Estimator::new(s.estimator)?;
    let mut controller = Controller::new(s.controller)?;
    let n_cyc = plant.total_cycles() as usize + 1;
    let mut cycles = CycleLog::default();
    cycles.t.reserve_exact(n_cyc);
    cycles.sample.reserve_exact(n_cyc);
    cycles.estimate.reserve_exact(n_cyc);
    cycles.theta_c.reserve_exact(n_cyc);
    cycles.true_k_theta_r.reserve_exact(n_cyc);
    cycles.true_theta_0.reserve_exact(n_cyc);
    cycles.extra_delay.reserve_exact(n_cyc);
    let mut next_event = 0;
    let mut held = 0u64;
    let report_every = (plant.total_cycles() / 100).max(1);
    while !plant.finished() {
        let t = plant.time();
        while next_event < s.events.len() && s.events[next_event].0 <= t {
            match s.events[next_event].1 {
                Event::SetController(kind) => controller.set_kind(kind),
                Event::ExtraDelayCycles(n) => plant.set_extra_delay(n),
                Event::SetMode(m) => estimator.set_mode(m),
                Event::AdaptiveDelay(on) => estimator.set_adaptation(on),
            }
            next_event += 1;
        }
        let sample = plant.sample();
        let est = estimator.step(&sample, s.force.value(t));
        let theta_c = match controller.step(&sample, s.force.value(t + s.td), &est) {
            Ok(th) => th,
            Err(_) => {
                held += 1;
                plant.applied()
            }
        };
        plant.command(theta_c);
        cycles.t.push(t);
        cycles.sample.push(sample);
        cycles.estimate.push(est);
        cycles.theta_c.push(theta_c);
        cycles.true_k_theta_r.push(plant.true_k_theta_r());
        cycles.true_theta_0.push(plant.true_theta_0());
        cycles.extra_delay.push(plant.extra_delay());
        if plant.cycle().is_multiple_of(report_every) {
            progress(plant.cycle() as f64 / plant.total_cycles().max(1) as f64);
        }
        plant.advance();
    }
    progress(1.0);
    let truth = plant.truth();
    Ok(Run {
        daq: plant.into_daq_log(),
        cycles,
        truth,
        held_cycles: held,
    })
}

/// The simulated world without its controller: the rig and its drives, the load
/// cell, the DAQ and the output timing of Figure 10. The in-process loop of [`run`]
/// and the fake-hardware process both drive it, cycle by cycle.
#[derive(Clone, Debug)]
pub struct Plant {
    td: f64,
    dt: f64,
    sub: usize,
    cyc: usize,
    phase: usize,
    steps: usize,
    step: usize,
    log_every: usize,
    /// Whether the DAQ log is kept (not in a service's world, which runs for hours).
    keep_log: bool,
    daq_count: usize,
    sensors: SensorParams,
    ee: EeTrajectory,
    force: ForceTrajectory,
    actuator: ActuatorModel,
    rig: MassSpringRig,
    load_cell: ForceSensor,
    sample: SensorSample,
    applied: f64,
    queue: VecDeque<(usize, f64)>,
    extra: u32,
    daq: DaqLog,
}

/// The DAQ log samples reserved up front (a longer run's log grows).
const RESERVE_DAQ: usize = 1 << 16;

impl Plant {
    /// The same world without its DAQ log (fake-hardware's: a run of hours would
    /// hold every sample in memory; the logger records what the stack sees).
    pub fn without_log(mut self) -> Plant {
        self.keep_log = false;
        self.daq = DaqLog {
            dt: self.daq.dt,
            ..DaqLog::default()
        };
        self
    }

    /// Builds the world of a scenario at rest, at cycle 0.
    pub fn new(s: &Scenario) -> Result<Plant, SimError> {
        s.sensors.validate()?;
        s.ee.validate()?;
        s.force.validate()?;
        let (dt, sub, cyc) = grid(s.duration, s.physics_rate, s.sensors.daq_rate, s.td)?;
        if s.log_every == 0 {
            return Err(timing("log_every", 0.0, "must be >= 1"));
        }
        let mut root = dsp::Rng::new(s.seed);
        let f_start = s.force.value(0.0);
        let (rig, theta_c_init) = MassSpringRig::new(
            s.rig,
            s.actuator,
            s.driver,
            dt,
            f_start,
            s.ee.theta(0.0),
            root.next_u64(),
        )?;
        let bias = s.actuator.effects.force_sensor_bias.map_or(0.0, |b| b.b0);
        let load_cell = ForceSensor::new(&s.sensors, bias, s.physics_rate, f_start, root.split(2))?;
        // the DAQ / control phase of this run (Figure 10: not synchronised)
        let phase = (root.next_u64() % sub as u64) as usize;
        let steps = (s.duration * s.physics_rate).round() as usize;
        let n_daq = steps / sub / s.log_every + 1;
        let mut daq = DaqLog {
            dt: dt * (sub * s.log_every) as f64,
            ..DaqLog::default()
        };
        for v in [
            &mut daq.t,
            &mut daq.theta_c,
            &mut daq.theta_s,
            &mut daq.theta_w,
            &mut daq.f,
            &mut daq.f_c,
            &mut daq.true_theta_w_dot,
            &mut daq.true_theta_w_ddot,
            &mut daq.true_f,
        ] {
            // what a long run needs is taken as it comes, not up front
            v.reserve_exact(n_daq.min(RESERVE_DAQ));
        }
        let w0 = rig.winch(0);
        let sample = SensorSample {
            theta_w: quantize(w0.theta_w, s.sensors.drum_encoder_counts),
            theta_s: quantize(w0.theta_s, s.sensors.motor_encoder_counts),
            f: f_start + bias,
            valid: true,
        };
        Ok(Plant {
            td: s.td,
            dt,
            sub,
            cyc,
            phase,
            steps,
            step: 0,
            log_every: s.log_every,
            keep_log: true,
            daq_count: 0,
            sensors: s.sensors,
            ee: s.ee.clone(),
            force: s.force.clone(),
            actuator: s.actuator,
            rig,
            load_cell,
            sample,
            applied: theta_c_init,
            queue: VecDeque::with_capacity(64),
            extra: 0,
            daq,
        })
    }

    /// The control cycle about to start.
    pub fn cycle(&self) -> u64 {
        (self.step / self.cyc) as u64
    }

    /// Cycles in the whole run.
    pub fn total_cycles(&self) -> u64 {
        self.steps.div_ceil(self.cyc) as u64
    }

    /// Time of this cycle's start [s].
    pub fn time(&self) -> f64 {
        self.step as f64 * self.dt
    }

    /// Whether the run's duration is over.
    pub fn finished(&self) -> bool {
        self.step >= self.steps
    }

    /// The DAQ sample a cycle starting now reads.
    pub fn sample(&self) -> SensorSample {
        self.sample
    }

    /// The shaft command at the servo input now [rad].
    pub fn applied(&self) -> f64 {
        self.applied
    }

    /// The shaft command at the servo input from now on (a command due now included)
    /// [rad]: what a drive reports as its target at this instant.
    pub fn servo_input(&self) -> f64 {
        match self.queue.front() {
            Some(&(at, th)) if at <= self.step => th,
            _ => self.applied,
        }
    }

    /// Holds each following command this many extra cycles (Tests 5 and 8).
    pub fn set_extra_delay(&mut self, cycles: u32) {
        self.extra = cycles;
    }

    /// The extra delay in force [cycles].
    pub fn extra_delay(&self) -> u32 {
        self.extra
    }

    /// The true stiffness of Actuator 1 now [N/rad].
    pub fn true_k_theta_r(&self) -> f64 {
        self.rig.model(0).k_theta_r_at(self.time())
    }

    /// The true spring offset of Actuator 1 now [rad].
    pub fn true_theta_0(&self) -> f64 {
        self.rig.model(0).theta_0_at(self.time())
    }

    /// The shaft command computed in this cycle: it reaches the servo at the cycle's
    /// end (τ_cc = T_d), later by any extra delay.
    pub fn command(&mut self, theta_c: f64) {
        self.queue
            .push_back((self.step + self.cyc * (1 + self.extra as usize), theta_c));
    }

    /// Runs the physics and the DAQ over one control cycle (or what is left of the run).
    pub fn advance(&mut self) {
        let end = (self.step + self.cyc).min(self.steps);
        while self.step < end {
            self.physics_step();
        }
    }

    fn physics_step(&mut self) {
        let step = self.step;
        let t = step as f64 * self.dt;
        while self.queue.front().is_some_and(|&(at, _)| at <= step) {
            self.applied = self.queue.pop_front().map_or(self.applied, |q| q.1);
        }
        self.rig.step(self.applied, self.ee.theta(t));
        let w = self.rig.winch(0);
        let f_meas = self.load_cell.step(w.f);
        if (step + self.sub - self.phase).is_multiple_of(self.sub) {
            self.sample = SensorSample {
                theta_w: quantize(w.theta_w, self.sensors.drum_encoder_counts),
                theta_s: quantize(w.theta_s, self.sensors.motor_encoder_counts),
                f: f_meas,
                valid: true,
            };
            if self.keep_log && self.daq_count.is_multiple_of(self.log_every) {
                let tn = t + self.dt;
                // the command at the servo input at the sample instant
                let held = match self.queue.front() {
                    Some(&(at, th)) if at <= step + 1 => th,
                    _ => self.applied,
                };
                let d = &mut self.daq;
                d.t.push(tn);
                d.theta_c.push(held);
                d.theta_s.push(self.sample.theta_s);
                d.theta_w.push(self.sample.theta_w);
                d.f.push(f_meas);
                d.f_c.push(self.force.value(tn));
                d.true_theta_w_dot.push(w.theta_w_dot);
                d.true_theta_w_ddot.push(w.theta_w_ddot);
                d.true_f.push(w.f);
            }
            self.daq_count += 1;
        }
        self.step += 1;
    }

    /// The true state of Actuator 1 now.
    pub fn winch_state(&self) -> physics::WinchState {
        self.rig.winch(0)
    }

    /// The delays of this run's world.
    pub fn truth(&self) -> Truth {
        let k = self.actuator.actuator.k_theta_r;
        // the sample a cycle reads was taken `age` before the cycle start
        let age = ((self.sub - 1 - self.phase) % self.sub) as f64 * self.dt;
        let servo_delay = self.actuator.servo_delay();
        let daq_dt = 1.0 / self.sensors.daq_rate;
        Truth {
            servo_delay,
            sample_age: age,
            tau_wc: age + self.td + 0.5 * (self.td - daq_dt),
            tau_cs: servo_delay + 0.5 * daq_dt,
            tau_ws: age + 1.5 * self.td + servo_delay,
            tau_aa: butterworth_group_delay(self.sensors.aa_order, self.sensors.aa_cutoff),
            tau_damping: self.actuator.effects.viscous_damping.map_or(0.0, |c| c.c_w) / k,
        }
    }

    /// The DAQ log so far.
    pub fn daq_log(&self) -> &DaqLog {
        &self.daq
    }

    /// The DAQ log, consuming the plant.
    pub fn into_daq_log(self) -> DaqLog {
        self.daq
    }
}

/// Low-frequency group delay of an analogue Butterworth low-pass of `order` at
/// `cutoff_hz`: `Σ_{k=1..n} sin((2k−1)π/2n) / ω_c` (√2/ω_c for order 2).
pub fn butterworth_group_delay(order: usize, cutoff_hz: f64) -> f64 {
    let n = order as f64;
    let wc = 2.0 * std::f64::consts::PI * cutoff_hz;
    (1..=order)
        .map(|k| ((2 * k - 1) as f64 * std::f64::consts::PI / (2.0 * n)).sin())
        .sum::<f64>()
        / wc
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::paper::{driver_offset, scenario};
    use control::ControllerKind;
    use physics::{Configuration, EeTrajectory, ForceTrajectory};

    fn fast(kind: ControllerKind, seed: u64) -> Scenario {
        let amp = 2.0 * std::f64::consts::PI / 3.0;
        scenario(
            Configuration::Driven,
            EeTrajectory::fast(driver_offset(amp)),
            ForceTrajectory::constant(8.0),
            kind,
            8.0,
            seed,
        )
    }

    #[test]
    fn a_run_is_deterministic_for_its_seed() {
        let a = run(&fast(ControllerKind::Eq21, 5)).unwrap();
        let b = run(&fast(ControllerKind::Eq21, 5)).unwrap();
        assert_eq!(a, b);
        let c = run(&fast(ControllerKind::Eq21, 6)).unwrap();
        assert_ne!(a.daq.f, c.daq.f);
    }

    #[test]
    fn cycle_times_are_the_plants_clock_bit_for_bit() {
        let s = fast(ControllerKind::Eq21, 1);
        let times = s.cycle_times().unwrap();
        let mut p = Plant::new(&s).unwrap();
        let mut k = 0;
        while !p.finished() {
            assert_eq!(p.cycle(), k);
            assert_eq!(times.start(k).to_bits(), p.time().to_bits(), "cycle {k}");
            p.advance();
            k += 1;
        }
        assert!(k > 1000);
    }

    #[test]
    fn logs_have_the_daq_and_cycle_rates() {
        let r = run(&fast(ControllerKind::Eq7, 1)).unwrap();
        assert_eq!(r.daq.t.len(), 8 * 1200);
        assert_eq!(r.cycles.t.len(), 8 * 200);
        assert!((r.daq.dt - 1.0 / 1200.0).abs() < 1e-15);
        assert_eq!(r.held_cycles, 0);
    }

    #[test]
    fn an_ideal_actuator_tracks_a_fixed_end_effector_force() {
        // no effects, no noise, fixed end effector: (7) with the true k and θ0 is exact
        // up to the cable stretch the drum sees and the encoder quantisation
        let mut s = scenario(
            Configuration::FixedEndEffector,
            EeTrajectory::fixed(0.0),
            ForceTrajectory::constant(8.0),
            ControllerKind::Eq7,
            4.0,
            1,
        );
        s.actuator = physics::ActuatorModel::nominal(s.actuator.actuator);
        s.sensors.force_noise_std = 0.0;
        let r = run(&s).unwrap();
        let worst = r
            .daq
            .f
            .iter()
            .skip(100)
            .map(|f| (f - 8.0).abs())
            .fold(0.0, f64::max);
        assert!(worst < 2e-3, "worst error {worst} N");
    }

    #[test]
    fn delay_makes_the_motion_induced_error_of_remark_1() {
        // (7) on the fast trajectory: f̃ ≈ −k·τ·θ̇w, so its amplitude at the
        // trajectory frequency is about k·τ_ws·a
        let s = fast(ControllerKind::Eq7, 2);
        let r = run(&s).unwrap();
        let w = crate::analysis::window(&r.daq.t, 4.0, 8.0);
        let om = 2.0 * std::f64::consts::PI / 4.0;
        let ft = crate::analysis::force_error(&r.daq);
        let a_f = crate::analysis::amplitude(&r.daq.t[w.clone()], &ft[w.clone()], om);
        let v = &r.daq.true_theta_w_dot[w.clone()];
        let a_v = crate::analysis::amplitude(&r.daq.t[w.clone()], v, om);
        let k = s.actuator.actuator.k_theta_r;
        let expect = k * (r.truth.tau_ws + r.truth.tau_damping) * a_v;
        // friction adds its fundamental (4/π)·c_s on top
        assert!(a_f > expect && a_f < expect + 0.06, "{a_f} vs {expect}");
    }

    #[test]
    fn bad_timing_is_a_named_error() {
        let mut s = fast(ControllerKind::Eq7, 1);
        s.td = 0.0051;
        let e = run(&s).unwrap_err().to_string();
        assert!(e.contains("`td`"), "{e}");
        let mut s = fast(ControllerKind::Eq7, 1);
        s.physics_rate = 2000.0;
        assert!(run(&s).unwrap_err().to_string().contains("physics_rate"));
        let mut s = fast(ControllerKind::Eq7, 1);
        s.duration = f64::NAN;
        assert!(run(&s).unwrap_err().to_string().contains("duration"));
        let mut s = fast(ControllerKind::Eq7, 1);
        s.actuator.actuator.k_theta_r = -8.0;
        assert!(run(&s)
            .unwrap_err()
            .to_string()
            .contains("actuator.k_theta_r"));
    }
}
