//! Error-controlled forward selection of named effects on the stage residuals.

use crate::fit::{self, Design, Term};
use crate::model::ModelFile;
use crate::recording::Recording;
use crate::stage::{self, col, SegmentGrams, Signals};
use physics::effects::*;
use physics::EffectId;
use serde::Serialize;
use std::collections::BTreeMap;

/// Tuning of the method. The defaults are the documented method; tests use them.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Options {
    /// Time segments (resolution of change times and of the Gram accumulators).
    pub segments: usize,
    /// Cross-validation / bootstrap blocks.
    pub blocks: usize,
    /// Sign-flip groups of a decoy.
    pub flip_groups: usize,
    /// Decoys per tested term.
    pub decoys: usize,
    /// A term's gain must exceed this multiple of the largest gain of its decoys.
    pub decoy_factor: f64,
    /// Smallest relative reduction of the cross-validated residual a term must make.
    pub floor: f64,
    /// Block bootstrap replicates.
    pub bootstrap: usize,
    /// Seed of decoys and bootstrap.
    pub seed: u64,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            segments: 240,
            blocks: 20,
            flip_groups: 60,
            decoys: 49,
            decoy_factor: 2.0,
            floor: 0.01,
            bootstrap: 200,
            seed: 1,
        }
    }
}

/// A named effect the tool concludes was left out (or mis-sized).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Finding {
    /// Effect id of the contract.
    pub id: String,
    /// Parameters of the contract's table (the corrected model's values).
    pub params: BTreeMap<String, f64>,
    /// 95 % block-bootstrap interval per parameter.
    pub ci: BTreeMap<String, [f64; 2]>,
    /// Stage of the signal chain where it shows: `servo` (θc→θs) or `transmission` (θs,θw→f).
    pub stage: String,
    /// Relative reduction of that stage's residual RMS when it was added.
    pub rms_reduction: f64,
    /// RMS of its term in the stage output (N for transmission, rad for servo).
    pub rms_contribution: f64,
    /// Its gain against its decoys: `gain / max(decoy gains)`.
    pub decoy_margin: f64,
    /// Time windows `[t0, t1]` where it shows most.
    pub windows: Vec<[f64; 2]>,
    /// The state region where its term is largest.
    pub state_region: String,
    /// A sentence in plain words.
    pub sentence: String,
}

/// A candidate tested and not named.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Rejection {
    /// Effect id.
    pub id: String,
    /// Why.
    pub reason: String,
    /// Relative reduction of the cross-validated residual it would make.
    pub cv_gain: f64,
}

/// Two explanations this recording cannot tell apart.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Confounded {
    /// The one named.
    pub named: String,
    /// The alternative (an effect id, or a physics not in the table).
    pub alternative: String,
    /// Correlation of their terms on this recording.
    pub correlation: f64,
    /// The experiment that separates them.
    pub experiment: String,
}

/// The smallest effect the recording could have revealed.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct DetectionLimit {
    /// Smallest detectable RMS force contribution of any candidate [N].
    pub rms_force: f64,
    /// The same relative to the final residual RMS.
    pub relative_to_noise: f64,
    /// Per candidate [N].
    pub per_effect: BTreeMap<String, f64>,
    /// Smallest servo delay change it could have revealed [s].
    pub servo_delay: f64,
}

/// A profile of a nonlinear parameter.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Profile {
    /// Effect id.
    pub id: String,
    /// Parameter.
    pub param: String,
    /// Parameter values.
    pub x: Vec<f64>,
    /// Stage residual RMS at each.
    pub rms: Vec<f64>,
}

/// The result.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Diagnosis {
    /// Rows.
    pub rows: usize,
    /// Duration [s].
    pub duration: f64,
    /// Force residual RMS of the given model [N].
    pub rms_before: f64,
    /// Force residual RMS of the corrected model, re-simulated [N].
    pub rms_after: f64,
    /// Servo-stage residual RMS of the given and the corrected model [rad].
    pub servo_rms_before: f64,
    /// See `servo_rms_before`.
    pub servo_rms_after: f64,
    /// Named effects.
    pub effects: Vec<Finding>,
    /// Rejected candidates.
    pub rejected: Vec<Rejection>,
    /// Pairs this recording cannot tell apart.
    pub confounded: Vec<Confounded>,
    /// The detection limit (the smallest effect it could have found).
    pub detection_limit: DetectionLimit,
    /// Time windows where the given model's force residual is largest.
    pub flagged_windows: Vec<[f64; 2]>,
    /// Profiles of delay-like parameters.
    pub profiles: Vec<Profile>,
    /// Fitted sub-sample timing of the sampled shaft angle against the force [s]
    /// (a nuisance of sampling a staircase; `null` when not separable from damping).
    pub shaft_timing: Option<f64>,
    /// How the recording's `θc` was read as the drive's held command.
    pub servo_hold: String,
    /// One paragraph.
    pub summary: String,
    /// The corrected model (the `--write-model` content).
    pub corrected: ModelFile,
    /// Per-row series for the report (not in the JSON).
    #[serde(skip)]
    pub series: Series,
}

impl Diagnosis {
    /// Whether the results are numbers a user can act on: the models' forces finite on
    /// every row, every figure and parameter finite, the corrected model in its physical
    /// range. `Err` is one line naming the first that is not (the row by its time).
    pub fn check(&self) -> Result<(), String> {
        let s = &self.series;
        for (what, f) in [
            ("the given model's", &s.f_nominal),
            ("the corrected model's", &s.f_corrected),
        ] {
            if let Some(i) = f.iter().position(|v| !v.is_finite()) {
                let t = s.t.get(i).copied().unwrap_or(f64::NAN);
                return Err(format!(
                    "{what} force is {} at data row {} (t = {t} s): the model does not describe the recorded state there",
                    f[i],
                    i + 1
                ));
            }
        }
        let mut figures = vec![
            ("rms_before".to_string(), self.rms_before),
            ("rms_after".to_string(), self.rms_after),
            ("servo_rms_before".to_string(), self.servo_rms_before),
            ("servo_rms_after".to_string(), self.servo_rms_after),
        ];
        for e in &self.effects {
            figures.push((format!("{}.rms_contribution", e.id), e.rms_contribution));
            for (k, v) in &e.params {
                figures.push((format!("{}.{k}", e.id), *v));
            }
            for (k, [lo, hi]) in &e.ci {
                figures.push((format!("{}.{k} interval", e.id), *lo));
                figures.push((format!("{}.{k} interval", e.id), *hi));
            }
        }
        if let Some((name, v)) = figures.iter().find(|(_, v)| !v.is_finite()) {
            return Err(format!(
                "the fit's `{name}` is {v}, not a number: the recording's values are beyond what the fit can resolve"
            ));
        }
        self.corrected
            .actuator_model()
            .validate()
            .map_err(|e| format!("the corrected model is not physical: {e}"))
    }
}

/// Per-row series for plots.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Series {
    /// Time.
    pub t: Vec<f64>,
    /// Measured force.
    pub f: Vec<f64>,
    /// Given model force.
    pub f_nominal: Vec<f64>,
    /// Corrected model force.
    pub f_corrected: Vec<f64>,
    /// θw, θ̇w, θ̈w, deflection.
    pub state: [Vec<f64>; 4],
}

/// What a candidate is in the regression.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Kind {
    Linear(&'static [usize]),
    /// One of several columns (a profiled nonlinear parameter on a grid).
    Choice(&'static [usize]),
    Gated(usize, usize),
    Backlash,
}

fn candidates() -> Vec<(EffectId, Kind)> {
    vec![
        (EffectId::CoulombFriction, Kind::Linear(&[col::COULOMB])),
        (EffectId::ViscousDamping, Kind::Linear(&[col::VISCOUS])),
        (EffectId::DrumInertia, Kind::Linear(&[col::INERTIA])),
        (
            EffectId::AngleDependentMoment,
            Kind::Linear(&[col::SIN, col::COS]),
        ),
        (EffectId::ForceSensorBias, Kind::Linear(&[col::BIAS])),
        (EffectId::SpringNonlinearity, Kind::Linear(&[col::K2])),
        (EffectId::WindingRadius, Kind::Linear(&[col::WINDING])),
        (EffectId::StiffnessChange, Kind::Gated(col::STIFFNESS, 0)),
        // gate 0 would be the load cell bias exactly: offset changes start later
        (EffectId::SpringOffsetChange, Kind::Gated(col::OFFSET, 1)),
        (EffectId::Backlash, Kind::Backlash),
        (
            EffectId::SecondHarmonicMoment,
            Kind::Linear(&[col::SIN2, col::COS2]),
        ),
        (EffectId::StribeckFriction, Kind::Choice(&col::STRIBECK)),
    ]
}

/// A candidate placed in the design: its terms and (backlash) its grid index.
#[derive(Clone, Debug, PartialEq)]
struct Placed {
    id: EffectId,
    regs: Vec<Term>,
    backlash: Option<usize>,
}

struct Ctx<'a> {
    opts: Options,
    base: SegmentGrams,
    /// Per backlash grid value: its z rows.
    zrows: Vec<Vec<[f64; col::M]>>,
    bgrid: Vec<f64>,
    rec: &'a Recording,
    /// Terms always in the design (the shaft staircase timing).
    nuisance: Vec<Term>,
    /// Cosine of the shaft timing and viscous damping columns.
    skew_cos: f64,
    /// A refined Stribeck speed whose column is in the `z` slot: the speed, its `zrows`
    /// index and the column.
    stribeck_refined: Option<f64>,
    stribeck_slot: Option<usize>,
    stribeck_col: Vec<f64>,
    /// The grid column the refined Stribeck term came from.
    stribeck_grid_var: usize,
}

impl Ctx<'_> {
    /// `placed` with a refined Stribeck term back on its grid column (to free the `z`
    /// slot for a backlash).
    fn unrefined(&self, placed: &[Placed]) -> Vec<Placed> {
        let mut v = placed.to_vec();
        for p in v.iter_mut() {
            for t in p.regs.iter_mut() {
                if t.var == col::Z {
                    t.var = self.stribeck_grid_var;
                }
            }
        }
        v
    }

    fn grams(&self, b: Option<usize>) -> std::borrow::Cow<'_, SegmentGrams> {
        match b {
            None => std::borrow::Cow::Borrowed(&self.base),
            Some(k) => std::borrow::Cow::Owned(self.base.with_z_rows(&self.zrows[k])),
        }
    }

    fn design(&self, placed: &[Placed]) -> (Design, Option<usize>) {
        let mut d = Design::residual();
        d.regs.extend(self.nuisance.iter().cloned());
        let mut b = None;
        for p in placed {
            d.regs.extend(p.regs.iter().cloned());
            if let Some(k) = p.backlash {
                b = Some(k);
                d.target.push((Term::plain(col::Z), -1.0));
            }
            if p.regs.iter().any(|t| t.var == col::Z) {
                b = self.stribeck_slot.or(b);
            }
        }
        (d, b)
    }

    fn sse(&self, placed: &[Placed]) -> f64 {
        let (d, b) = self.design(placed);
        fit::sse(&self.grams(b), &d).unwrap_or(f64::INFINITY)
    }

    fn fit(&self, placed: &[Placed]) -> Option<fit::Fit> {
        let (d, b) = self.design(placed);
        fit::fit(&self.grams(b), &d, self.opts.blocks)
    }

    /// The best placement of a candidate on top of `placed` (profiling its nonlinear
    /// parameter), with an optional decoy sign pattern; returns it and its SSE.
    fn place(
        &self,
        placed: &[Placed],
        id: EffectId,
        kind: Kind,
        flip: Option<&std::sync::Arc<Vec<f64>>>,
    ) -> Option<(Placed, f64)> {
        let mk = |var: usize, gate: usize| Term {
            var,
            gate,
            flip: flip.cloned(),
        };
        let s = self.base.len();
        let freed;
        let placed = if kind == Kind::Backlash {
            freed = self.unrefined(placed);
            &freed[..]
        } else {
            placed
        };
        let eval = |p: Placed| {
            let mut all = placed.to_vec();
            all.push(p.clone());
            let (mut d, b) = self.design(&all);
            if let (Some(f), Some(_)) = (flip, p.backlash) {
                let last = d.target.len() - 1;
                d.target[last].0.flip = Some(f.clone());
            }
            let e = fit::sse(&self.grams(b), &d)?;
            Some((p, e))
        };
        let best = |a: Option<(Placed, f64)>, b: Option<(Placed, f64)>| match (a, b) {
            (Some(a), Some(b)) => Some(if b.1 < a.1 { b } else { a }),
            (a, None) => a,
            (None, b) => b,
        };
        match kind {
            Kind::Linear(vars) => eval(Placed {
                id,
                regs: vars.iter().map(|&v| mk(v, 0)).collect(),
                backlash: None,
            }),
            Kind::Choice(vars) => {
                let mut b = None;
                for &v in vars {
                    b = best(
                        b,
                        eval(Placed {
                            id,
                            regs: vec![mk(v, 0)],
                            backlash: None,
                        }),
                    );
                }
                b
            }
            Kind::Gated(var, min_gate) => {
                // gates must leave a fifth of the record on each side (none for gate 0)
                let lo = min_gate.max(if min_gate == 0 { 0 } else { s / 5 });
                let hi = s - s / 5;
                let step = (s / 40).max(1);
                let mut gates: Vec<usize> = (lo..hi).step_by(step).collect();
                if min_gate == 0 {
                    gates.retain(|&g| g == 0 || g >= s / 5);
                }
                let at = |g: usize| Placed {
                    id,
                    regs: vec![mk(var, g)],
                    backlash: None,
                };
                let mut b = None;
                for &g in &gates {
                    b = best(b, eval(at(g)));
                }
                let g0 = b.as_ref()?.0.regs[0].gate;
                if g0 > 0 {
                    for g in g0.saturating_sub(step).max(lo.max(1))..(g0 + step).min(hi) {
                        b = best(b, eval(at(g)));
                    }
                }
                b
            }
            Kind::Backlash => {
                if placed.iter().any(|p| p.backlash.is_some()) {
                    return None;
                }
                let mut b = None;
                for k in 0..self.bgrid.len() {
                    b = best(
                        b,
                        eval(Placed {
                            id,
                            regs: Vec::new(),
                            backlash: Some(k),
                        }),
                    );
                }
                b
            }
        }
    }
}

/// Re-profiles a placed backlash width over the grid with every other placed term
/// (the widths and, say, a friction can trade off while terms are added one by one).
/// Returns whether it moved.
fn reprofile_backlash(ctx: &Ctx, placed: &mut [Placed]) -> bool {
    let Some(pi) = placed.iter().position(|p| p.backlash.is_some()) else {
        return false;
    };
    let cur = placed[pi].backlash;
    let mut best = (ctx.sse(placed), cur);
    for k in 0..ctx.bgrid.len() {
        placed[pi].backlash = Some(k);
        let e = ctx.sse(placed);
        if e < best.0 {
            best = (e, Some(k));
        }
    }
    placed[pi].backlash = best.1;
    best.1 != cur
}

/// Refines an accepted Stribeck speed between its grid neighbours (a log scan, then a
/// parabola in log v); its column takes the `z` slot. Returns whether it moved.
#[allow(clippy::too_many_arguments)]
fn refine_stribeck(
    ctx: &mut Ctx,
    placed: &mut [Placed],
    rec: &Recording,
    am: &physics::ActuatorModel,
    sig: &Signals,
    cols: &[Vec<f64>],
    bounds: &[usize],
) -> bool {
    let Some(pi) = placed
        .iter()
        .position(|p| p.id == EffectId::StribeckFriction)
    else {
        return false;
    };
    let grid = stage::STRIBECK_SPEEDS;
    if placed.iter().any(|p| p.backlash.is_some()) {
        return false;
    }
    let var = placed[pi].regs[0].var;
    // on its grid column: between the neighbours; refined already: around its speed
    let (k, lo, hi) = match col::STRIBECK.iter().position(|&c| c == var) {
        Some(k) => (
            k,
            if k > 0 { grid[k - 1] } else { grid[0] / 3.0 },
            if k + 1 < grid.len() {
                grid[k + 1]
            } else {
                grid[k] * 3.0
            },
        ),
        None => {
            let Some(v) = ctx.stribeck_refined else {
                return false;
            };
            let k = col::STRIBECK
                .iter()
                .position(|&c| c == ctx.stribeck_grid_var)
                .unwrap_or(0);
            (k, v / 2.0, v * 2.0)
        }
    };
    let mut q = placed.to_vec();
    q[pi].regs[0] = Term::plain(col::Z);
    let (d, _) = ctx.design(&q);
    let eval = |ctx: &Ctx, v: f64| {
        let z = stage::stribeck_column(rec, am, sig, v);
        let rows = stage::z_rows(cols, &sig.resid, &z, bounds);
        let e = fit::sse(&ctx.base.with_z_rows(&rows), &d).unwrap_or(f64::INFINITY);
        (e, rows, z)
    };
    const STEPS: usize = 12;
    let vs: Vec<f64> = (0..=STEPS)
        .map(|j| lo * (hi / lo).powf(j as f64 / STEPS as f64))
        .collect();
    let es: Vec<f64> = vs.iter().map(|&v| eval(ctx, v).0).collect();
    let j = (0..vs.len())
        .min_by(|&a, &b| es[a].total_cmp(&es[b]))
        .unwrap_or(0);
    let mut v = vs[j];
    if j > 0 && j + 1 < vs.len() {
        let den = es[j - 1] - 2.0 * es[j] + es[j + 1];
        if den > 0.0 {
            let off = (0.5 * (es[j - 1] - es[j + 1]) / den).clamp(-0.5, 0.5);
            v *= (hi / lo).powf(off / STEPS as f64);
        }
    }
    let (e, rows, z) = eval(ctx, v);
    let (e, rows, z, v) = if e <= es[j] {
        (e, rows, z, v)
    } else {
        let (e, rows, z) = eval(ctx, vs[j]);
        (e, rows, z, vs[j])
    };
    if e >= ctx.sse(placed) {
        return false;
    }
    ctx.zrows.push(rows);
    ctx.stribeck_slot = Some(ctx.zrows.len() - 1);
    ctx.stribeck_refined = Some(v);
    ctx.stribeck_grid_var = col::STRIBECK[k];
    ctx.stribeck_col = z;
    placed[pi].regs[0] = Term::plain(col::Z);
    true
}

/// Backlash widths profiled [rad].
fn backlash_grid() -> Vec<f64> {
    (0..28).map(|k| 2e-4 * 1.25f64.powi(k)).collect()
}

/// Runs the tool. `progress` gets the completed fraction.
pub fn diagnose(
    rec: &Recording,
    model: &ModelFile,
    opts: &Options,
    progress: &mut dyn FnMut(f64),
) -> Diagnosis {
    let timing = std::env::var_os("DIAGNOSE_TIMING").is_some();
    let t_start = std::time::Instant::now();
    let mut progress = |f: f64| {
        if timing {
            eprintln!(
                "diagnose {:.2}: {:.3} s",
                f,
                t_start.elapsed().as_secs_f64()
            );
        }
        progress(f)
    };
    let am = model.actuator_model();
    let n = rec.len();
    let opts = Options {
        segments: opts.segments.min(n / 10).max(opts.blocks),
        ..*opts
    };
    progress(0.02);
    let sig = Signals::new(rec, model);
    let cols = stage::columns(rec, &am, &sig);
    progress(0.15);
    let bounds = stage::segment_bounds(n, opts.segments);
    let base = SegmentGrams::accumulate(&cols, &sig.resid, bounds.clone());
    progress(0.25);
    let bgrid = backlash_grid();
    let zrows = {
        let mid = bgrid.len() / 2;
        let (lo, hi) = bgrid.split_at(mid);
        std::thread::scope(|sc| {
            let h = sc.spawn(|| stage::z_rows_grid(rec, &am, &sig, &cols, &bounds, hi));
            let mut a = stage::z_rows_grid(rec, &am, &sig, &cols, &bounds, lo);
            a.extend(h.join().expect("worker thread"));
            a
        })
    };
    progress(0.55);
    // the sampled shaft staircase: its sub-sample timing is a nuisance fitted always,
    // unless this recording cannot tell it from viscous damping
    let skew_cos = {
        let g = |a: usize, b: usize| base.g.iter().map(|s| s[a * col::M + b]).sum::<f64>();
        g(col::SKEW, col::VISCOUS)
            / (g(col::SKEW, col::SKEW) * g(col::VISCOUS, col::VISCOUS)).sqrt()
    };
    let nuisance = if skew_cos.abs() < 0.98 {
        vec![Term::plain(col::SKEW)]
    } else {
        Vec::new()
    };
    let mut ctx = Ctx {
        opts,
        base,
        zrows,
        bgrid: bgrid.clone(),
        rec,
        nuisance,
        skew_cos,
        stribeck_refined: None,
        stribeck_slot: None,
        stribeck_col: Vec::new(),
        stribeck_grid_var: col::STRIBECK[0],
    };
    let nn = ctx.nuisance.len();
    let mut rng = dsp::Rng::new(opts.seed);
    let cands = candidates();
    let mut placed: Vec<Placed> = Vec::new();
    let mut accepted_info: Vec<(f64, f64, f64)> = Vec::new(); // (rel rms reduction, decoy margin, cv gain)
    let mut reasons: BTreeMap<EffectId, (String, f64)> = BTreeMap::new();
    let mut cur = ctx.fit(&placed).expect("empty design always fits");
    let sse0 = cur.sse;
    let mut thresholds: BTreeMap<EffectId, f64> = BTreeMap::new();
    loop {
        let mut scored: Vec<(Placed, fit::Fit, Kind)> = Vec::new();
        for &(id, kind) in &cands {
            if placed.iter().any(|p| p.id == id) {
                continue;
            }
            let Some((p, _)) = ctx.place(&placed, id, kind, None) else {
                reasons.insert(
                    id,
                    ("not identifiable on this recording (singular)".into(), 0.0),
                );
                continue;
            };
            let mut all = placed.clone();
            all.push(p.clone());
            match ctx.fit(&all) {
                Some(f) => scored.push((p, f, kind)),
                None => {
                    reasons.insert(
                        id,
                        ("not identifiable on this recording (singular)".into(), 0.0),
                    );
                }
            }
        }
        scored.sort_by(|a, b| a.1.cv.total_cmp(&b.1.cv));
        let mut took = false;
        for (p, f, kind) in scored {
            let cv_gain = (cur.cv - f.cv) / cur.cv;
            if cv_gain < opts.floor {
                let why = if cv_gain <= 0.0 {
                    "does not reduce the residual on held-out time blocks".to_string()
                } else {
                    format!(
                        "reduces the held-out residual by only {:.2} % (< {:.0} %: below the practical floor)",
                        100.0 * cv_gain,
                        100.0 * opts.floor
                    )
                };
                reasons.insert(p.id, (why, cv_gain));
                continue;
            }
            // decoys of itself: the same term with block-wise random signs, fitted on
            // top of the real one (so that a decoy cannot borrow the real effect: the
            // null distribution of the residual noise, as in a residual bootstrap)
            let gain = cur.sse - f.sse;
            let with_real: Vec<Placed> = placed.iter().cloned().chain([p.clone()]).collect();
            let (host, host_sse) = if p.backlash.is_some() {
                (&placed, cur.sse)
            } else {
                (&with_real, f.sse)
            };
            let mut dg_host = 0.0f64;
            let mut dg_plain = 0.0f64;
            for _ in 0..opts.decoys {
                let pat = fit::flip_pattern(ctx.base.len(), opts.flip_groups, &mut rng);
                if let Some((_, e)) = ctx.place(host, p.id, kind, Some(&pat)) {
                    dg_host = dg_host.max(host_sse - e);
                }
                if p.backlash.is_none() {
                    if let Some((_, e)) = ctx.place(&placed, p.id, kind, Some(&pat)) {
                        dg_plain = dg_plain.max(cur.sse - e);
                    }
                }
            }
            // beat twice the best decoy of the noise left by the fit, and the best decoy
            // on the data as it is (a plain sign-flip permutation test)
            let max_d = dg_host.max(0.5 * dg_plain);
            // a change time searched over the record is a wider search: a higher bar
            let factor = if matches!(kind, Kind::Gated(..)) {
                1.5
            } else {
                1.0
            } * opts.decoy_factor;
            let thr = factor * max_d;
            thresholds.insert(p.id, thr);
            if gain <= thr {
                reasons.insert(
                    p.id,
                    (
                        format!(
                            "does not beat its decoys: gain {:.3e} N² vs {}× the largest gain {:.3e} N² of {} block-sign-flipped copies of itself",
                            gain, factor, max_d, opts.decoys
                        ),
                        cv_gain,
                    ),
                );
                continue;
            }
            // physical sign of the corrected parameters
            let mut trial = placed.clone();
            trial.push(p.clone());
            let fit_all = ctx.fit(&trial).expect("fitted above");
            let corrected = corrected_model(model, &ctx, &trial, &fit_all.beta, rec);
            if let Err(e) = corrected.actuator_model().validate() {
                reasons.insert(
                    p.id,
                    (format!("the fitted parameter is unphysical ({e})"), cv_gain),
                );
                continue;
            }
            let rel = 1.0 - (f.sse / cur.sse).max(0.0).sqrt();
            accepted_info.push((rel, gain / max_d.max(1e-300), cv_gain));
            reasons.remove(&p.id);
            let new_id = p.id;
            placed.push(p);
            cur = f;
            if new_id == EffectId::Backlash && ctx.stribeck_slot.is_some() {
                placed = ctx.unrefined(&placed);
                ctx.stribeck_slot = None;
                ctx.stribeck_refined = None;
                cur = ctx.fit(&placed).expect("accepted designs fit");
            }
            // the nonlinear parameters placed before, re-profiled with the new term
            if reprofile_backlash(&ctx, &mut placed)
                || refine_stribeck(&mut ctx, &mut placed, rec, &am, &sig, &cols, &bounds)
            {
                cur = ctx.fit(&placed).expect("accepted designs fit");
            }
            // backward check: an earlier term the new one makes redundant goes
            let mut k = 0;
            while k + 1 < placed.len() {
                let mut without = placed.clone();
                without.remove(k);
                match ctx.fit(&without) {
                    Some(fw) if (fw.cv - cur.cv) / fw.cv < opts.floor => {
                        let gone = placed.remove(k);
                        accepted_info.remove(k);
                        reasons.insert(
                            gone.id,
                            (
                                format!(
                                    "was accepted, then made redundant by {} (removing it costs < {:.0} % of the held-out residual)",
                                    new_id,
                                    100.0 * opts.floor
                                ),
                                0.0,
                            ),
                        );
                        cur = fw;
                    }
                    _ => k += 1,
                }
            }
            took = true;
            break;
        }
        if !took || placed.len() >= cands.len() {
            break;
        }
    }
    progress(0.75);
    // refine an accepted backlash width between its grid neighbours (parabola in log b)
    if let Some(pi) = placed.iter().position(|p| p.backlash.is_some()) {
        let k = placed[pi].backlash.unwrap_or(0);
        if k > 0 && k + 1 < ctx.bgrid.len() {
            let e = |ctx: &Ctx, j: usize| {
                let mut q = placed.clone();
                q[pi].backlash = Some(j);
                ctx.sse(&q)
            };
            let (a, b, c) = (e(&ctx, k - 1), e(&ctx, k), e(&ctx, k + 1));
            let den = a - 2.0 * b + c;
            if den > 0.0 {
                let off = (0.5 * (a - c) / den).clamp(-0.5, 0.5);
                let lb = ctx.bgrid[k].ln() + off * (ctx.bgrid[k + 1].ln() - ctx.bgrid[k].ln());
                let bw = lb.exp();
                let z = stage::backlash_column(rec, &am, &sig, bw);
                ctx.zrows
                    .push(stage::z_rows(&cols, &sig.resid, &z, &bounds));
                ctx.bgrid.push(bw);
                let new = ctx.bgrid.len() - 1;
                if e(&ctx, new) < b {
                    placed[pi].backlash = Some(new);
                }
            }
        }
    }
    let _ = sse0;
    // ---- final fit, parameters, bootstrap
    let final_fit = ctx.fit(&placed).expect("accepted designs fit");
    let corrected_tx = corrected_model(model, &ctx, &placed, &final_fit.beta, rec);
    let (design, bsel) = ctx.design(&placed);
    let boots = fit::bootstrap(
        &ctx.grams(bsel),
        &design,
        opts.blocks,
        opts.bootstrap,
        &mut rng,
    );

    // ---- servo stage
    let servo = servo_stage(rec, &am, &bounds, opts.blocks);
    progress(0.85);

    // ---- the force channel's timing: with the shaft between rows rebuilt from the
    // servo model, the shaft timing coefficient is the servo delay's change (below a
    // row, where the servo stage cannot place it); it takes precedence when it is found
    let timing = force_timing(
        &mut ctx, &placed, &final_fit, &boots, &cols, &sig, &am, &mut rng,
    );
    let servo_named = servo.named.filter(|_| !matches!(timing, Ok(Some(_))));
    let mut corrected = corrected_tx;
    if let Some(tau) = servo_named {
        corrected.effects.servo_delay = Some(ServoDelay { tau });
    }
    if let Ok(Some(t)) = &timing {
        corrected.effects.servo_delay = Some(ServoDelay { tau: t.tau });
    }

    // ---- re-simulate with the corrected model
    let f_corr = Signals::force_of(rec, &corrected, &sig.wd, &sig.wdd);
    let rms_before = dsp::rms(&sig.resid);
    let resid_after: Vec<f64> = rec.f.iter().zip(&f_corr).map(|(a, b)| a - b).collect();
    let rms_after = dsp::rms(&resid_after);

    // ---- findings
    let mut effects = Vec::new();
    let mut k0 = nn;
    for (pi, p) in placed.iter().enumerate() {
        let nb = p.regs.len();
        let beta = &final_fit.beta[k0..k0 + nb];
        let idx: Vec<usize> = (k0..k0 + nb).collect();
        k0 += nb;
        let mut params = BTreeMap::new();
        for (name, v) in corrected.effects.params(p.id).unwrap_or_default() {
            params.insert(name.to_string(), v);
        }
        let mut ci = BTreeMap::new();
        let base_vals = param_offsets(model, p, &ctx, rec);
        for (j, (name, off)) in base_vals.iter().enumerate() {
            if j < nb {
                let iv = fit::interval(boots.iter().map(|b| off + b[idx[j]]).collect());
                ci.insert(name.to_string(), [iv.0, iv.1]);
            }
        }
        if let Some(k) = p.backlash {
            let (lo, hi) = backlash_ci(&ctx, &placed, pi, k);
            ci.insert("b".into(), [lo, hi]);
        }
        if let Some(t) = p.regs.first().filter(|t| t.gate > 0) {
            let (lo, hi) = gate_ci(&ctx, &placed, pi, t.gate);
            ci.insert("at".into(), [lo, hi]);
        }
        let contrib = contribution(&cols, &ctx, p, beta, rec, &sig, &am);
        let rms_c = dsp::rms(&contrib);
        let windows = windows_of(&contrib, &rec.t, &bounds, opts.blocks);
        let region = state_region(&contrib, rec, &sig);
        let (rel, margin, _) = accepted_info[pi];
        let sentence = sentence(p.id, &params, rms_c, rel, &region);
        effects.push(Finding {
            id: p.id.as_str().into(),
            params,
            ci,
            stage: "transmission".into(),
            rms_reduction: rel,
            rms_contribution: rms_c,
            decoy_margin: margin,
            windows,
            state_region: region,
            sentence,
        });
    }
    if let Ok(Some(t)) = &timing {
        effects.push(Finding {
            id: EffectId::ServoDelay.as_str().into(),
            params: BTreeMap::from([("tau".to_string(), t.tau)]),
            ci: BTreeMap::from([("tau".to_string(), t.ci)]),
            stage: "transmission".into(),
            rms_reduction: t.rel,
            rms_contribution: t.rms,
            decoy_margin: t.margin,
            windows: windows_of(&t.contrib, &rec.t, &bounds, opts.blocks),
            state_region: "wherever the shaft moves".into(),
            sentence: format!(
                "The drive lags its command by {:.3} ms, not the model's {:.3} ms: seen in the force, whose load cell filter responds to where inside a row interval each shaft step happened (the shaft between rows rebuilt from the held command through the model's delay); it adds {:.4} N RMS to the force and removes {:.1} % of the residual RMS. The force alone cannot tell this from a sampling skew between the shaft encoder and the load cell (see `confounded`).",
                1e3 * t.tau,
                1e3 * am.servo_delay(),
                t.rms,
                100.0 * t.rel
            ),
        });
    }
    if let Some(tau) = servo_named {
        effects.push(Finding {
            id: EffectId::ServoDelay.as_str().into(),
            params: BTreeMap::from([("tau".to_string(), tau)]),
            ci: BTreeMap::from([("tau".to_string(), servo.ci)]),
            stage: "servo".into(),
            rms_reduction: 1.0 - servo.rms_after / servo.rms_before,
            rms_contribution: servo.rms_term,
            decoy_margin: servo.margin,
            windows: vec![[rec.t[0], rec.t[n - 1]]],
            state_region: "wherever the shaft moves".into(),
            sentence: servo.sentence.clone(),
        });
    }
    let mut rejected: Vec<Rejection> = reasons
        .iter()
        .filter(|(id, _)| !placed.iter().any(|p| p.id == **id))
        .map(|(id, (why, g))| Rejection {
            id: id.as_str().into(),
            reason: why.clone(),
            cv_gain: *g,
        })
        .collect();
    if servo.named.is_none() && !matches!(timing, Ok(Some(_))) {
        rejected.push(Rejection {
            id: EffectId::ServoDelay.as_str().into(),
            reason: match &timing {
                Err((why, _)) => format!("{}; force-channel timing: {why}", servo.reason),
                Ok(_) => servo.reason.clone(),
            },
            cv_gain: match &timing {
                Err((_, g)) => *g,
                Ok(_) => 0.0,
            },
        });
    }
    // ---- confounded pairs
    let mut confounded = confounded_pairs(&ctx, &placed, &cands, &cols, rec, &sig, &am);
    if matches!(timing, Ok(Some(_))) {
        // the same column: a shaft delay and a sampling skew of the shaft encoder
        confounded.push(Confounded {
            named: EffectId::ServoDelay.as_str().into(),
            alternative: "encoder_sampling_skew".into(),
            correlation: 1.0,
            experiment: experiment("servo_delay", "encoder_sampling_skew"),
        });
    }
    // ---- detection limit
    let resid_rms_final = (final_fit.sse / n as f64).sqrt();
    let mut per_effect = BTreeMap::new();
    let mut lim = f64::INFINITY;
    for &(id, kind) in &cands {
        if placed.iter().any(|p| p.id == id) {
            continue;
        }
        let thr = match thresholds.get(&id) {
            Some(&t) => t,
            None => {
                let dg: Vec<f64> = (0..opts.decoys.min(19))
                    .filter_map(|_| {
                        let pat = fit::flip_pattern(ctx.base.len(), opts.flip_groups, &mut rng);
                        ctx.place(&placed, id, kind, Some(&pat))
                            .map(|(_, e)| (final_fit.sse - e).max(0.0))
                    })
                    .collect();
                opts.decoy_factor * dg.iter().copied().fold(0.0, f64::max)
            }
        };
        let need = thr.max(opts.floor * final_fit.cv);
        // only the part of its term the named terms do not already explain can show:
        // divide by the unexplained fraction of the term (1 − R² on the design)
        let vars: Vec<usize> = match kind {
            Kind::Linear(v) | Kind::Choice(v) => v.to_vec(),
            Kind::Gated(v, _) => vec![v],
            Kind::Backlash => Vec::new(),
        };
        let (base_d, bsel) = ctx.design(&placed);
        let g = ctx.grams(bsel);
        let unexplained = if vars.is_empty() {
            1.0
        } else {
            vars.iter()
                .filter_map(|&v| {
                    let d = Design {
                        regs: base_d.regs.clone(),
                        target: vec![(Term::plain(v), 1.0)],
                    };
                    let total: f64 = g.g.iter().map(|x| x[v * col::M + v]).sum();
                    let left = fit::sse(&g, &d)?;
                    (total > 0.0).then(|| (left / total).clamp(1e-6, 1.0))
                })
                .fold(0.0f64, f64::max)
                .max(1e-6)
        };
        let r = (need / (n as f64 * unexplained)).sqrt();
        per_effect.insert(id.as_str().to_string(), r);
        lim = lim.min(r);
    }
    let detection_limit = DetectionLimit {
        rms_force: lim,
        relative_to_noise: lim / resid_rms_final,
        per_effect,
        servo_delay: servo.limit,
    };
    // ---- flagged windows of the given model's residual
    let flagged_windows = flagged(&sig.resid, &rec.t, &bounds, opts.blocks);
    let mut profiles = vec![servo.profile.clone()];
    profiles.extend(nonlinear_profiles(&ctx, &placed, rec));
    let summary = summary_text(
        &effects,
        rms_before,
        rms_after,
        &detection_limit,
        &confounded,
    );
    progress(1.0);
    Diagnosis {
        rows: n,
        duration: rec.t[n - 1] - rec.t[0],
        rms_before,
        rms_after,
        servo_rms_before: servo.rms_before,
        servo_rms_after: if servo_named.is_some() {
            servo.rms_after
        } else {
            servo.rms_before
        },
        effects,
        rejected,
        confounded,
        detection_limit,
        flagged_windows,
        profiles,
        shaft_timing: (nn > 0).then(|| final_fit.beta[0]),
        servo_hold: servo.hold.describe(),
        summary,
        corrected,
        series: Series {
            t: rec.t.clone(),
            f: rec.f.clone(),
            f_nominal: sig.f_model.clone(),
            f_corrected: f_corr,
            state: [
                rec.theta_w.clone(),
                sig.wd.clone(),
                sig.wdd.clone(),
                sig.tilde.clone(),
            ],
        },
    }
}

/// A servo delay change found in the force channel's timing.
struct ForceTiming {
    tau: f64,
    ci: [f64; 2],
    rel: f64,
    rms: f64,
    margin: f64,
    contrib: Vec<f64>,
}

/// Tests the shaft timing nuisance as a servo delay change, like every other term: it
/// must reduce the held-out residual by the practical floor, beat its block-sign-flipped
/// decoys and leave a physical delay; its interval is the block bootstrap's. `Ok(None)`:
/// not applicable (the shaft is not rebuilt between rows, the timing is not separable
/// from damping, or a backlash is named, whose own column keeps the row timing);
/// `Err`: tested and rejected (why, held-out gain).
#[allow(clippy::too_many_arguments)]
fn force_timing(
    ctx: &mut Ctx,
    placed: &[Placed],
    full: &fit::Fit,
    boots: &[Vec<f64>],
    cols: &[Vec<f64>],
    sig: &Signals,
    am: &physics::ActuatorModel,
    rng: &mut dsp::Rng,
) -> Result<Option<ForceTiming>, (String, f64)> {
    if !sig.shaft_between_rows
        || ctx.nuisance.is_empty()
        || placed.iter().any(|p| p.backlash.is_some())
    {
        return Ok(None);
    }
    let opts = ctx.opts;
    let nuisance = std::mem::take(&mut ctx.nuisance);
    let without = ctx.fit(placed);
    let dg_plain = (0..opts.decoys)
        .filter_map(|_| {
            let pat = fit::flip_pattern(ctx.base.len(), opts.flip_groups, rng);
            let (mut d, b) = ctx.design(placed);
            let w = without.as_ref()?;
            d.regs.push(Term {
                var: col::SKEW,
                gate: 0,
                flip: Some(pat),
            });
            Some(w.sse - fit::sse(&ctx.grams(b), &d)?)
        })
        .fold(0.0f64, f64::max);
    ctx.nuisance = nuisance;
    let Some(without) = without else {
        return Ok(None);
    };
    let dg_host = (0..opts.decoys)
        .filter_map(|_| {
            let pat = fit::flip_pattern(ctx.base.len(), opts.flip_groups, rng);
            let (mut d, b) = ctx.design(placed);
            d.regs.push(Term {
                var: col::SKEW,
                gate: 0,
                flip: Some(pat),
            });
            Some(full.sse - fit::sse(&ctx.grams(b), &d)?)
        })
        .fold(0.0f64, f64::max);
    let cv_gain = (without.cv - full.cv) / without.cv;
    if cv_gain < opts.floor {
        return Err((
            format!(
                "reduces the held-out residual by only {:.2} % (< {:.0} %: below the practical floor)",
                100.0 * cv_gain,
                100.0 * opts.floor
            ),
            cv_gain,
        ));
    }
    let gain = without.sse - full.sse;
    let max_d = dg_host.max(0.5 * dg_plain);
    let thr = opts.decoy_factor * max_d;
    if gain <= thr {
        return Err((
            format!(
                "does not beat its decoys: gain {:.3e} N² vs {}× the largest gain {:.3e} N² of {} block-sign-flipped copies of itself",
                gain, opts.decoy_factor, max_d, opts.decoys
            ),
            cv_gain,
        ));
    }
    let tau_m = am.servo_delay();
    let beta = full.beta[0];
    let tau = tau_m + beta;
    if tau < 0.0 {
        return Err((
            format!("the fitted delay {:.3} ms is unphysical", 1e3 * tau),
            cv_gain,
        ));
    }
    let iv = fit::interval(boots.iter().map(|b| tau_m + b[0]).collect());
    let contrib: Vec<f64> = cols[col::SKEW].iter().map(|c| beta * c).collect();
    Ok(Some(ForceTiming {
        tau,
        ci: [iv.0, iv.1],
        rel: 1.0 - (full.sse / without.sse).max(0.0).sqrt(),
        rms: dsp::rms(&contrib),
        margin: gain / max_d.max(1e-300),
        contrib,
    }))
}

/// Maps `f` over `xs` on two threads.
fn par_map<T: Sync, R: Send>(xs: &[T], f: impl Fn(&T) -> R + Sync) -> Vec<R> {
    let mid = xs.len() / 2;
    std::thread::scope(|s| {
        let h = s.spawn(|| xs[mid..].iter().map(&f).collect::<Vec<R>>());
        let mut a: Vec<R> = xs[..mid].iter().map(&f).collect();
        a.extend(h.join().expect("worker thread"));
        a
    })
}

/// The model's value of each linear parameter of a placed effect (the fit adds Δ).
fn param_offsets(
    model: &ModelFile,
    p: &Placed,
    ctx: &Ctx,
    rec: &Recording,
) -> Vec<(&'static str, f64)> {
    let e = &model.effects;
    let am = model.actuator_model();
    match p.id {
        EffectId::CoulombFriction => vec![("c_s", e.coulomb_friction.map_or(0.0, |x| x.c_s))],
        EffectId::ViscousDamping => vec![("c_w", e.viscous_damping.map_or(0.0, |x| x.c_w))],
        EffectId::DrumInertia => vec![("inertia", e.drum_inertia.map_or(0.0, |x| x.inertia))],
        EffectId::AngleDependentMoment => {
            let a = e.angle_dependent_moment.unwrap_or(AngleDependentMoment {
                b_sin: 0.0,
                b_cos: 0.0,
            });
            vec![("b_sin", a.b_sin), ("b_cos", a.b_cos)]
        }
        EffectId::ForceSensorBias => vec![("b0", e.force_sensor_bias.map_or(0.0, |x| x.b0))],
        EffectId::SpringNonlinearity => vec![("k2", e.spring_nonlinearity.map_or(0.0, |x| x.k2))],
        EffectId::SecondHarmonicMoment => {
            let a = e.second_harmonic_moment.unwrap_or(SecondHarmonicMoment {
                b2_sin: 0.0,
                b2_cos: 0.0,
            });
            vec![("b2_sin", a.b2_sin), ("b2_cos", a.b2_cos)]
        }
        // a new Stribeck term at the profiled speed (one already in the model stays in
        // the given model's force; the written model carries the found one)
        EffectId::StribeckFriction => vec![("c_st", 0.0)],
        EffectId::WindingRadius => vec![("k_r", am.k_r())],
        EffectId::StiffnessChange => {
            let at = gate_time(ctx, rec, p.regs[0].gate);
            vec![("k_theta_r", am.k_theta_r_at(at.max(rec.t[0])))]
        }
        EffectId::SpringOffsetChange => {
            let at = gate_time(ctx, rec, p.regs[0].gate);
            vec![("theta_0", am.theta_0_at(at))]
        }
        _ => Vec::new(),
    }
}

/// The Stribeck speed of a placed Stribeck term: its grid column, or a refined one.
fn stribeck_speed(ctx: &Ctx, t: &Term) -> f64 {
    match col::STRIBECK.iter().position(|&c| c == t.var) {
        Some(k) => stage::STRIBECK_SPEEDS[k],
        None => ctx.stribeck_refined.unwrap_or(stage::STRIBECK_SPEEDS[1]),
    }
}

fn gate_time(ctx: &Ctx, rec: &Recording, gate: usize) -> f64 {
    if gate == 0 {
        0.0
    } else {
        rec.t[ctx.base.bounds[gate]]
    }
}

/// The given model with the placed effects' fitted parameters.
fn corrected_model(
    model: &ModelFile,
    ctx: &Ctx,
    placed: &[Placed],
    beta: &[f64],
    rec: &Recording,
) -> ModelFile {
    let mut m = *model;
    let mut k = ctx.nuisance.len();
    for p in placed {
        let nb = p.regs.len();
        let b = &beta[k..k + nb];
        k += nb;
        let off = param_offsets(model, p, ctx, rec);
        let v = |j: usize| off[j].1 + b[j];
        let e = &mut m.effects;
        match p.id {
            EffectId::CoulombFriction => e.coulomb_friction = Some(CoulombFriction { c_s: v(0) }),
            EffectId::ViscousDamping => e.viscous_damping = Some(ViscousDamping { c_w: v(0) }),
            EffectId::DrumInertia => e.drum_inertia = Some(DrumInertia { inertia: v(0) }),
            EffectId::AngleDependentMoment => {
                e.angle_dependent_moment = Some(AngleDependentMoment {
                    b_sin: v(0),
                    b_cos: v(1),
                })
            }
            EffectId::ForceSensorBias => e.force_sensor_bias = Some(ForceSensorBias { b0: v(0) }),
            EffectId::SpringNonlinearity => {
                e.spring_nonlinearity = Some(SpringNonlinearity { k2: v(0) })
            }
            EffectId::WindingRadius => e.winding_radius = Some(WindingRadius { k_r: v(0) }),
            EffectId::StiffnessChange => {
                let at = gate_time(ctx, rec, p.regs[0].gate);
                e.stiffness_change = Some(StiffnessChange {
                    k_theta_r: v(0),
                    at,
                    ramp: 0.0,
                })
            }
            EffectId::SpringOffsetChange => {
                let at = gate_time(ctx, rec, p.regs[0].gate);
                e.spring_offset_change = Some(SpringOffsetChange {
                    theta_0: v(0),
                    at,
                    ramp: 0.0,
                })
            }
            EffectId::Backlash => {
                if let Some(i) = p.backlash {
                    e.backlash = Some(Backlash { b: ctx.bgrid[i] })
                }
            }
            EffectId::SecondHarmonicMoment => {
                e.second_harmonic_moment = Some(SecondHarmonicMoment {
                    b2_sin: v(0),
                    b2_cos: v(1),
                })
            }
            EffectId::StribeckFriction => {
                e.stribeck_friction = Some(StribeckFriction {
                    c_st: v(0),
                    v_st: stribeck_speed(ctx, &p.regs[0]),
                })
            }
            EffectId::ServoDelay => {}
        }
    }
    m
}

/// The term of a placed effect at every row.
fn contribution(
    cols: &[Vec<f64>],
    ctx: &Ctx,
    p: &Placed,
    beta: &[f64],
    rec: &Recording,
    sig: &Signals,
    am: &physics::ActuatorModel,
) -> Vec<f64> {
    let n = rec.len();
    if let Some(k) = p.backlash {
        return stage::backlash_column(rec, am, sig, ctx.bgrid[k]);
    }
    let mut c = vec![0.0; n];
    for (t, b) in p.regs.iter().zip(beta) {
        let start = ctx.base.bounds[t.gate];
        let column = if t.var == col::Z {
            &ctx.stribeck_col
        } else {
            &cols[t.var]
        };
        for i in start..n.min(column.len()) {
            c[i] += b * column[i];
        }
    }
    c
}

/// Block windows holding a larger than average share of a series' energy.
fn windows_of(c: &[f64], t: &[f64], bounds: &[usize], blocks: usize) -> Vec<[f64; 2]> {
    let s = bounds.len() - 1;
    let e: Vec<f64> = (0..blocks)
        .map(|k| {
            let (a, b) = (bounds[k * s / blocks], bounds[(k + 1) * s / blocks]);
            c[a..b].iter().map(|x| x * x).sum::<f64>() / (b - a).max(1) as f64
        })
        .collect();
    let mean = e.iter().sum::<f64>() / blocks as f64;
    let mut out: Vec<[f64; 2]> = Vec::new();
    for k in 0..blocks {
        if e[k] >= 0.5 * mean && e[k] > 0.0 {
            let (a, b) = (bounds[k * s / blocks], bounds[(k + 1) * s / blocks] - 1);
            match out.last_mut() {
                Some(w) if (w[1] - t[a]).abs() < 2.0 * (t[1] - t[0]) => w[1] = t[b],
                _ => out.push([t[a], t[b]]),
            }
        }
    }
    out
}

/// Blocks where the residual RMS is over 1.5× the median block's.
fn flagged(r: &[f64], t: &[f64], bounds: &[usize], blocks: usize) -> Vec<[f64; 2]> {
    let s = bounds.len() - 1;
    let e: Vec<f64> = (0..blocks)
        .map(|k| {
            let (a, b) = (bounds[k * s / blocks], bounds[(k + 1) * s / blocks]);
            (r[a..b].iter().map(|x| x * x).sum::<f64>() / (b - a).max(1) as f64).sqrt()
        })
        .collect();
    let mut sorted = e.clone();
    sorted.sort_by(|a, b| a.total_cmp(b));
    let med = sorted[blocks / 2];
    (0..blocks)
        .filter(|&k| e[k] > 1.5 * med)
        .map(|k| {
            [
                t[bounds[k * s / blocks]],
                t[bounds[(k + 1) * s / blocks] - 1],
            ]
        })
        .collect()
}

/// Where in state space a term is largest: the variable and bin with the highest
/// concentration of its mean square.
fn state_region(c: &[f64], rec: &Recording, sig: &Signals) -> String {
    let names = [
        "θw [rad]",
        "θ̇w [rad/s]",
        "θ̈w [rad/s²]",
        "deflection θ̃ [rad]",
    ];
    let vars: [&[f64]; 4] = [&rec.theta_w, &sig.wd, &sig.wdd, &sig.tilde];
    let total = c.iter().map(|x| x * x).sum::<f64>() / c.len() as f64;
    if total <= 0.0 {
        return "nowhere".into();
    }
    let mut best = (0.0, String::new());
    for (name, v) in names.iter().zip(vars) {
        let (lo, hi) = robust_range(v);
        if hi <= lo {
            continue;
        }
        const NB: usize = 6;
        let mut acc = [0.0; NB];
        let mut cnt = [0usize; NB];
        for (x, ci) in v.iter().zip(c) {
            let b = (((x - lo) / (hi - lo)) * NB as f64)
                .floor()
                .clamp(0.0, (NB - 1) as f64) as usize;
            acc[b] += ci * ci;
            cnt[b] += 1;
        }
        for b in 0..NB {
            if cnt[b] * 50 < c.len() {
                continue;
            }
            let ratio = acc[b] / cnt[b] as f64 / total;
            if ratio > best.0 {
                let w = (hi - lo) / NB as f64;
                best = (
                    ratio,
                    format!(
                        "largest where {name} is in [{:.3}, {:.3}] ({:.1}× its mean square there)",
                        lo + b as f64 * w,
                        lo + (b + 1) as f64 * w,
                        ratio
                    ),
                );
            }
        }
    }
    if best.0 < 1.3 {
        "spread evenly over the recorded states".into()
    } else {
        best.1
    }
}

fn robust_range(v: &[f64]) -> (f64, f64) {
    let step = (v.len() / 2000).max(1);
    let mut s: Vec<f64> = v.iter().step_by(step).copied().collect();
    s.sort_by(|a, b| a.total_cmp(b));
    let q = |p: f64| s[((p * (s.len() - 1) as f64) as usize).min(s.len() - 1)];
    (q(0.01), q(0.99))
}

fn sentence(
    id: EffectId,
    params: &BTreeMap<String, f64>,
    rms: f64,
    rel: f64,
    region: &str,
) -> String {
    let ps: Vec<String> = params
        .iter()
        .map(|(k, v)| format!("{k} = {v:.4e}"))
        .collect();
    format!(
        "The model lacks {} ({}): {}; it adds {:.4} N RMS to the force and removes {:.1} % of the residual RMS, {}.",
        id.describe(),
        id.as_str(),
        ps.join(", "),
        rms,
        100.0 * rel,
        region
    )
}

struct ServoResult {
    named: Option<f64>,
    ci: [f64; 2],
    rms_before: f64,
    rms_after: f64,
    rms_term: f64,
    margin: f64,
    limit: f64,
    reason: String,
    sentence: String,
    hold: stage::Hold,
    profile: Profile,
}

/// Profiles the servo stage's delay and decides whether it differs from the model's.
fn servo_stage(
    rec: &Recording,
    am: &physics::ActuatorModel,
    bounds: &[usize],
    blocks: usize,
) -> ServoResult {
    let hold = stage::Hold::detect(&rec.theta_c);
    if hold == stage::Hold::Cycle {
        return servo_stage_cycle(rec, am, bounds, blocks);
    }
    let dt = rec.dt();
    let tau_m = am.servo_delay();
    let n = rec.len();
    let tmax = (4.0 * tau_m)
        .max(0.05)
        .min(0.05 * (rec.t[n - 1] - rec.t[0]));
    // a prime stride, so that it cannot alias with a command staircase period
    let stride = {
        let mut k = (n / 200_000).max(1);
        while k > 2 && (2..k).any(|d| k.is_multiple_of(d)) {
            k += 1;
        }
        k
    };
    let total =
        |tau: f64, stride: usize| -> Vec<f64> { stage::servo_sse(rec, hold, tau, bounds, stride) };
    let coarse: Vec<f64> = (0..=((tmax / 2.5e-4) as usize))
        .map(|k| k as f64 * 2.5e-4)
        .collect();
    let cs = par_map(&coarse, |&tau| total(tau, stride).iter().sum::<f64>());
    let kmin = (0..coarse.len())
        .min_by(|&a, &b| cs[a].total_cmp(&cs[b]))
        .unwrap_or(0);
    let c0 = coarse[kmin];
    let fine: Vec<f64> = (0..=50)
        .map(|k| (c0 - 2.5e-4 + k as f64 * 1e-5).max(0.0))
        .collect();
    let fs_seg: Vec<Vec<f64>> = par_map(&fine, |&tau| total(tau, stride));
    let ftot: Vec<f64> = fs_seg.iter().map(|v| v.iter().sum()).collect();
    let kf = (0..fine.len())
        .min_by(|&a, &b| ftot[a].total_cmp(&ftot[b]))
        .unwrap_or(0);
    let tau_hat = fine[kf];
    // per-block estimates for the spread
    let s = bounds.len() - 1;
    let est: Vec<f64> = (0..blocks)
        .map(|b| {
            let seg = b * s / blocks..(b + 1) * s / blocks;
            let k = (0..fine.len())
                .min_by(|&x, &y| {
                    let a: f64 = fs_seg[x][seg.clone()].iter().sum();
                    let c: f64 = fs_seg[y][seg.clone()].iter().sum();
                    a.total_cmp(&c)
                })
                .unwrap_or(0);
            fine[k]
        })
        .collect();
    let mean = est.iter().sum::<f64>() / blocks as f64;
    let sd = (est.iter().map(|e| (e - mean).powi(2)).sum::<f64>() / (blocks - 1) as f64).sqrt();
    let se = sd / (blocks as f64).sqrt();
    let sse_m: f64 = total(tau_m, 1).iter().sum();
    let sse_h: f64 = total(tau_hat, 1).iter().sum();
    let rms_before = (sse_m / n as f64).sqrt();
    let rms_after = (sse_h / n as f64).sqrt();
    // the command is sampled: where in a sample interval it changed is unknown, so a
    // delay within half a sample of the model's is not a finding
    let ambiguity = 0.5 * dt;
    let limit = ambiguity.max(5.0 * se) + 1e-5;
    let diff = tau_hat - tau_m;
    let th_m = stage::servo_output(rec, hold, tau_m);
    let th_h = stage::servo_output(rec, hold, tau_hat);
    let term: Vec<f64> = th_m.iter().zip(&th_h).map(|(a, b)| b - a).collect();
    let mut prof_x = coarse.clone();
    let mut prof_r: Vec<f64> = cs
        .iter()
        .map(|e| (e * stride as f64 / n as f64).sqrt())
        .collect();
    prof_x.extend(&fine);
    prof_r.extend(ftot.iter().map(|e| (e * stride as f64 / n as f64).sqrt()));
    let mut pr: Vec<(f64, f64)> = prof_x.into_iter().zip(prof_r).collect();
    pr.sort_by(|a, b| a.0.total_cmp(&b.0));
    let named = (diff.abs() > limit && rms_after < 0.9 * rms_before).then_some(tau_hat);
    ServoResult {
        named,
        ci: [tau_hat - 2.0 * se.max(ambiguity / 2.0), tau_hat + 2.0 * se.max(ambiguity / 2.0)],
        rms_before,
        rms_after,
        rms_term: dsp::rms(&term),
        margin: diff.abs() / limit,
        limit,
        reason: format!(
            "servo stage: the profiled delay {:.3} ms is within {:.3} ms of the model's {:.3} ms (half a sample interval or 5 standard errors of the block estimates)",
            1e3 * tau_hat,
            1e3 * limit,
            1e3 * tau_m
        ),
        sentence: format!(
            "The drive lags its command by {:.2} ms, not the model's {:.2} ms: the servo stage θc→θs residual falls by {:.0} % (a force error of up to {:.3} N RMS if the shaft is predicted from the command). The rows sample a held command, so where in a row interval each change happened is unknown: the delay is placed to within about half a row ({:.2} ms) either way.",
            1e3 * tau_hat,
            1e3 * tau_m,
            100.0 * (1.0 - rms_after / rms_before),
            am.actuator.k_theta_r * dsp::rms(&term),
            1e3 * ambiguity
        ),
        hold,
        profile: Profile {
            id: EffectId::ServoDelay.as_str().into(),
            param: "tau [s]".into(),
            x: pr.iter().map(|p| p.0).collect(),
            rms: pr.iter().map(|p| p.1).collect(),
        },
    }
}

/// How long before a row time the shaft may have been sampled, in rows (a DAQ at least
/// four times the control rate).
const SAMPLE_AGE_ROWS: f64 = 0.25;

/// The servo stage on one row per control cycle (the command held from each row time):
/// every delay of the same whole-row lag reproduces the recording identically, so the
/// profile is over lags. The rows show `τ + a` (`a`: how long before the row time the
/// shaft was sampled, at most one row); the data place `τ + a` in `((m−1)·Δ, m·Δ]` for the
/// best lag `m`, and a delay is named only when that excludes the model's.
fn servo_stage_cycle(
    rec: &Recording,
    am: &physics::ActuatorModel,
    bounds: &[usize],
    blocks: usize,
) -> ServoResult {
    let hold = stage::Hold::Cycle;
    let dt = rec.dt();
    let tau_m = am.servo_delay();
    let n = rec.len();
    let span = rec.t[n - 1] - rec.t[0];
    let tmax = (4.0 * tau_m).max(0.05).max(4.0 * dt).min(0.05 * span);
    let m_max = stage::hold_lag(tmax, dt).max(2);
    let lags: Vec<usize> = (0..=m_max).collect();
    let per_seg: Vec<Vec<f64>> = par_map(&lags, |&m| {
        stage::servo_sse(rec, hold, m as f64 * dt, bounds, 1)
    });
    let tot: Vec<f64> = per_seg.iter().map(|v| v.iter().sum()).collect();
    let best = (0..lags.len())
        .min_by(|&a, &b| tot[a].total_cmp(&tot[b]))
        .unwrap_or(0);
    let m_model = stage::hold_lag(tau_m, dt);
    // the shaft is sampled up to a DAQ period before the row time, taken as at most a
    // quarter row (a DAQ at least 4× the control rate; the paper's is 6×): the model's
    // delay is consistent with lag m when τ_m + a ∈ ((m−1)·Δ, m·Δ] for such an a
    let a_max = SAMPLE_AGE_ROWS * dt;
    let consistent = |m: usize| {
        let (lo, hi) = ((m as f64 - 1.0) * dt, m as f64 * dt);
        tau_m + a_max > lo && tau_m <= hi
    };
    let m_alt = stage::hold_lag(tau_m + a_max, dt);
    let lo = (best as f64 - 1.0).max(0.0) * dt;
    let hi = best as f64 * dt;
    let rms = |k: usize| (tot[k.min(lags.len() - 1)] / n as f64).sqrt();
    let rms_before = rms(m_model).min(rms(m_alt));
    let rms_after = rms(best);
    // the lag must win in most time blocks too, not only in total
    let k_c = if tot[m_model.min(m_max)] <= tot[m_alt.min(m_max)] {
        m_model.min(m_max)
    } else {
        m_alt.min(m_max)
    };
    let s = bounds.len() - 1;
    let wins = (0..blocks)
        .filter(|&b| {
            let seg = b * s / blocks..(b + 1) * s / blocks;
            let a: f64 = per_seg[best][seg.clone()].iter().sum();
            let c: f64 = per_seg[k_c][seg].iter().sum();
            a < c
        })
        .count();
    let named_ok = !consistent(best) && rms_after < 0.9 * rms_before && wins * 10 >= blocks * 9;
    // the rows fix whole-row lags only: keep the model's part within a row
    let tau_hat = (tau_m + (best as f64 - m_model as f64) * dt).clamp((lo - a_max).max(0.0), hi);
    let th_m = stage::servo_output(rec, hold, tau_m);
    let th_h = stage::servo_output(rec, hold, tau_hat);
    let term: Vec<f64> = th_m.iter().zip(&th_h).map(|(a, b)| b - a).collect();
    let prof_x: Vec<f64> = lags.iter().map(|&m| m as f64 * dt).collect();
    let prof_r: Vec<f64> = (0..lags.len()).map(rms).collect();
    ServoResult {
        named: named_ok.then_some(tau_hat),
        ci: [lo, hi],
        rms_before,
        rms_after: if named_ok { rms_after } else { rms_before },
        rms_term: dsp::rms(&term),
        margin: if named_ok { rms_before / rms_after.max(1e-300) } else { 0.0 },
        limit: dt,
        reason: format!(
            "servo stage: one row per control cycle ({:.2} ms) with the command held over it, so a delay is resolved only to a row: the shaft follows the command of {} rows before, which fits any delay τ with τ + a in ({:.2}, {:.2}] ms, a being how long before the row time the shaft was sampled (under one DAQ period, taken as at most a quarter row); the model's {:.2} ms {}",
            1e3 * dt,
            best,
            1e3 * lo,
            1e3 * hi,
            1e3 * tau_m,
            if consistent(best) {
                "is among them".to_string()
            } else {
                format!(
                    "is not, but the better lag does not hold up (residual {:.3e} → {:.3e} rad, better in {wins} of {blocks} time blocks)",
                    rms_before, rms_after
                )
            }
        ),
        sentence: format!(
            "The drive lags its command by {} than the model's {:.2} ms: the shaft follows the command held {} rows ({:.2} ms each) before, not {}; the servo stage θc→θs residual falls by {:.0} % (better in {wins} of {blocks} time blocks). On one row per cycle the delay is resolved only to a row: any τ with τ + a in ({:.2}, {:.2}] ms fits as well (a: the shaft sample's age at the row time); {:.2} ms keeps the model's part within a row.",
            if best > m_model { "more" } else { "less" },
            1e3 * tau_m,
            best,
            1e3 * dt,
            m_model,
            100.0 * (1.0 - rms_after / rms_before.max(1e-300)),
            1e3 * lo,
            1e3 * hi,
            1e3 * tau_hat
        ),
        hold,
        profile: Profile {
            id: EffectId::ServoDelay.as_str().into(),
            param: "tau [s] (whole-row lags)".into(),
            x: prof_x,
            rms: prof_r,
        },
    }
}

/// Bootstrap-free interval for a backlash width: grid values whose SSE is within the
/// block-inflated χ²₁ bound of the best.
fn backlash_ci(ctx: &Ctx, placed: &[Placed], pi: usize, k: usize) -> (f64, f64) {
    let grid = backlash_grid();
    let b = ctx.bgrid[k];
    let k = (0..grid.len())
        .min_by(|&x, &y| {
            (grid[x].ln() - b.ln())
                .abs()
                .total_cmp(&(grid[y].ln() - b.ln()).abs())
        })
        .unwrap_or(0);
    let prof: Vec<f64> = (0..grid.len())
        .map(|j| {
            let mut p = placed.to_vec();
            p[pi].backlash = Some(j);
            ctx.sse(&p)
        })
        .collect();
    let (lo, hi) = profile_interval(ctx, &prof, k, &grid);
    (lo.min(b), hi.max(b))
}

fn gate_ci(ctx: &Ctx, placed: &[Placed], pi: usize, g: usize) -> (f64, f64) {
    let s = ctx.base.len();
    let xs: Vec<f64> = (0..s).map(|k| gate_time(ctx, ctx.rec, k)).collect();
    let prof: Vec<f64> = (0..s)
        .map(|k| {
            let mut p = placed.to_vec();
            for t in p[pi].regs.iter_mut() {
                t.gate = k;
            }
            if k == 0 && p[pi].id == EffectId::SpringOffsetChange {
                return f64::INFINITY;
            }
            ctx.sse(&p)
        })
        .collect();
    profile_interval(ctx, &prof, g, &xs)
}

/// Interval of a profiled parameter: where SSE − min < 3.84·σ²·(autocorrelation
/// inflation), the inflation estimated from the block variance of the residual.
fn profile_interval(ctx: &Ctx, prof: &[f64], k: usize, xs: &[f64]) -> (f64, f64) {
    let n = *ctx.base.bounds.last().unwrap_or(&1) as f64;
    let best = prof[k];
    let sigma2 = best / n;
    let bound = best + 3.84 * sigma2 * 20.0;
    let mut lo = k;
    while lo > 0 && prof[lo - 1] < bound {
        lo -= 1;
    }
    let mut hi = k;
    while hi + 1 < prof.len() && prof[hi + 1] < bound {
        hi += 1;
    }
    (xs[lo], xs[hi])
}

fn nonlinear_profiles(ctx: &Ctx, placed: &[Placed], rec: &Recording) -> Vec<Profile> {
    let n = rec.len() as f64;
    let mut out = Vec::new();
    for (pi, p) in placed.iter().enumerate() {
        if p.backlash.is_some() {
            let grid = backlash_grid();
            let r: Vec<f64> = (0..grid.len())
                .map(|j| {
                    let mut q = placed.to_vec();
                    q[pi].backlash = Some(j);
                    (ctx.sse(&q) / n).sqrt()
                })
                .collect();
            out.push(Profile {
                id: p.id.as_str().into(),
                param: "b [rad]".into(),
                x: grid,
                rms: r,
            });
        } else if p.regs.first().is_some_and(|t| t.gate > 0) {
            let s = ctx.base.len();
            let ks: Vec<usize> = (1..s).collect();
            let r: Vec<f64> = ks
                .iter()
                .map(|&k| {
                    let mut q = placed.to_vec();
                    for t in q[pi].regs.iter_mut() {
                        t.gate = k;
                    }
                    (ctx.sse(&q) / n).sqrt()
                })
                .collect();
            out.push(Profile {
                id: p.id.as_str().into(),
                param: "at [s]".into(),
                x: ks.iter().map(|&k| gate_time(ctx, rec, k)).collect(),
                rms: r,
            });
        }
    }
    out
}

/// Experiments that separate two explanations.
fn experiment(a: &str, b: &str) -> String {
    let pair = |x: &str, y: &str| (a == x && b == y) || (a == y && b == x);
    if pair("coulomb_friction", "viscous_damping") {
        "vary the motion amplitude or period (or run a slow constant-speed ramp): dry friction stays c_s at any speed, viscous damping scales with θ̇w".into()
    } else if pair("coulomb_friction", "backlash") {
        "hold the end effector fixed and reverse the shaft slowly: backlash shows a force plateau over a shaft travel of b with the drum still, friction needs the drum to move".into()
    } else if pair("viscous_damping", "encoder_sampling_skew") {
        "turn the drum at several constant speeds with the spring end held and compare: damping is a real force ∝ θ̇w, an encoder sampling skew is an apparent deflection k·δ·θ̇w that disappears when both encoders are latched on one hardware clock".into()
    } else if pair("servo_delay", "encoder_sampling_skew") {
        "command a few slow steps with the drum held and log the drive's own position timestamps (or latch the shaft encoder and the load cell on one hardware clock): a servo delay moves the shaft step after the command, a sampling skew only moves where the shaft sample is read".into()
    } else if pair("coulomb_friction", "stribeck_friction") {
        "run slow constant-speed ramps at several speeds (0.02 to 1 rad/s): Coulomb friction is the same at every speed, Stribeck friction falls off above v_st".into()
    } else if pair("angle_dependent_moment", "second_harmonic_moment")
        || pair("second_harmonic_moment", "winding_radius")
    {
        "move over a wider drum angle (at least half a turn each way): the first harmonic repeats once per turn, the second twice".into()
    } else if pair("force_sensor_bias", "spring_offset_change") {
        "unload the cable and read the load cell: a bias stays, a spring offset does not".into()
    } else if pair("angle_dependent_moment", "winding_radius") {
        "move over a wider drum angle (several turns, or at another mean angle): the imbalance is periodic in θw, the winding radius grows steadily".into()
    } else if pair("stiffness_change", "spring_nonlinearity")
        || pair("stiffness_change", "force_sensor_bias")
        || pair("spring_nonlinearity", "force_sensor_bias")
    {
        "step the target force over a wider range (e.g. 2 N to 16 N): stiffness scales θ̃, the quadratic term θ̃², a bias is constant".into()
    } else if pair("drum_inertia", "viscous_damping") || pair("drum_inertia", "coulomb_friction") {
        "repeat at another motion period: inertia scales with the square of the frequency, damping with the frequency, friction not at all".into()
    } else {
        "repeat with a different motion (another period and amplitude, a slow ramp) so that the two terms stop moving together".into()
    }
}

fn confounded_pairs(
    ctx: &Ctx,
    placed: &[Placed],
    cands: &[(EffectId, Kind)],
    cols: &[Vec<f64>],
    rec: &Recording,
    sig: &Signals,
    am: &physics::ActuatorModel,
) -> Vec<Confounded> {
    let mut out = Vec::new();
    let Some(full) = ctx.fit(placed) else {
        return out;
    };
    for (pi, p) in placed.iter().enumerate() {
        let mut without = placed.to_vec();
        without.remove(pi);
        let Some(f0) = ctx.fit(&without) else {
            continue;
        };
        let gain = f0.cv - full.cv;
        let mut k0 = ctx.nuisance.len();
        for q in &placed[..pi] {
            k0 += q.regs.len();
        }
        let mine = contribution(
            cols,
            ctx,
            p,
            &full.beta[k0..k0 + p.regs.len()],
            rec,
            sig,
            am,
        );
        for &(id, kind) in cands {
            if placed.iter().any(|q| q.id == id) {
                continue;
            }
            let Some((alt, _)) = ctx.place(&without, id, kind, None) else {
                continue;
            };
            let mut swapped = without.clone();
            swapped.push(alt.clone());
            let Some(fs) = ctx.fit(&swapped) else {
                continue;
            };
            if fs.cv - full.cv < 0.1 * gain {
                let nb = alt.regs.len();
                let k1: usize =
                    ctx.nuisance.len() + without.iter().map(|q| q.regs.len()).sum::<usize>();
                let other = contribution(cols, ctx, &alt, &fs.beta[k1..k1 + nb], rec, sig, am);
                out.push(Confounded {
                    named: p.id.as_str().into(),
                    alternative: id.as_str().into(),
                    correlation: correlation(&mine, &other),
                    experiment: experiment(p.id.as_str(), id.as_str()),
                });
            }
        }
        // two named effects whose terms move together: the split between them is uncertain
        for (qi, q) in placed.iter().enumerate().skip(pi + 1) {
            let kq = ctx.nuisance.len() + placed[..qi].iter().map(|x| x.regs.len()).sum::<usize>();
            let theirs = contribution(
                cols,
                ctx,
                q,
                &full.beta[kq..kq + q.regs.len()],
                rec,
                sig,
                am,
            );
            let r = correlation(&mine, &theirs);
            if r.abs() > 0.8 {
                out.push(Confounded {
                    named: p.id.as_str().into(),
                    alternative: q.id.as_str().into(),
                    correlation: r,
                    experiment: format!(
                        "both are named, but their terms correlate at {r:.2} on this recording, so how the residual is split between them is uncertain: {}",
                        experiment(p.id.as_str(), q.id.as_str())
                    ),
                });
            }
        }
        if p.id == EffectId::ViscousDamping && ctx.nuisance.is_empty() {
            // the shaft timing nuisance was left out: this recording cannot separate it
            out.push(Confounded {
                named: p.id.as_str().into(),
                alternative: "encoder_sampling_skew".into(),
                correlation: ctx.skew_cos,
                experiment: experiment("viscous_damping", "encoder_sampling_skew"),
            });
        }
        if p.id == EffectId::ForceSensorBias {
            out.push(Confounded {
                named: p.id.as_str().into(),
                alternative: "spring_offset_change".into(),
                correlation: 1.0,
                experiment: experiment("force_sensor_bias", "spring_offset_change"),
            });
        }
    }
    out
}

fn correlation(a: &[f64], b: &[f64]) -> f64 {
    let ma = dsp::mean(a);
    let mb = dsp::mean(b);
    let (mut sab, mut saa, mut sbb) = (0.0, 0.0, 0.0);
    for (x, y) in a.iter().zip(b) {
        sab += (x - ma) * (y - mb);
        saa += (x - ma).powi(2);
        sbb += (y - mb).powi(2);
    }
    if saa <= 0.0 || sbb <= 0.0 {
        return 1.0;
    }
    sab / (saa * sbb).sqrt()
}

fn summary_text(
    effects: &[Finding],
    before: f64,
    after: f64,
    lim: &DetectionLimit,
    conf: &[Confounded],
) -> String {
    if effects.is_empty() {
        return format!(
            "No effect above the noise: the given model explains the recording (force residual {:.4} N RMS). The smallest effect this recording could have revealed has an RMS of {:.4} N in the force ({:.2}× the residual), or a servo delay change of {:.2} ms.",
            before,
            lim.rms_force,
            lim.relative_to_noise,
            1e3 * lim.servo_delay
        );
    }
    let names: Vec<&str> = effects.iter().map(|e| e.id.as_str()).collect();
    let mut s = format!(
        "The model lacks {}: with {} the force residual falls from {:.4} N to {:.4} N RMS.",
        names.join(", "),
        if names.len() == 1 { "it" } else { "them" },
        before,
        after
    );
    if !conf.is_empty() {
        s.push_str(&format!(
            " {} pair(s) cannot be told apart on this recording; see `confounded`.",
            conf.len()
        ));
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bench::{base_scenario, nominal_model};

    fn recording() -> Recording {
        let run = sim::run(&base_scenario(10.0, 2)).expect("the bench scenario runs");
        Recording::from_daq(&run.daq)
    }

    #[test]
    fn results_that_are_not_numbers_are_named() {
        let rec = recording();
        let d = diagnose(&rec, &nominal_model(), &Options::default(), &mut |_| {});
        assert_eq!(d.check(), Ok(()));
        let mut bad = d.clone();
        bad.rms_before = f64::INFINITY;
        assert_eq!(
            bad.check().unwrap_err(),
            "the fit's `rms_before` is inf, not a number: the recording's values are beyond what the fit can resolve"
        );
        let mut bad = d.clone();
        bad.series.f_corrected[7] = f64::NAN;
        let e = bad.check().unwrap_err();
        assert!(
            e.starts_with("the corrected model's force is NaN at data row 8 (t = "),
            "{e}"
        );
        let mut bad = d.clone();
        bad.corrected.effects.coulomb_friction = Some(CoulombFriction { c_s: 2e9 });
        let e = bad.check().unwrap_err();
        assert!(
            e.starts_with("the corrected model is not physical: invalid parameter `effects.coulomb_friction.c_s` = 2e9"),
            "{e}"
        );
    }

    #[test]
    fn a_model_that_breaks_down_on_the_recording_is_named_at_the_row() {
        // a winding slope that takes the drum radius to zero where θw = 1 rad
        let mut rec = recording();
        rec.theta_w[3000] = 1.0;
        let mut model = nominal_model();
        model.effects.winding_radius = Some(WindingRadius { k_r: -0.06 });
        let d = diagnose(&rec, &model, &Options::default(), &mut |_| {});
        let e = d.check().unwrap_err();
        assert!(e.starts_with("the given model's force is "), "{e}");
        assert!(e.contains(" at data row 3001 (t = "), "{e}");
    }
}
