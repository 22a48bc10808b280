//! The model run stage by stage on the recording's own inputs: the servo stage
//! θc → θs and the transmission stage (θs, θw) → f, and the named candidate terms
//! of the force residual as columns, accumulated per time segment in one pass.

// Per-row loops index several parallel signal arrays at once.
#![allow(clippy::needless_range_loop)]

use crate::model::ModelFile;
use crate::recording::Recording;
use physics::{ActuatorModel, DrumState};

/// Base columns of the force residual regression (one value per row).
pub mod col {
    /// `−(r0/r)·tanh(θ̇w/ε)`: Coulomb friction, coefficient `c_s`.
    pub const COULOMB: usize = 0;
    /// `−(r0/r)·θ̇w`: viscous damping, `c_w`.
    pub const VISCOUS: usize = 1;
    /// `−(r0/r)·θ̈w`: drum inertia, `inertia`.
    pub const INERTIA: usize = 2;
    /// `(r0/r)·sin θw`: `b_sin`.
    pub const SIN: usize = 3;
    /// `(r0/r)·cos θw`: `b_cos`.
    pub const COS: usize = 4;
    /// `1`: load cell bias `b0`.
    pub const BIAS: usize = 5;
    /// `(r0/r)·θ̃²`: `k2`.
    pub const K2: usize = 6;
    /// `−f_nom·θw/r`: first-order winding radius, `Δk_r`.
    pub const WINDING: usize = 7;
    /// `(r0/r)·θ̃`: stiffness change `Δk_θ,r` (gated by `at`).
    pub const STIFFNESS: usize = 8;
    /// `−(r0/r)·k_θ,r(t)`: offset change `Δθ0` (gated by `at`).
    pub const OFFSET: usize = 9;
    /// `−(r0/r)·k·θ̇s`: sub-sample timing of the sampled shaft staircase (nuisance), `δ` [s].
    pub const SKEW: usize = 10;
    /// `(r0/r)·sin 2θw`: `b2_sin`.
    pub const SIN2: usize = 11;
    /// `(r0/r)·cos 2θw`: `b2_cos`.
    pub const COS2: usize = 12;
    /// `−(r0/r)·exp(−(θ̇w/v)²)·tanh(θ̇w/ε)` for `v = STRIBECK_SPEEDS[k]`: `c_st`.
    pub const STRIBECK: [usize; 3] = [13, 14, 15];
    /// The force residual `f − f_model` (the target).
    pub const Y: usize = 16;
    /// The backlash term `(r0/r)·k·(θ_spring(b) − θ_spring(b_model))` for the current `b`
    /// (or a refined Stribeck column).
    pub const Z: usize = 17;
    /// Number of accumulated variables.
    pub const M: usize = 18;
    /// Number of regressor columns.
    pub const COLUMNS: usize = 16;
}

/// The Stribeck speeds of the candidate columns [rad/s] (profiled, then refined).
pub const STRIBECK_SPEEDS: [f64; 3] = [0.04, 0.12, 0.36];

/// The Stribeck shape `exp(−(θ̇w/v)²)·tanh(θ̇w/ε)` (sign of the speed, decaying with
/// it): the physics force law's own, so the columns fit what the simulator applies.
pub use physics::actuator::stribeck_shape;

/// A Stribeck column for speed `v`, through the load cell chain.
pub fn stribeck_column(rec: &Recording, am: &ActuatorModel, s: &Signals, v: f64) -> Vec<f64> {
    let r0 = am.actuator.r0;
    let c: Vec<f64> = (0..rec.len())
        .map(|i| -r0 / am.radius(rec.theta_w[i], rec.f[i]) * stribeck_shape(s.wd[i], v))
        .collect();
    s.filter(&c)
}

/// Signals derived from the recording and the model.
#[derive(Clone, Debug, Default)]
pub struct Signals {
    /// Sample interval [s].
    pub dt: f64,
    /// Time [s].
    pub t: Vec<f64>,
    /// Smoothed drum speed [rad/s].
    pub wd: Vec<f64>,
    /// Smoothed drum acceleration [rad/s²].
    pub wdd: Vec<f64>,
    /// Smoothed shaft speed [rad/s].
    pub sd: Vec<f64>,
    /// Spring deflection `θ̃ = θ_spring − θw − θ0(t)` of the model [rad].
    pub tilde: Vec<f64>,
    /// Model force at the drum (before the load cell) [N].
    pub f_raw: Vec<f64>,
    /// Model force, delayed by the load cell filter [N].
    pub f_model: Vec<f64>,
    /// Force residual `f − f_model` [N].
    pub resid: Vec<f64>,
    /// The load cell chain applied to the model terms.
    pub chain: crate::model::SensorChain,
    /// Whether the model force has the shaft between rows rebuilt from the servo model
    /// ([`filter_shaft_between_rows`]): then the `col::SKEW` coefficient is the servo
    /// delay's change (or an encoder sampling skew; the force cannot tell them apart).
    pub shaft_between_rows: bool,
}

/// The zero-phase smoothing cut-off for the drum derivatives [Hz] at sample rate `fs`.
pub fn smoothing_cutoff(fs: f64) -> f64 {
    (0.2 * fs).min(25.0)
}

/// `x(t − d·dt)` by linear interpolation, held at the first sample before the start.
pub fn delay_samples(x: &[f64], d: f64) -> Vec<f64> {
    if d <= 0.0 {
        return x.to_vec();
    }
    let n = x.len();
    let i0 = d.floor() as usize;
    let fr = d - i0 as f64;
    (0..n)
        .map(|i| {
            if i < i0 + 1 {
                x[0]
            } else {
                let a = x[i - i0];
                let b = x[i - i0 - 1];
                a + fr * (b - a)
            }
        })
        .collect()
}

/// The spring end after a dead band of full width `b`, driven by the shaft `theta_s`.
pub fn backlash(theta_s: &[f64], b: f64) -> Vec<f64> {
    let half = 0.5 * b;
    let mut end = theta_s.first().copied().unwrap_or(0.0);
    theta_s
        .iter()
        .map(|&p| {
            if half <= 0.0 {
                end = p;
            } else if p - end > half {
                end = p - half;
            } else if end - p > half {
                end = p + half;
            }
            end
        })
        .collect()
}

impl Signals {
    /// Filter steps per row of the load cell chain on the model terms: the servo's
    /// delay line steps when the shaft is rebuilt between rows, else one.
    pub fn substeps(&self) -> usize {
        if self.shaft_between_rows {
            servo_substeps(self.dt).unwrap_or(1)
        } else {
            1
        }
    }

    /// The load cell chain on a model term, as on the model force: between rows (the
    /// term linear between them) when the shaft is rebuilt there, else [`crate::model::SensorChain::apply`].
    pub fn filter(&self, x: &[f64]) -> Vec<f64> {
        if self.shaft_between_rows {
            filter_between_rows(x, &self.chain, self.dt, self.substeps())
        } else {
            self.chain.apply(x, self.dt)
        }
    }

    /// Runs the transmission stage of `model` on the recording: smoothing of θw,
    /// derivatives, the model force through eq. (5) and the load cell delay.
    pub fn new(rec: &Recording, model: &ModelFile) -> Signals {
        let am = model.actuator_model();
        let dt = rec.dt();
        let fs = 1.0 / dt;
        let ws = dsp::filtfilt(2, smoothing_cutoff(fs), fs, &rec.theta_w)
            .unwrap_or_else(|_| rec.theta_w.clone());
        let wd = dsp::derivative(&ws, dt);
        let wdd = dsp::derivative(&wd, dt);
        let ss = dsp::filtfilt(2, smoothing_cutoff(fs), fs, &rec.theta_s)
            .unwrap_or_else(|_| rec.theta_s.clone());
        let sd = dsp::derivative(&ss, dt);
        let spring = match am.effects.backlash {
            Some(b) => backlash(&rec.theta_s, b.b),
            None => rec.theta_s.clone(),
        };
        let n = rec.len();
        let mut tilde = Vec::with_capacity(n);
        let mut f_model = Vec::with_capacity(n);
        for i in 0..n {
            let t = rec.t[i];
            let q = DrumState {
                theta_spring: spring[i],
                theta_w: rec.theta_w[i],
                theta_w_dot: wd[i],
            };
            tilde.push(spring[i] - rec.theta_w[i] - am.theta_0_at(t));
            f_model.push(am.force(t, &q, wdd[i], rec.f[i], 0.0));
        }
        let chain = model.sensor_chain();
        let f_raw = f_model;
        let gain = shaft_gain(rec, &am);
        let between = match am.effects.backlash {
            None => {
                filter_shaft_between_rows(rec, &chain, &f_raw, &spring, &gain, am.servo_delay())
            }
            Some(_) => None,
        };
        let shaft_between_rows = between.is_some();
        let f_model = between
            .unwrap_or_else(|| chain.apply_held(&f_raw, &spring, &gain, held_since(rec, &am), dt));
        let resid = rec.f.iter().zip(&f_model).map(|(f, m)| f - m).collect();
        Signals {
            dt,
            t: rec.t.clone(),
            wd,
            wdd,
            sd,
            tilde,
            f_raw,
            f_model,
            resid,
            chain,
            shaft_between_rows,
        }
    }

    /// Force of `model` on the recording (for re-simulation with a corrected model).
    pub fn force_of(rec: &Recording, model: &ModelFile, wd: &[f64], wdd: &[f64]) -> Vec<f64> {
        let am = model.actuator_model();
        let spring = match am.effects.backlash {
            Some(b) => backlash(&rec.theta_s, b.b),
            None => rec.theta_s.clone(),
        };
        let f: Vec<f64> = (0..rec.len())
            .map(|i| {
                let q = DrumState {
                    theta_spring: spring[i],
                    theta_w: rec.theta_w[i],
                    theta_w_dot: wd[i],
                };
                am.force(rec.t[i], &q, wdd[i], rec.f[i], 0.0)
            })
            .collect();
        let gain = shaft_gain(rec, &am);
        let chain = model.sensor_chain();
        let between = match am.effects.backlash {
            None => filter_shaft_between_rows(rec, &chain, &f, &spring, &gain, am.servo_delay()),
            Some(_) => None,
        };
        between
            .unwrap_or_else(|| chain.apply_held(&f, &spring, &gain, held_since(rec, &am), rec.dt()))
    }
}

/// `∂f/∂θs = (r0/r)·k_θ,r(t)` at every row.
pub fn shaft_gain(rec: &Recording, am: &ActuatorModel) -> Vec<f64> {
    let r0 = am.actuator.r0;
    (0..rec.len())
        .map(|i| r0 / am.radius(rec.theta_w[i], rec.f[i]) * am.k_theta_r_at(rec.t[i]))
        .collect()
}

/// On one row per control cycle, how long before each row time the drive's held shaft
/// staircase last stepped, by the model's delay (`m·Δ − τ`, in `(0, Δ]`); `None` for
/// recordings that sample faster than the command changes.
pub fn held_since(rec: &Recording, am: &ActuatorModel) -> Option<f64> {
    if Hold::detect(&rec.theta_c) != Hold::Cycle {
        return None;
    }
    let dt = rec.dt();
    let tau = am.servo_delay();
    let m = hold_lag(tau, dt).max(1);
    Some((m as f64 * dt - tau).clamp(1e-6 * dt, dt))
}

/// The load cell filter run at `m` steps per row on `x` linear between the rows, read
/// at the row times (the first row as the filter at rest there).
pub fn filter_between_rows(
    x: &[f64],
    chain: &crate::model::SensorChain,
    dt: f64,
    m: usize,
) -> Vec<f64> {
    let Some(&x0) = x.first() else {
        return Vec::new();
    };
    let Ok(mut f) = dsp::Butterworth::lowpass(chain.aa_order, chain.aa_cutoff, m as f64 / dt)
    else {
        return chain.apply(x, dt);
    };
    f.reset_to(x0);
    let mut out = Vec::with_capacity(x.len());
    out.push(x0);
    for w in x.windows(2) {
        let mut z = 0.0;
        for p in 1..=m {
            z = f.process(w[0] + p as f64 / m as f64 * (w[1] - w[0]));
        }
        out.push(z);
    }
    out
}

/// How many steps of the servo's delay line fall in one row interval: the model's
/// servo delay is the simulator's `physics::DelayLine` at its physics rate, so the
/// shaft between rows is rebuilt on that grid (when it divides the row interval).
pub fn servo_substeps(dt: f64) -> Option<usize> {
    let m = sim::paper::PHYSICS_RATE * dt;
    let r = m.round();
    (r >= 1.0 && (m - r).abs() < 1e-6 && r <= 64.0).then_some(r as usize)
}

/// The model force through the load cell on rows that sample a held command changing
/// every whole number of rows (a DAQ phase-locked to the control cycle, the cycles at
/// whole multiples of the cycle time on the recording's clock), with the shaft between
/// the rows rebuilt from the servo model: the held command through a delay line of
/// `tau` (as `physics::DelayLine`); the rest of the force linear between rows. The
/// filter runs at the delay line's rate and is read at the row times, as the load cell
/// is sampled by the DAQ. A servo delay other than `tau` then shows in the residual as
/// the `col::SKEW` term with coefficient `Δτ` (to first order: within about a row).
/// `None` when the recording is not of that form, or when the rebuilt shaft is not the
/// measured one within a row of shift (a larger change is the servo stage's to find):
/// then [`crate::model::SensorChain::apply_held`].
pub fn filter_shaft_between_rows(
    rec: &Recording,
    chain: &crate::model::SensorChain,
    f_raw: &[f64],
    shaft: &[f64],
    gain: &[f64],
    tau: f64,
) -> Option<Vec<f64>> {
    let Hold::Sampled { rows_per_change } = Hold::detect(&rec.theta_c) else {
        return None;
    };
    let r = rows_per_change.round();
    let n = rec.len();
    let dt = rec.dt();
    let m = servo_substeps(dt)?;
    if r < 2.0 || (rows_per_change - r).abs() > 0.01 || chain.aa_order == 0 || n < 2 {
        return None;
    }
    let period = r * dt;
    let t0 = rec.t[0];
    let eps = 1e-6 * dt;
    // every command change must lie in a row interval holding a cycle boundary
    let mut bad = 0usize;
    let mut changes = 0usize;
    for j in 1..n {
        if rec.theta_c[j] != rec.theta_c[j - 1] {
            changes += 1;
            let k = ((rec.t[j] + eps) / period).floor();
            if k * period <= rec.t[j - 1] + eps {
                bad += 1;
            }
        }
    }
    if changes < 10 || bad * 100 > changes {
        return None;
    }
    let h = dt / m as f64;
    let mut f = dsp::Butterworth::lowpass(chain.aa_order, chain.aa_cutoff, 1.0 / h).ok()?;
    // the command in force at time x: the one the first row at or after its cycle start shows
    let held = |x: f64| -> f64 {
        let b = ((x + eps) / period).floor() * period;
        let j = ((b - t0) / dt - 1e-6).ceil();
        if j <= 0.0 {
            rec.theta_c[0]
        } else {
            rec.theta_c[(j as usize).min(n - 1)]
        }
    };
    let back = (tau.max(0.0) / h - 1.0).max(0.0);
    let bi = back.floor() as usize;
    let frac = back - bi as f64;
    let len = bi + 2;
    let mut buf = vec![rec.theta_c[0]; len];
    let mut head = 0usize;
    let mut line = |x: f64| -> f64 {
        head = (head + 1) % len;
        buf[head] = x;
        let a = buf[(head + len - bi) % len];
        if frac == 0.0 {
            a
        } else {
            a + frac * (buf[(head + len - bi - 1) % len] - a)
        }
    };
    // the model shaft at the sub-steps: sub-step q covers [t0 − dt + q·h, t0 − dt + (q+1)·h),
    // row j's interval (t_{j−1}, t_j] is sub-steps j·m .. (j+1)·m − 1
    let y: Vec<f64> = (0..(n * m + m))
        .map(|q| line(held(t0 - dt + q as f64 * h)))
        .collect();
    let at_row = |j: usize| y[(j + 1) * m - 1];
    // consistent with the measured shaft: its samples are the model's, shifted by at most
    // one row (a larger change is the servo stage's to find)
    let steps: f64 = (1..n).map(|j| (shaft[j] - shaft[j - 1]).powi(2)).sum();
    let mis = |s: isize| -> f64 {
        (1..n - 1)
            .map(|j| (shaft[j] - at_row((j as isize + s) as usize)).powi(2))
            .sum()
    };
    let best = mis(-1).min(mis(0)).min(mis(1));
    if !(steps > 0.0 && best < 0.25 * steps) {
        return None;
    }
    let mut out = Vec::with_capacity(n);
    f.reset_to(f_raw[0]);
    out.push(f_raw[0]);
    let smooth = |i: usize| f_raw[i] - gain[i] * shaft[i];
    for j in 1..n {
        let mut z = 0.0;
        for p in 1..=m {
            let a = p as f64 / m as f64;
            let sm = smooth(j - 1) + a * (smooth(j) - smooth(j - 1));
            let g = gain[j - 1] + a * (gain[j] - gain[j - 1]);
            z = f.process(sm + g * y[j * m + p - 1]);
        }
        out.push(z);
    }
    Some(out)
}

/// The base column values of the candidate terms at every row, through the load cell
/// chain: `col::COULOMB .. col::COLUMNS`.
pub fn columns(rec: &Recording, am: &ActuatorModel, s: &Signals) -> Vec<Vec<f64>> {
    let n = rec.len();
    let mut c: Vec<Vec<f64>> = (0..col::COLUMNS).map(|_| Vec::with_capacity(n)).collect();
    let r0 = am.actuator.r0;
    // the shaft staircase's own derivative: its timing shows at the steps
    let raw_sd = dsp::derivative(&rec.theta_s, s.dt);
    for i in 0..n {
        let r = am.radius(rec.theta_w[i], rec.f[i]);
        let sc = r0 / r;
        let w = rec.theta_w[i];
        let tl = s.tilde[i];
        c[col::COULOMB].push(-sc * (s.wd[i] / physics::actuator::FRICTION_SMOOTHING).tanh());
        c[col::VISCOUS].push(-sc * s.wd[i]);
        c[col::INERTIA].push(-sc * s.wdd[i]);
        c[col::SIN].push(sc * w.sin());
        c[col::COS].push(sc * w.cos());
        c[col::BIAS].push(1.0);
        c[col::K2].push(sc * tl * tl);
        c[col::WINDING].push(-s.f_raw[i] * w / r);
        c[col::STIFFNESS].push(sc * tl);
        c[col::OFFSET].push(-sc * am.k_theta_r_at(rec.t[i]));
        c[col::SKEW].push(-sc * am.k_theta_r_at(rec.t[i]) * raw_sd[i]);
        c[col::SIN2].push(sc * (2.0 * w).sin());
        c[col::COS2].push(sc * (2.0 * w).cos());
        for (k, &v) in STRIBECK_SPEEDS.iter().enumerate() {
            c[col::STRIBECK[k]].push(-sc * stribeck_shape(s.wd[i], v));
        }
    }
    for v in c.iter_mut() {
        *v = s.filter(v);
    }
    c
}

/// Segment boundaries: `segments` contiguous, nearly equal row ranges.
pub fn segment_bounds(n: usize, segments: usize) -> Vec<usize> {
    (0..=segments).map(|k| k * n / segments).collect()
}

/// Per-segment Gram matrices `Σ v vᵀ` of the variables `[columns..., y, z]`.
#[derive(Clone, Debug)]
pub struct SegmentGrams {
    /// Row ranges of the segments (`bounds[k]..bounds[k+1]`).
    pub bounds: Vec<usize>,
    /// `g[seg][i*M + j]`.
    pub g: Vec<[f64; col::M * col::M]>,
}

impl SegmentGrams {
    /// Accumulates in one pass over the rows; `z` may be empty (then zero).
    pub fn accumulate(cols: &[Vec<f64>], y: &[f64], bounds: Vec<usize>) -> SegmentGrams {
        let mut g = vec![[0.0; col::M * col::M]; bounds.len() - 1];
        const NB: usize = col::Y + 1;
        for (s, gs) in g.iter_mut().enumerate() {
            let mut acc = [0.0f64; NB * NB];
            for i in bounds[s]..bounds[s + 1] {
                let mut v = [0.0f64; NB];
                for (k, c) in cols.iter().enumerate() {
                    v[k] = c[i];
                }
                v[col::Y] = y[i];
                for a in 0..NB {
                    let va = v[a];
                    for b in a..NB {
                        acc[a * NB + b] += va * v[b];
                    }
                }
            }
            for a in 0..NB {
                for b in a..NB {
                    gs[a * col::M + b] = acc[a * NB + b];
                    gs[b * col::M + a] = acc[a * NB + b];
                }
            }
        }
        SegmentGrams { bounds, g }
    }

    /// Sets the `z` variable's row of every segment from a column.
    pub fn set_z(&mut self, cols: &[Vec<f64>], y: &[f64], z: &[f64]) {
        for (s, gs) in self.g.iter_mut().enumerate() {
            let mut acc = [0.0f64; col::M];
            for i in self.bounds[s]..self.bounds[s + 1] {
                let zi = z[i];
                for (k, c) in cols.iter().enumerate() {
                    acc[k] += zi * c[i];
                }
                acc[col::Y] += zi * y[i];
                acc[col::Z] += zi * zi;
            }
            for k in 0..col::M {
                gs[col::Z * col::M + k] = acc[k];
                gs[k * col::M + col::Z] = acc[k];
            }
        }
    }

    /// Number of segments.
    pub fn len(&self) -> usize {
        self.g.len()
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.g.is_empty()
    }

    /// A copy whose `z` row is taken from precomputed per-segment rows.
    pub fn with_z_rows(&self, rows: &[[f64; col::M]]) -> SegmentGrams {
        let mut c = self.clone();
        for (gs, r) in c.g.iter_mut().zip(rows) {
            for k in 0..col::M {
                gs[col::Z * col::M + k] = r[k];
                gs[k * col::M + col::Z] = r[k];
            }
        }
        c
    }
}

/// Per-segment `z` rows (`Σ z·v_k`) for one backlash column.
pub fn z_rows(cols: &[Vec<f64>], y: &[f64], z: &[f64], bounds: &[usize]) -> Vec<[f64; col::M]> {
    (0..bounds.len() - 1)
        .map(|s| {
            let mut acc = [0.0f64; col::M];
            for i in bounds[s]..bounds[s + 1] {
                let zi = z[i];
                if zi == 0.0 {
                    continue;
                }
                for (k, c) in cols.iter().enumerate() {
                    acc[k] += zi * c[i];
                }
                acc[col::Y] += zi * y[i];
                acc[col::Z] += zi * zi;
            }
            acc
        })
        .collect()
}

/// Per backlash width of `grid`, the per-segment `z` rows (`Σ z·v_k`), in one pass over
/// the rows for the whole grid (each width keeps its own dead-band and filter state).
pub fn z_rows_grid(
    rec: &Recording,
    am: &ActuatorModel,
    s: &Signals,
    cols: &[Vec<f64>],
    bounds: &[usize],
    grid: &[f64],
) -> Vec<Vec<[f64; col::M]>> {
    let n = rec.len();
    let base = match am.effects.backlash {
        Some(x) => backlash(&rec.theta_s, x.b),
        None => rec.theta_s.clone(),
    };
    let r0 = am.actuator.r0;
    let gain: Vec<f64> = (0..n)
        .map(|i| r0 / am.radius(rec.theta_w[i], rec.f[i]) * am.k_theta_r_at(rec.t[i]))
        .collect();
    let nb = grid.len();
    let fs = 1.0 / s.dt;
    // as the model force: the filter between rows when the shaft is rebuilt there
    let sub = s.substeps();
    let use_filter = s.chain.aa_order > 0 && s.chain.aa_cutoff < 0.45 * fs;
    let mut filters: Vec<Option<dsp::Butterworth>> = (0..nb)
        .map(|_| {
            use_filter
                .then(|| {
                    dsp::Butterworth::lowpass(s.chain.aa_order, s.chain.aa_cutoff, fs * sub as f64)
                        .ok()
                })
                .flatten()
        })
        .collect();
    let mut prev_raw = vec![0.0; nb];
    for f in filters.iter_mut().flatten() {
        f.reset_to(0.0);
    }
    // without a resolvable filter: the group delay, as whole samples (rounded)
    let lag = if use_filter || s.chain.aa_order == 0 {
        0
    } else {
        (s.chain.group_delay() / s.dt).round() as usize
    };
    let mut end: Vec<f64> = vec![rec.theta_s.first().copied().unwrap_or(0.0); nb];
    let half: Vec<f64> = grid.iter().map(|b| 0.5 * b).collect();
    let mut hist: Vec<Vec<f64>> = vec![vec![0.0; lag + 1]; nb];
    let mut out: Vec<Vec<[f64; col::M]>> = vec![vec![[0.0; col::M]; bounds.len() - 1]; nb];
    let mut seg = 0;
    for i in 0..n {
        while i >= bounds[seg + 1] {
            seg += 1;
        }
        let p = rec.theta_s[i];
        let mut v = [0.0f64; col::M];
        for (k, c) in cols.iter().enumerate() {
            v[k] = c[i];
        }
        v[col::Y] = s.resid[i];
        for k in 0..nb {
            let e = &mut end[k];
            if p - *e > half[k] {
                *e = p - half[k];
            } else if *e - p > half[k] {
                *e = p + half[k];
            }
            let raw = gain[i] * (*e - base[i]);
            let z = match &mut filters[k] {
                Some(f) => {
                    let mut z = 0.0;
                    for q in 1..=sub {
                        let a = q as f64 / sub as f64;
                        z = f.process(prev_raw[k] + a * (raw - prev_raw[k]));
                    }
                    prev_raw[k] = raw;
                    z
                }
                None if lag > 0 => {
                    let h = &mut hist[k];
                    let slot = i % (lag + 1);
                    let old = if i >= lag { h[slot] } else { 0.0 };
                    h[slot] = raw;
                    old
                }
                None => raw,
            };
            if z == 0.0 {
                continue;
            }
            let acc = &mut out[k][seg];
            for j in 0..col::Y + 1 {
                acc[j] += z * v[j];
            }
            acc[col::Z] += z * z;
        }
    }
    out
}

/// The backlash column for full width `b` against the model's spring end.
pub fn backlash_column(rec: &Recording, am: &ActuatorModel, s: &Signals, b: f64) -> Vec<f64> {
    let base = match am.effects.backlash {
        Some(x) => backlash(&rec.theta_s, x.b),
        None => rec.theta_s.clone(),
    };
    let se = backlash(&rec.theta_s, b);
    let r0 = am.actuator.r0;
    let z: Vec<f64> = (0..rec.len())
        .map(|i| {
            let sc = r0 / am.radius(rec.theta_w[i], rec.f[i]);
            sc * am.k_theta_r_at(rec.t[i]) * (se[i] - base[i])
        })
        .collect();
    s.filter(&z)
}

/// How the recorded `θc` stands for the command the drive holds (zero-order hold).
///
/// The drive takes a new command at each control cycle start and holds it over the
/// cycle; the servo delays that staircase by `τ` (paper eq. (1), `crates/physics`'s
/// `DelayLine` at the physics step, `h(s) = 1` on the paper's rig). A recording either
/// has one row per control cycle whose `θc` is that held command from the row time on
/// (the stack's export: the drive's target at the cycle start, held since), or samples
/// the held command faster than it changes (a DAQ log), so that each change happened
/// somewhere in the row interval before the first row that shows it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Hold {
    /// One row per control cycle: `θc(t) = θc[j]` for `t_j ≤ t < t_{j+1}`.
    Cycle,
    /// Rows sample the held command, which changes about every `rows_per_change` rows;
    /// a change lies in `(t_{j−1}, t_j]`, modelled by its conditional mean (linear
    /// over that one interval, flat elsewhere).
    Sampled {
        /// Mean rows between command changes.
        rows_per_change: f64,
    },
}

impl Hold {
    /// Detects the form from the command column: where the command changes at
    /// consecutive rows (the median gap between changes is one row), the rows are the
    /// control cycles; a command that stays for several rows between changes is sampled.
    pub fn detect(theta_c: &[f64]) -> Hold {
        let idx: Vec<usize> = (1..theta_c.len())
            .filter(|&i| theta_c[i] != theta_c[i - 1])
            .collect();
        let mut gaps: Vec<usize> = idx.windows(2).map(|w| w[1] - w[0]).collect();
        if gaps.is_empty() {
            return Hold::Cycle;
        }
        gaps.sort_unstable();
        let median = gaps[gaps.len() / 2];
        if median <= 1 {
            Hold::Cycle
        } else {
            Hold::Sampled {
                rows_per_change: (idx[idx.len() - 1] - idx[0]) as f64 / (idx.len() - 1) as f64,
            }
        }
    }

    /// Plain words for reports.
    pub fn describe(self) -> String {
        match self {
            Hold::Cycle => "one row per control cycle, the command held from each row time on (zero-order hold)".into(),
            Hold::Sampled { rows_per_change } => format!(
                "rows sample a held command that changes every {rows_per_change:.1} rows; each change lies in the row interval before the first row showing it"
            ),
        }
    }
}

/// The whole-row lag of a held command for delay `tau` on rows `dt` apart: the row
/// whose command is at the servo output `tau` after it (`t_i − τ ∈ [t_{i−m}, t_{i−m+1})`).
pub fn hold_lag(tau: f64, dt: f64) -> usize {
    let d = tau / dt;
    if d <= 0.0 {
        0
    } else {
        (d - 1e-9).ceil().max(0.0) as usize
    }
}

/// The servo stage `θs(t) = θc_held(t − τ)`: the residual sum of squares per segment
/// for the delay `tau`, using every `stride`-th row.
pub fn servo_sse(
    rec: &Recording,
    hold: Hold,
    tau: f64,
    bounds: &[usize],
    stride: usize,
) -> Vec<f64> {
    let d = tau.max(0.0) / rec.dt();
    let (i0, fr) = match hold {
        Hold::Cycle => (hold_lag(tau, rec.dt()), 0.0),
        Hold::Sampled { .. } => {
            let i0 = d.floor() as usize;
            (i0, d - i0 as f64)
        }
    };
    (0..bounds.len() - 1)
        .map(|s| {
            let mut acc = 0.0;
            let mut i = bounds[s].max(i0 + 1);
            while i < bounds[s + 1] {
                let a = rec.theta_c[i - i0];
                let b = rec.theta_c[i - i0 - 1];
                let e = rec.theta_s[i] - (a + fr * (b - a));
                acc += e * e;
                i += stride;
            }
            acc
        })
        .collect()
}

/// The servo-stage model output θs for delay `tau`.
pub fn servo_output(rec: &Recording, hold: Hold, tau: f64) -> Vec<f64> {
    match hold {
        Hold::Cycle => {
            let m = hold_lag(tau, rec.dt());
            (0..rec.len())
                .map(|i| rec.theta_c[i.saturating_sub(m)])
                .collect()
        }
        Hold::Sampled { .. } => delay_samples(&rec.theta_c, tau.max(0.0) / rec.dt()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// One row per cycle, `dt` apart; the drive's shaft is the held command delayed by
    /// `tau` and sampled `age` before each row (as fake-hardware's per-cycle export).
    fn per_cycle(tau: f64, age: f64) -> Recording {
        let dt = 0.005;
        let n = 800;
        let t: Vec<f64> = (0..n).map(|i| i as f64 * dt).collect();
        let c: Vec<f64> = t
            .iter()
            .map(|&t| (2.0 * t).sin() + 0.3 * (7.0 * t).cos())
            .collect();
        let held = |x: f64| -> f64 {
            let j = (x / dt).floor();
            if j < 0.0 {
                c[0]
            } else {
                c[(j as usize).min(n - 1)]
            }
        };
        let s: Vec<f64> = t.iter().map(|&t| held(t - age - tau)).collect();
        Recording {
            t: t.clone(),
            theta_c: c,
            theta_s: s,
            theta_w: vec![0.0; n],
            f: vec![0.0; n],
            f_c: vec![0.0; n],
        }
    }

    #[test]
    fn a_held_command_is_reproduced_exactly_for_any_delay_of_the_same_row_lag() {
        let rec = per_cycle(0.0062, 0.0004);
        assert_eq!(Hold::detect(&rec.theta_c), Hold::Cycle);
        let b = [0, rec.len()];
        // τ + age = 6.6 ms: the shaft shows the command of two rows before
        for tau in [0.0051, 0.0062, 0.0099, 0.010] {
            let e: f64 = servo_sse(&rec, Hold::Cycle, tau, &b, 1).iter().sum();
            assert!(e < 1e-20, "tau {tau}: {e}");
        }
        for tau in [0.0, 0.0049, 0.0101, 0.015] {
            let e: f64 = servo_sse(&rec, Hold::Cycle, tau, &b, 1).iter().sum();
            assert!(e > 1e-3, "tau {tau}: {e}");
        }
        // linear interpolation between the rows instead would put 6.2 ms off
        let lin: f64 = servo_sse(
            &rec,
            Hold::Sampled {
                rows_per_change: 1.0,
            },
            0.0062,
            &b,
            1,
        )
        .iter()
        .sum();
        assert!(lin > 1e-3, "{lin}");
        assert_eq!(
            servo_output(&rec, Hold::Cycle, 0.0062)[100],
            rec.theta_c[98]
        );
    }

    /// A DAQ log as the simulator makes one: physics at 2400 Hz, the command held over
    /// 5 ms cycles from t = 0, the shaft through `physics::DelayLine` of `tau`, the
    /// force `k·θs` through the 200 Hz load cell filter at the physics rate, every
    /// second physics step sampled (`phase` 0 or 1) at 1200 Hz.
    fn daq(tau: f64, phase: usize) -> (Recording, Vec<f64>) {
        let hp = 1.0 / sim::paper::PHYSICS_RATE;
        let k = 20.0;
        let mut line = physics::DelayLine::new(tau, hp, 0.0).unwrap();
        let mut lc = dsp::Butterworth::lowpass(2, 200.0, 1.0 / hp).unwrap();
        lc.reset_to(0.0);
        let cmd = |c: usize| {
            let t = c as f64 * 0.005;
            (3.0 * t).sin() + 0.2 * (11.0 * t).cos() - 0.2
        };
        let mut r = Recording::default();
        let mut gain = Vec::new();
        for step in 0..(2 * 1200 * 2) {
            let applied = cmd(step / 12);
            let th = line.step(applied);
            let f = lc.process(k * th);
            if (step + 2 - phase).is_multiple_of(2) {
                r.t.push((step + 1) as f64 * hp);
                r.theta_c.push(cmd((step + 1) / 12));
                r.theta_s.push(th);
                r.theta_w.push(0.0);
                r.f.push(f);
                r.f_c.push(0.0);
                gain.push(k);
            }
        }
        (r, gain)
    }

    #[test]
    fn the_shaft_between_rows_from_the_servo_model_reproduces_the_load_cell_and_shows_a_delay_change(
    ) {
        let chain = crate::model::SensorChain::default();
        for phase in [0, 1] {
            let (rec, gain) = daq(0.0062, phase);
            let raw: Vec<f64> = (0..rec.len()).map(|i| gain[i] * rec.theta_s[i]).collect();
            let err = |m: &[f64]| -> f64 {
                let e: Vec<f64> = rec.f.iter().zip(m).skip(50).map(|(a, b)| a - b).collect();
                dsp::rms(&e)
            };
            let rebuilt =
                filter_shaft_between_rows(&rec, &chain, &raw, &rec.theta_s, &gain, 0.0062)
                    .expect("a phase-locked DAQ log");
            let rows = chain.apply(&raw, rec.dt());
            // exact to rounding with the model's delay; the row staircase is off
            assert!(err(&rebuilt) < 1e-9, "phase {phase}: {}", err(&rebuilt));
            assert!(err(&rows) > 1e-3, "phase {phase}: {}", err(&rows));
            // a delay 0.17 ms longer: the residual is that change times the timing column
            let (late, _) = daq(0.0062 + 1.7e-4, phase);
            let resid: Vec<f64> = late.f.iter().zip(&rebuilt).map(|(a, b)| a - b).collect();
            let sd = dsp::derivative(&late.theta_s, late.dt());
            let skew: Vec<f64> =
                chain.apply(&sd.iter().map(|v| -20.0 * v).collect::<Vec<_>>(), late.dt());
            let (mut sxy, mut sxx) = (0.0, 0.0);
            for i in 50..resid.len() {
                sxy += skew[i] * resid[i];
                sxx += skew[i] * skew[i];
            }
            let delta = sxy / sxx;
            assert!(
                (delta - 1.7e-4).abs() < 0.3 * 1.7e-4,
                "phase {phase}: {delta}"
            );
            // a change of two rows is the servo stage's: not rebuilt
            let (far, g) = daq(0.0062 + 2.0 / 1200.0, phase);
            let raw: Vec<f64> = (0..far.len()).map(|i| g[i] * far.theta_s[i]).collect();
            assert!(
                filter_shaft_between_rows(&far, &chain, &raw, &far.theta_s, &g, 0.0062).is_none()
            );
        }
        // one row per control cycle is not of that form
        let rec = per_cycle(0.0062, 0.0004);
        let z = vec![0.0; rec.len()];
        assert!(filter_shaft_between_rows(&rec, &chain, &z, &rec.theta_s, &z, 0.0062).is_none());
    }

    #[test]
    fn a_sampled_staircase_is_detected_by_its_runs() {
        let c: Vec<f64> = (0..600).map(|i| (i / 6) as f64).collect();
        match Hold::detect(&c) {
            Hold::Sampled { rows_per_change } => assert!((rows_per_change - 6.0).abs() < 0.1),
            h => panic!("{h:?}"),
        }
        // one row per cycle with the command at rest most of the time is still per cycle
        let c: Vec<f64> = (0..600)
            .map(|i| {
                if i % 100 < 30 {
                    i as f64
                } else {
                    (i / 100) as f64
                }
            })
            .collect();
        assert_eq!(Hold::detect(&c), Hold::Cycle);
        assert_eq!(hold_lag(0.0062, 0.005), 2);
        assert_eq!(hold_lag(0.010, 0.005), 2);
        assert_eq!(hold_lag(0.0, 0.005), 0);
        assert_eq!(hold_lag(0.0050001, 0.005), 2);
    }
}
