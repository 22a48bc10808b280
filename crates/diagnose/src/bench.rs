//! The proof on concealed data: recordings from the closed-loop simulator whose true
//! plant has an effect the model given to the tool lacks, across effect sizes, seeds
//! and concealment variants, plus null recordings where the model is right.

use crate::model::{ModelFile, SensorChain};
use crate::recording::Recording;
use crate::search::{diagnose, Diagnosis, Options};
use control::ControllerKind;
use physics::effects::*;
use physics::{
    ActuatorModel, ActuatorParams, Configuration, EeTrajectory, EffectId, ForceTrajectory,
};
use sim::Scenario;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

/// How an effect is concealed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Variant {
    /// Alone, white sensor noise.
    Plain,
    /// With coloured (Gauss-Markov, 0.3 s) force disturbance as large as the noise.
    Coloured,
    /// Mixed with another effect at 1× noise.
    Mixed,
    /// A change late in the run (present only the last 30 %).
    Partial,
    /// Concealed together with an effect whose term is strongly correlated with it.
    Confounded,
    /// The model is right (white noise).
    Null,
    /// The model is right, coloured disturbance.
    NullColoured,
}

impl Variant {
    /// Table label.
    pub fn label(self) -> &'static str {
        match self {
            Variant::Plain => "plain",
            Variant::Coloured => "coloured noise",
            Variant::Mixed => "mixed",
            Variant::Partial => "late change",
            Variant::Confounded => "confounded pair",
            Variant::Null => "null",
            Variant::NullColoured => "null, coloured",
        }
    }
}

/// One concealed-data case.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Case {
    /// Variant.
    pub variant: Variant,
    /// The concealed effect (`None` for null runs).
    pub effect: Option<EffectId>,
    /// Its force contribution RMS in units of the noise RMS.
    pub size: f64,
    /// The second concealed effect of a mixed case.
    pub partner: Option<EffectId>,
}

/// Bench settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BenchConfig {
    /// Seeds per case.
    pub seeds: u64,
    /// Null runs per null variant.
    pub null_seeds: u64,
    /// Recording duration [s].
    pub duration: f64,
    /// Effect sizes (× noise RMS) of the plain variant.
    pub sizes: [f64; 3],
    /// Worker threads.
    pub threads: usize,
    /// Include the concealment variants.
    pub variants: bool,
}

impl Default for BenchConfig {
    fn default() -> Self {
        BenchConfig {
            seeds: 10,
            null_seeds: 40,
            duration: 60.0,
            sizes: [0.3, 1.0, 3.0],
            threads: 2,
            variants: true,
        }
    }
}

/// The scenario every bench recording uses: the paper's rig in Configuration 2, the
/// fast end-effector motion (T = 4 s) and the harmonic force target (9 ± 7 N,
/// T = 10 s) under controller (21), with the nominal actuator as the true plant.
pub fn base_scenario(duration: f64, seed: u64) -> Scenario {
    let amp = 2.0 * std::f64::consts::PI / 3.0;
    let mut s = sim::paper::scenario(
        Configuration::Driven,
        EeTrajectory::fast(sim::paper::driver_offset(amp)),
        ForceTrajectory::harmonic(),
        ControllerKind::Eq21,
        duration,
        seed,
    );
    s.actuator = ActuatorModel::nominal(ActuatorParams::paper());
    s
}

/// The model file the tool is given: the nominal actuator, the paper's DAQ filter.
pub fn nominal_model() -> ModelFile {
    ModelFile {
        actuator: ActuatorParams::paper(),
        effects: Effects::default(),
        sensor: Some(SensorChain::default()),
    }
}

/// Unit-size RMS contributions measured on a null run, to size effects.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Calibration {
    /// Force noise RMS [N] (measured minus true force through the load cell delay).
    pub noise: f64,
    rms_sgn: f64,
    rms_wd: f64,
    rms_wdd: f64,
    rms_angle: f64,
    rms_tilde2: f64,
    rms_winding: f64,
    rms_tilde_late: f64,
    rms_ws: f64,
    rms_angle2: f64,
    rms_stribeck: f64,
    duration: f64,
}

/// The Stribeck speed of concealed Stribeck friction [rad/s] (between grid columns).
pub const STRIBECK_V_ST: f64 = 0.2;

fn angle2_dir() -> (f64, f64) {
    (0.6, -0.8)
}

/// Measures the calibration on a null run.
pub fn calibrate(duration: f64) -> Calibration {
    let s = base_scenario(duration, 999);
    let r = sim::run(&s).expect("the base scenario runs");
    let d = &r.daq;
    let a = ActuatorParams::paper();
    let tf = SensorChain::default().apply(&d.true_f, d.dt);
    let noise = dsp::rms(&d.f.iter().zip(&tf).map(|(a, b)| a - b).collect::<Vec<_>>());
    let n = d.t.len();
    let tilde: Vec<f64> = (0..n)
        .map(|i| d.theta_s[i] - d.theta_w[i] - a.theta_0)
        .collect();
    let (bs, bc) = angle_dir();
    let late = (0.6 * n as f64) as usize;
    let rms_of =
        |f: &dyn Fn(usize) -> f64| ((0..n).map(|i| f(i).powi(2)).sum::<f64>() / n as f64).sqrt();
    let ws = dsp::derivative(&d.theta_s, d.dt);
    Calibration {
        noise,
        rms_sgn: rms_of(&|i| {
            (d.true_theta_w_dot[i] / physics::actuator::FRICTION_SMOOTHING).tanh()
        }),
        rms_wd: rms_of(&|i| d.true_theta_w_dot[i]),
        rms_wdd: rms_of(&|i| d.true_theta_w_ddot[i]),
        rms_angle: rms_of(&|i| bs * d.theta_w[i].sin() + bc * d.theta_w[i].cos()),
        rms_tilde2: rms_of(&|i| tilde[i] * tilde[i]),
        rms_winding: rms_of(&|i| d.true_f[i] * d.theta_w[i] / a.r0),
        rms_tilde_late: rms_of(&|i| if i >= late { tilde[i] } else { 0.0 }),
        rms_ws: dsp::rms(&ws[1..n - 1]),
        rms_angle2: {
            let (s2, c2) = angle2_dir();
            rms_of(&|i| s2 * (2.0 * d.theta_w[i]).sin() + c2 * (2.0 * d.theta_w[i]).cos())
        },
        rms_stribeck: rms_of(&|i| {
            crate::stage::stribeck_shape(d.true_theta_w_dot[i], STRIBECK_V_ST)
        }),
        duration,
    }
}

fn angle_dir() -> (f64, f64) {
    let (a, b) = (-0.2f64, -1.0f64);
    let n = (a * a + b * b).sqrt();
    (a / n, b / n)
}

/// Puts `id` at `size` × noise into the true plant.
pub fn conceal(e: &mut Effects, id: EffectId, size: f64, at_fraction: f64, c: &Calibration) {
    let a = ActuatorParams::paper();
    let amp = size * c.noise;
    match id {
        EffectId::CoulombFriction => {
            e.coulomb_friction = Some(CoulombFriction {
                c_s: amp / c.rms_sgn,
            })
        }
        EffectId::ViscousDamping => {
            e.viscous_damping = Some(ViscousDamping {
                c_w: amp / c.rms_wd,
            })
        }
        EffectId::DrumInertia => {
            e.drum_inertia = Some(DrumInertia {
                inertia: amp / c.rms_wdd,
            })
        }
        EffectId::AngleDependentMoment => {
            let (bs, bc) = angle_dir();
            let g = amp / c.rms_angle;
            e.angle_dependent_moment = Some(AngleDependentMoment {
                b_sin: g * bs,
                b_cos: g * bc,
            })
        }
        EffectId::ForceSensorBias => e.force_sensor_bias = Some(ForceSensorBias { b0: amp }),
        EffectId::SpringNonlinearity => {
            e.spring_nonlinearity = Some(SpringNonlinearity {
                k2: amp / c.rms_tilde2,
            })
        }
        EffectId::WindingRadius => {
            e.winding_radius = Some(WindingRadius {
                k_r: amp / c.rms_winding,
            })
        }
        EffectId::StiffnessChange => {
            // sized on the part after the change at 60 % of the run; scaled for `at`
            let frac = ((1.0 - at_fraction) / 0.4).sqrt();
            e.stiffness_change = Some(StiffnessChange {
                k_theta_r: a.k_theta_r + amp / (c.rms_tilde_late * frac),
                at: at_fraction * c.duration,
                ramp: 0.0,
            })
        }
        EffectId::SpringOffsetChange => {
            e.spring_offset_change = Some(SpringOffsetChange {
                theta_0: a.theta_0 + amp / (a.k_theta_r * (1.0 - at_fraction).sqrt()),
                at: at_fraction * c.duration,
                ramp: 0.0,
            })
        }
        EffectId::Backlash => {
            e.backlash = Some(Backlash {
                b: 2.0 * amp / a.k_theta_r,
            })
        }
        EffectId::ServoDelay => {
            e.servo_delay = Some(ServoDelay {
                tau: a.tau_cs + amp / (a.k_theta_r * c.rms_ws),
            })
        }
        EffectId::StribeckFriction => {
            e.stribeck_friction = Some(StribeckFriction {
                c_st: amp / c.rms_stribeck,
                v_st: STRIBECK_V_ST,
            })
        }
        EffectId::SecondHarmonicMoment => {
            let (s2, c2) = angle2_dir();
            let g = amp / c.rms_angle2;
            e.second_harmonic_moment = Some(SecondHarmonicMoment {
                b2_sin: g * s2,
                b2_cos: g * c2,
            })
        }
    }
}

/// A concealed recording and its true plant.
pub fn make_recording(case: &Case, seed: u64, c: &Calibration) -> (Recording, ActuatorModel) {
    let mut s = base_scenario(c.duration, seed);
    let at = if case.variant == Variant::Partial {
        0.7
    } else {
        0.4
    };
    if let Some(id) = case.effect {
        conceal(&mut s.actuator.effects, id, case.size, at, c);
    }
    if let Some(id) = case.partner {
        conceal(&mut s.actuator.effects, id, 1.0, 0.4, c);
    }
    if matches!(case.variant, Variant::Coloured | Variant::NullColoured) {
        s.actuator.effects.lumped_disturbance = Some(LumpedDisturbance {
            std: c.noise,
            correlation_time: 0.3,
        });
    }
    let r = sim::run(&s).expect("bench scenarios run");
    (Recording::from_daq(&r.daq), s.actuator)
}

/// A run as the stack exports it (`winch export`): one row per control cycle at the
/// cycle start, with the command at the servo input from then on (the one computed in
/// the cycle before, held since) and the DAQ sample the cycle read.
pub fn per_cycle_recording(s: &Scenario, run: &sim::Run) -> Recording {
    let c = &run.cycles;
    let mut r = Recording::default();
    for k in 0..c.t.len() {
        let sample = c.sample[k];
        r.t.push(c.t[k]);
        r.theta_c.push(if k == 0 {
            sample.theta_s
        } else {
            c.theta_c[k - 1]
        });
        r.theta_s.push(sample.theta_s);
        r.theta_w.push(sample.theta_w);
        r.f.push(sample.f);
        r.f_c.push(s.force.value(c.t[k]));
    }
    r
}

/// The outcome of one run.
#[derive(Clone, Debug, PartialEq)]
pub struct Outcome {
    /// The case.
    pub case: Case,
    /// Seed.
    pub seed: u64,
    /// Was the concealed effect named.
    pub named: bool,
    /// Relative parameter error of the concealed effect (worst parameter), if named.
    pub param_error: Option<f64>,
    /// Effects named that were not concealed.
    pub extra: Vec<String>,
    /// Diagnosis wall time [s].
    pub seconds: f64,
}

/// Relative error of a found effect's parameters against the truth, worst parameter:
/// changes (`k_theta_r`, `theta_0`, `tau`) relative to the true change, `at` relative
/// to the true time, the angle moment as a vector.
pub fn param_error(id: EffectId, truth: &ActuatorModel, d: &Diagnosis) -> Option<f64> {
    let f = d.effects.iter().find(|e| e.id == id.as_str())?;
    let tp = truth.effects.params(id)?;
    let a = ActuatorParams::paper();
    let get = |k: &str| f.params.get(k).copied().unwrap_or(f64::NAN);
    let rel = |est: f64, tru: f64, base: f64| ((est - base) / (tru - base) - 1.0).abs();
    Some(match id {
        EffectId::AngleDependentMoment => {
            let (ts, tc) = (tp[0].1, tp[1].1);
            let (es, ec) = (get("b_sin"), get("b_cos"));
            ((es - ts).powi(2) + (ec - tc).powi(2)).sqrt() / (ts * ts + tc * tc).sqrt()
        }
        EffectId::StiffnessChange => rel(get("k_theta_r"), tp[0].1, a.k_theta_r)
            .max((get("at") - tp[1].1).abs() / tp[1].1.max(1e-9)),
        EffectId::SpringOffsetChange => rel(get("theta_0"), tp[0].1, a.theta_0)
            .max((get("at") - tp[1].1).abs() / tp[1].1.max(1e-9)),
        EffectId::ServoDelay => rel(get("tau"), tp[0].1, a.tau_cs),
        EffectId::SecondHarmonicMoment => {
            let (ts, tc) = (tp[0].1, tp[1].1);
            let (es, ec) = (get("b2_sin"), get("b2_cos"));
            ((es - ts).powi(2) + (ec - tc).powi(2)).sqrt() / (ts * ts + tc * tc).sqrt()
        }
        EffectId::StribeckFriction => {
            rel(get("c_st"), tp[0].1, 0.0).max(rel(get("v_st"), tp[1].1, 0.0))
        }
        _ => rel(get(tp[0].0), tp[0].1, 0.0),
    })
    .map(|e| if e.is_finite() { e } else { f64::INFINITY })
}

/// Runs one case and seed.
pub fn run_case(case: &Case, seed: u64, c: &Calibration, opts: &Options) -> Outcome {
    let (rec, truth) = make_recording(case, seed, c);
    let t0 = std::time::Instant::now();
    let d = diagnose(&rec, &nominal_model(), opts, &mut |_| {});
    let seconds = t0.elapsed().as_secs_f64();
    let concealed: Vec<EffectId> = case.effect.into_iter().chain(case.partner).collect();
    let named = case
        .effect
        .is_some_and(|id| d.effects.iter().any(|e| e.id == id.as_str()));
    let param_error = case.effect.and_then(|id| param_error(id, &truth, &d));
    let extra = d
        .effects
        .iter()
        .filter(|e| !concealed.iter().any(|c| c.as_str() == e.id))
        .map(|e| e.id.clone())
        .collect();
    Outcome {
        case: *case,
        seed,
        named,
        param_error,
        extra,
        seconds,
    }
}

/// The cases of a bench.
pub fn cases(cfg: &BenchConfig) -> Vec<Case> {
    let mut v = Vec::new();
    for id in EffectId::ALL {
        for &size in &cfg.sizes {
            v.push(Case {
                variant: Variant::Plain,
                effect: Some(id),
                size,
                partner: None,
            });
        }
    }
    if cfg.variants {
        for id in EffectId::ALL {
            v.push(Case {
                variant: Variant::Coloured,
                effect: Some(id),
                size: 1.0,
                partner: None,
            });
            let partner = if id == EffectId::CoulombFriction {
                EffectId::DrumInertia
            } else {
                EffectId::CoulombFriction
            };
            v.push(Case {
                variant: Variant::Mixed,
                effect: Some(id),
                size: 1.0,
                partner: Some(partner),
            });
        }
        // pairs whose terms are strongly correlated on this motion, concealed together
        // (viscous/coulomb and backlash/coulomb are among the mixed cases above)
        for (a, b) in [
            (EffectId::SpringNonlinearity, EffectId::StiffnessChange),
            (EffectId::AngleDependentMoment, EffectId::WindingRadius),
            (EffectId::DrumInertia, EffectId::ViscousDamping),
            (
                EffectId::SecondHarmonicMoment,
                EffectId::AngleDependentMoment,
            ),
            (EffectId::StribeckFriction, EffectId::ViscousDamping),
        ] {
            v.push(Case {
                variant: Variant::Confounded,
                effect: Some(a),
                size: 1.0,
                partner: Some(b),
            });
        }
        for id in [EffectId::StiffnessChange, EffectId::SpringOffsetChange] {
            for &size in &cfg.sizes[..2] {
                v.push(Case {
                    variant: Variant::Partial,
                    effect: Some(id),
                    size,
                    partner: None,
                });
            }
        }
    }
    v
}

/// Runs all jobs on `threads` workers, reporting completed/total.
pub fn run_all(
    cfg: &BenchConfig,
    c: &Calibration,
    opts: &Options,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Vec<Outcome> {
    let mut jobs: Vec<(Case, u64)> = Vec::new();
    for case in cases(cfg) {
        for seed in 1..=cfg.seeds {
            jobs.push((case, seed));
        }
    }
    for variant in [Variant::Null, Variant::NullColoured] {
        if variant == Variant::NullColoured && !cfg.variants {
            continue;
        }
        for seed in 1..=cfg.null_seeds {
            jobs.push((
                Case {
                    variant,
                    effect: None,
                    size: 0.0,
                    partner: None,
                },
                1000 + seed,
            ));
        }
    }
    let next = AtomicUsize::new(0);
    let out = Mutex::new(Vec::with_capacity(jobs.len()));
    let total = jobs.len();
    std::thread::scope(|s| {
        for _ in 0..cfg.threads.max(1) {
            s.spawn(|| loop {
                let k = next.fetch_add(1, Ordering::Relaxed);
                if k >= total {
                    break;
                }
                let (case, seed) = jobs[k];
                let o = run_case(&case, seed, c, opts);
                let mut g = out.lock().unwrap_or_else(|e| e.into_inner());
                g.push(o);
                progress(g.len(), total);
            });
        }
    });
    let mut v = out.into_inner().unwrap_or_else(|e| e.into_inner());
    v.sort_by(|a, b| {
        let key = |o: &Outcome| {
            (
                o.case.variant,
                o.case.effect,
                o.case.partner,
                o.case.size.to_bits(),
                o.seed,
            )
        };
        key(a).cmp(&key(b))
    });
    v
}

/// One table row.
#[derive(Clone, Debug, PartialEq)]
pub struct Row {
    /// The case.
    pub case: Case,
    /// Runs.
    pub runs: usize,
    /// Fraction of runs naming the effect.
    pub recovery: f64,
    /// Fraction of runs naming it with every parameter within 30 %.
    pub within_30: f64,
    /// Median relative parameter error of the runs that named it.
    pub median_error: f64,
    /// Fraction of runs naming any effect not concealed.
    pub extra: f64,
}

/// Aggregates outcomes by case.
pub fn table(outcomes: &[Outcome]) -> Vec<Row> {
    let mut rows: Vec<Row> = Vec::new();
    let mut i = 0;
    while i < outcomes.len() {
        let c = outcomes[i].case;
        let mut j = i;
        while j < outcomes.len() && outcomes[j].case == c {
            j += 1;
        }
        let g = &outcomes[i..j];
        let n = g.len() as f64;
        let mut errs: Vec<f64> = g
            .iter()
            .filter(|o| o.named)
            .filter_map(|o| o.param_error)
            .collect();
        errs.sort_by(|a, b| a.total_cmp(b));
        rows.push(Row {
            case: c,
            runs: g.len(),
            recovery: g.iter().filter(|o| o.named).count() as f64 / n,
            within_30: g
                .iter()
                .filter(|o| o.named && o.param_error.is_some_and(|e| e <= 0.3))
                .count() as f64
                / n,
            median_error: errs.get(errs.len() / 2).copied().unwrap_or(f64::NAN),
            extra: g.iter().filter(|o| !o.extra.is_empty()).count() as f64 / n,
        });
        i = j;
    }
    rows
}

/// The table as text.
pub fn format_table(rows: &[Row], c: &Calibration) -> String {
    let mut s = format!(
        "noise RMS {:.4} N (load cell noise through its 200 Hz filter); sizes are the effect's force RMS in units of it\n\n",
        c.noise
    );
    s.push_str("| variant | effect | partner | size | runs | named | params ≤30 % | median param err | other effects named |\n|---|---|---|---|---|---|---|---|---|\n");
    for r in rows {
        s.push_str(&format!(
            "| {} | {} | {} | {:.1}× | {} | {:.0} % | {:.0} % | {} | {:.0} % |\n",
            r.case.variant.label(),
            r.case.effect.map_or("—", |e| e.as_str()),
            r.case.partner.map_or("", |e| e.as_str()),
            r.case.size,
            r.runs,
            100.0 * r.recovery,
            100.0 * r.within_30,
            if r.median_error.is_finite() {
                format!("{:.1} %", 100.0 * r.median_error)
            } else {
                "—".into()
            },
            100.0 * r.extra
        ));
    }
    s
}

/// Targets: effects of at least 0.3× noise named in ≥ 90 % of seeds with parameters
/// within 30 %; null runs name an effect in ≤ 5 %.
pub fn verdict(rows: &[Row]) -> String {
    let mut s = String::from("\nTargets (plain variant, size ≥ 0.3×: named ≥ 90 % with params ≤ 30 % in ≥ 90 %; null: ≤ 5 % name any effect):\n");
    let mut all = true;
    for r in rows {
        let ok = match r.case.variant {
            Variant::Plain if r.case.size >= 0.3 => r.recovery >= 0.9 && r.within_30 >= 0.9,
            Variant::Null | Variant::NullColoured => r.extra <= 0.05,
            _ => continue,
        };
        all &= ok;
        if !ok {
            s.push_str(&format!(
                "  MISSED: {} {} {:.1}×: named {:.0} %, params ≤30 % {:.0} %, other effects named {:.0} %\n",
                r.case.variant.label(),
                r.case.effect.map_or("—", |e| e.as_str()),
                r.case.size,
                100.0 * r.recovery,
                100.0 * r.within_30,
                100.0 * r.extra
            ));
        }
    }
    if all {
        s.push_str("  all met\n");
    }
    s
}

/// The speed benchmark's numbers.
#[derive(Clone, Debug, PartialEq)]
pub struct SpeedResult {
    /// Rows of the CSV.
    pub rows: usize,
    /// Bytes of the CSV.
    pub bytes: u64,
    /// Wall time of each run (read CSV + diagnose) [s].
    pub runs: Vec<f64>,
    /// Median [s].
    pub median: f64,
    /// Peak resident memory during the runs [MiB] (VmHWM after resetting it).
    pub peak_mib: f64,
    /// Whether the peak could be reset before the runs (else it includes generation).
    pub peak_reset: bool,
    /// Effects found (a sanity check that the run did its work).
    pub found: Vec<String>,
}

impl SpeedResult {
    /// One paragraph.
    pub fn text(&self) -> String {
        format!(
            "speed: {} rows ({:.0} MB CSV), read + diagnose, {} runs: {} s; median {:.2} s (target ≤ 10 s); peak RSS {:.0} MiB{} (target ≤ 2048 MiB); found {:?}",
            self.rows,
            self.bytes as f64 / 1e6,
            self.runs.len(),
            self.runs.iter().map(|r| format!("{r:.2}")).collect::<Vec<_>>().join(", "),
            self.median,
            self.peak_mib,
            if self.peak_reset { "" } else { " (includes generating the recording)" },
            self.found
        )
    }
}

fn vm_hwm_kib() -> Option<f64> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    let l = s.lines().find(|l| l.starts_with("VmHWM:"))?;
    l.split_whitespace().nth(1)?.parse().ok()
}

/// Simulates `rows` rows at 1 kHz (coulomb friction and coloured noise concealed),
/// writes them as CSV, and times `runs` runs of reading and diagnosing it.
pub fn speed(rows: usize, runs: usize, log: &mut dyn FnMut(&str)) -> Result<SpeedResult, String> {
    let path = std::env::temp_dir().join(format!("diagnose-speed-{rows}.csv"));
    let duration = rows as f64 / 1000.0;
    {
        log(&format!("simulating {duration:.0} s at 1 kHz ..."));
        let mut s = base_scenario(duration, 7);
        s.sensors.daq_rate = 1000.0;
        s.physics_rate = 2000.0;
        s.actuator.effects.coulomb_friction = Some(CoulombFriction { c_s: 0.01 });
        s.actuator.effects.lumped_disturbance = Some(LumpedDisturbance {
            std: 0.005,
            correlation_time: 0.3,
        });
        let r = sim::run(&s).map_err(|e| e.to_string())?;
        let rec = Recording::from_daq(&r.daq);
        drop(r);
        log(&format!(
            "writing {} rows to {} ...",
            rec.len(),
            path.display()
        ));
        std::fs::write(&path, rec.to_csv()).map_err(|e| format!("{}: {e}", path.display()))?;
    }
    let peak_reset = std::fs::write("/proc/self/clear_refs", "5").is_ok();
    let bytes = std::fs::metadata(&path).map(|m| m.len()).unwrap_or(0);
    let mut times = Vec::new();
    let mut found = Vec::new();
    for k in 0..runs {
        let t0 = std::time::Instant::now();
        let rec = Recording::read_csv(&path).map_err(|e| e.to_string())?;
        let d = diagnose(&rec, &nominal_model(), &Options::default(), &mut |_| {});
        let dt = t0.elapsed().as_secs_f64();
        log(&format!("run {}: {dt:.2} s", k + 1));
        times.push(dt);
        found = d.effects.iter().map(|e| e.id.clone()).collect();
    }
    let _ = std::fs::remove_file(&path);
    let mut sorted = times.clone();
    sorted.sort_by(|a, b| a.total_cmp(b));
    Ok(SpeedResult {
        rows,
        bytes,
        median: sorted[sorted.len() / 2],
        runs: times,
        peak_mib: vm_hwm_kib().unwrap_or(f64::NAN) / 1024.0,
        peak_reset,
        found,
    })
}
