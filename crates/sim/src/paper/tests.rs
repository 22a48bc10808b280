//! The twelve tests, their analysis and figures.

use super::numbers::*;
use super::report::{Check, FigureEntry, PaperResults};
use super::{base_estimator, driver_offset, scenario, windowed_spring, PaperOptions, TD};
use crate::analysis::{self, amplitude, delays, force_error, smooth, smooth_derivative, window};
use crate::closed_loop::{run_with_progress, Event, Run, Scenario, SimError};
use control::{
    fit_columns, sgn, AdaptiveDelayConfig, ControllerKind, DelayMode, ModelRegression,
    WindowedModelConfig,
};
use physics::effects::{SpringOffsetChange, StiffnessChange};
use physics::{Configuration, EeTrajectory, ForceTrajectory};
use plot::{Figure, Panel};
use std::f64::consts::PI;
use std::sync::Mutex;

/// Progress callback: test name and completed fraction of that test.
pub type Progress<'a> = &'a (dyn Fn(&str, f64) + Sync);

/// Most points a plotted series keeps before the plot's own decimation.
const MAX_POINTS: usize = 40_000;

fn thin(t: &[f64], y: &[f64]) -> (Vec<f64>, Vec<f64>) {
    let n = t.len().div_ceil(MAX_POINTS).max(1);
    (analysis::every(t, n), analysis::every(y, n))
}

fn line(p: Panel, label: &str, t: &[f64], y: &[f64]) -> Panel {
    let (a, b) = thin(t, y);
    p.line(label, &a, &b)
}

fn sim(name: &str, s: &Scenario, progress: Progress) -> Result<Run, SimError> {
    run_with_progress(s, &mut |x| progress(name, x))
}

fn ms(x: f64) -> f64 {
    x * 1e3
}

fn mean(x: &[f64]) -> f64 {
    dsp::mean(x)
}

/// Mean of successive differences.
fn mean_step(x: &[f64]) -> f64 {
    if x.len() < 2 {
        return f64::NAN;
    }
    (x[x.len() - 1] - x[0]) / (x.len() - 1) as f64
}

fn rel_err(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs().max(1e-12)
}

/// Runs jobs on `threads` workers, in order of submission; results in job order.
fn parallel<R: Send>(threads: usize, jobs: Vec<Box<dyn FnOnce() -> R + Send + '_>>) -> Vec<R> {
    let n = jobs.len();
    let queue = Mutex::new(jobs.into_iter().enumerate().collect::<Vec<_>>());
    let results: Mutex<Vec<Option<R>>> = Mutex::new((0..n).map(|_| None).collect());
    std::thread::scope(|s| {
        for _ in 0..threads.max(1) {
            s.spawn(|| loop {
                let job = {
                    let mut q = queue.lock().unwrap_or_else(|e| e.into_inner());
                    if q.is_empty() {
                        break;
                    }
                    q.remove(0)
                };
                let r = (job.1)();
                results.lock().unwrap_or_else(|e| e.into_inner())[job.0] = Some(r);
            });
        }
    });
    results
        .into_inner()
        .unwrap_or_else(|e| e.into_inner())
        .into_iter()
        .map(|r| r.expect("every job ran"))
        .collect()
}

// ---------------------------------------------------------------- Test 1

fn test1(o: &PaperOptions, progress: Progress) -> Result<(Test1, Vec<FigureEntry>), SimError> {
    let d = if o.quick { 120.0 } else { 600.0 };
    let at = 0.5 * d;
    let ramp = if o.quick { 10.0 } else { 30.0 };
    let mut s = scenario(
        Configuration::FixedEndEffector,
        EeTrajectory::fixed(0.0),
        ForceTrajectory::harmonic(),
        ControllerKind::Eq7,
        d,
        o.seed,
    );
    s.actuator.effects.stiffness_change = Some(StiffnessChange {
        k_theta_r: 7.7,
        at,
        ramp,
    });
    s.actuator.effects.spring_offset_change = Some(SpringOffsetChange {
        theta_0: 0.36,
        at,
        ramp,
    });
    s.estimator.spring = windowed_spring(TD);
    let r = sim("test 1", &s, progress)?;
    let c = &r.cycles;
    let idx = |t: f64| c.t.partition_point(|&x| x < t).min(c.t.len() - 1);
    let before = idx(at - 1.0);
    let end = c.t.len() - 1;
    let q = d / 600.0;
    let mae_w = |a: f64, b: f64| analysis::mae(&r.daq, window(&r.daq.t, a, b));
    // Figure 12(b): the sample interval, linear and quadratic deflection models
    let (s0, s1) = (at - 40.0 * q, at - 20.0 * q);
    let wi = window(&r.daq.t, s0, s1);
    let defl: Vec<f64> = wi
        .clone()
        .map(|i| r.daq.theta_s[i] - r.daq.theta_w[i])
        .collect();
    let f: Vec<f64> = r.daq.f[wi.clone()].to_vec();
    let defl2: Vec<f64> = defl.iter().map(|x| x * x).collect();
    let lin = fit_columns(&[&defl], &f)?;
    let quad = fit_columns(&[&defl, &defl2], &f)?;
    let res_lin: Vec<f64> = (0..f.len())
        .map(|i| f[i] - lin[0] - lin[1] * defl[i])
        .collect();
    let res_quad: Vec<f64> = (0..f.len())
        .map(|i| f[i] - quad[0] - quad[1] * defl[i] - quad[2] * defl2[i])
        .collect();
    let n = Test1 {
        change_at_s: at,
        k_true_before: c.true_k_theta_r[before],
        k_est_before: c.estimate[before].k_theta_r,
        k_true_after: c.true_k_theta_r[end],
        k_est_after: c.estimate[end].k_theta_r,
        theta_0_true_after: c.true_theta_0[end],
        theta_0_est_after: c.estimate[end].theta_0,
        mae_before_n: mae_w(50.0 * q, at)?,
        mae_transition_n: mae_w(at, at + 60.0 * q)?,
        mae_after_n: mae_w(d - 60.0 * q, d)?,
        residual_rms_linear_n: dsp::rms(&res_lin),
        residual_rms_quadratic_n: dsp::rms(&res_quad),
    };
    let ft = smooth(&force_error(&r.daq), r.daq.dt, 10.0);
    let k_app: Vec<f64> = c.estimate.iter().map(|e| e.k_theta_r).collect();
    let k_mon: Vec<f64> = c.estimate.iter().map(|e| e.monitored_k_theta_r).collect();
    let th_app: Vec<f64> = c.estimate.iter().map(|e| e.theta_0).collect();
    let fig_a = Figure::new("Figure 12(a) — Test 1: force tracking with adaptive spring characteristics, fixed end effector")
        .panel(line(line(Panel::new("force", "t [s]", "N"), "f", &r.daq.t, &r.daq.f), "f_c", &r.daq.t, &r.daq.f_c))
        .panel(line(Panel::new("force error f − f_c (10 Hz)", "t [s]", "N"), "f̃", &r.daq.t, &ft).span(at, at + ramp))
        .panel(line(line(line(Panel::new("stiffness k_θ,r", "t [s]", "N/rad"), "applied k̂", &c.t, &k_app), "estimated (monitored)", &c.t, &k_mon), "simulator truth", &c.t, &c.true_k_theta_r))
        .panel(line(line(Panel::new("offset θ0", "t [s]", "rad"), "applied θ̂0", &c.t, &th_app), "simulator truth", &c.t, &c.true_theta_0));
    let ts: Vec<f64> = r.daq.t[wi.clone()].to_vec();
    let fc: Vec<f64> = r.daq.f_c[wi.clone()].to_vec();
    let fig_b = Figure::new("Figure 12(b) — Test 1: sample interval")
        .panel(line(
            line(Panel::new("force", "t [s]", "N"), "f", &ts, &f),
            "f_c",
            &ts,
            &fc,
        ))
        .panel(line(
            Panel::new("spring deflection θs − θw", "t [s]", "rad"),
            "θs − θw",
            &ts,
            &defl,
        ))
        .panel(line(
            line(
                Panel::new("f minus the modelled force", "t [s]", "N"),
                "linear model",
                &ts,
                &res_lin,
            ),
            "second-order model",
            &ts,
            &res_quad,
        ));
    let figs = vec![
        FigureEntry {
            number: 12,
            title: "(From Test 1) Force tracking with adaptive spring characteristics with fixed end effector".into(),
            paper: "The spring characteristic alters significantly after about 300 s; the force error grows, then falls again once the online k̂θ,r and θ̂0 settle. On a sample interval the residual after the linear deflection model and after a second-order model are similar: the linear model suffices.".into(),
            ours: format!(
                "The simulator's spring changes at {at:.0} s (k {:.3} → {:.3} N/rad, θ0 0.30 → 0.36 rad over {ramp:.0} s). MAE_f* {:.4} N before, {:.4} N in the minute after the change, {:.4} N at the end; k̂ ends at {:.3} N/rad (truth {:.3}), θ̂0 at {:.3} rad (truth {:.3}). Residual RMS on the sample interval: linear {:.4} N, second-order {:.4} N.",
                n.k_true_before, n.k_true_after, n.mae_before_n, n.mae_transition_n, n.mae_after_n,
                n.k_est_after, n.k_true_after, n.theta_0_est_after, n.theta_0_true_after,
                n.residual_rms_linear_n, n.residual_rms_quadratic_n
            ),
            figure: fig_a,
        },
        FigureEntry {
            number: 12,
            title: "(From Test 1) Sample interval".into(),
            paper: "Force, deflection, and the remaining error after subtracting the linear and the second-order deflection-to-force models.".into(),
            ours: format!("Interval {s0:.0}-{s1:.0} s."),
            figure: fig_b,
        },
    ];
    Ok((n, figs))
}

// ---------------------------------------------------------------- Test 2

fn test2(o: &PaperOptions, progress: Progress) -> Result<(Test2, Vec<FigureEntry>), SimError> {
    let force = ForceTrajectory::sweeping(false);
    let d = if o.quick {
        60.0
    } else {
        force.schedule.duration()
    };
    let mut s = scenario(
        Configuration::FixedEndEffector,
        EeTrajectory::fixed(0.0),
        force.clone(),
        ControllerKind::Eq7,
        d,
        o.seed + 1,
    );
    s.estimator.spring = windowed_spring(TD);
    let r = sim("test 2", &s, progress)?;
    let ft = force_error(&r.daq);
    let tau_fs = r.truth.servo_delay + 0.5 * TD + r.truth.tau_aa;
    let mut n = Test2::default();
    for (i, &(period, _)) in force.schedule.segments().iter().enumerate() {
        let t0 = force.schedule.starts()[i];
        if t0 + period > d {
            break;
        }
        let w = window(&r.daq.t, t0, t0 + period);
        let a = amplitude(&r.daq.t[w.clone()], &ft[w], 2.0 * PI / period);
        n.period_s.push(period);
        n.error_amplitude_n.push(a);
        n.expected_lag_error_n
            .push(force.amplitude * 2.0 * PI / period * tau_fs);
    }
    let k_app: Vec<f64> = r.cycles.estimate.iter().map(|e| e.k_theta_r).collect();
    let th_app: Vec<f64> = r.cycles.estimate.iter().map(|e| e.theta_0).collect();
    n.k_est_std = dsp::std_dev(&k_app[k_app.len() / 10..]);
    n.mae_n = analysis::mae(&r.daq, window(&r.daq.t, 5.0, d))?;
    let f10 = smooth(&r.daq.f, r.daq.dt, 10.0);
    let ft10: Vec<f64> = f10.iter().zip(&r.daq.f_c).map(|(a, b)| a - b).collect();
    let freq: Vec<f64> = n.period_s.iter().map(|p| 1.0 / p).collect();
    let fig = Figure::new("Figure 13 — Test 2: force tracking with adaptive spring characteristics and harmonic sweeping target force")
        .panel(line(line(Panel::new("(a) force (f filtered at 10 Hz)", "t [s]", "N"), "f", &r.daq.t, &f10), "f_c", &r.daq.t, &r.daq.f_c))
        .panel(line(Panel::new("force error f̃ (10 Hz)", "t [s]", "N"), "f̃", &r.daq.t, &ft10))
        .panel(Panel::new("error amplitude per period against frequency", "1/T_c [Hz]", "N").points("measured", &freq, &n.error_amplitude_n).line("expected lag A·ω·τ_fs", &freq, &n.expected_lag_error_n))
        .panel(line(Panel::new("(b) online spring characteristics", "t [s]", "N/rad"), "k̂", &r.cycles.t, &k_app))
        .panel(line(Panel::new("", "t [s]", "rad"), "θ̂0", &r.cycles.t, &th_app));
    let last = n.error_amplitude_n.last().copied().unwrap_or(f64::NAN);
    let last_exp = n.expected_lag_error_n.last().copied().unwrap_or(f64::NAN);
    let fe = FigureEntry {
        number: 13,
        title: "(From Test 2) Force tracking with adaptive spring characteristics and harmonic sweeping target force".into(),
        paper: "The force feedforward behaves well up to the highest frequencies; the growth of f̃ at high frequency is mostly the phase lag of the feedforward delay τ_fs. The spring estimates stay stable.".into(),
        ours: format!(
            "MAE_f* {:.4} N. At the fastest period ({:.2} s) the error amplitude is {last:.4} N against {last_exp:.4} N expected from the lag τ_fs = τ_cs + T_d/2 + τ_aa = {:.1} ms. k̂ standard deviation {:.4} N/rad.",
            n.mae_n, n.period_s.last().copied().unwrap_or(f64::NAN), ms(tau_fs), n.k_est_std
        ),
        figure: fig,
    };
    Ok((n, vec![fe]))
}

// ---------------------------------------------------------------- Test 3

fn test3(o: &PaperOptions, progress: Progress) -> Result<(Test3, Vec<FigureEntry>), SimError> {
    let forces = [4.0, 8.0, 12.0];
    let period = if o.quick { 60.0 } else { 600.0 };
    let mut n = Test3 {
        forces_n: forces.to_vec(),
        ..Test3::default()
    };
    let truth = physics::ActuatorModel::paper().effects;
    let adm = truth
        .angle_dependent_moment
        .unwrap_or(physics::effects::AngleDependentMoment {
            b_sin: 0.0,
            b_cos: 0.0,
        });
    n.beta_m_truth = [
        0.0,
        adm.b_sin,
        adm.b_cos,
        -truth.coulomb_friction.map_or(0.0, |c| c.c_s),
    ];
    let mut pooled: [Vec<f64>; 4] = Default::default();
    let mut panel = Panel::new("f̃ filtered at 1 Hz against θw", "θw [rad]", "N");
    for (j, &fc) in forces.iter().enumerate() {
        let amp = 10.0 * PI / 3.0;
        let ee = EeTrajectory::harmonic(driver_offset(amp), amp, period);
        let s = scenario(
            Configuration::Driven,
            ee,
            ForceTrajectory::constant(fc),
            ControllerKind::Eq7,
            period,
            o.seed + 10 + j as u64,
        );
        let r = sim(&format!("test 3 ({fc} N)"), &s, progress)?;
        let w = window(&r.daq.t, 5.0, period);
        // f̃ filtered at 1 Hz as in Figure 14; the regressors through the same filter
        let th = &r.daq.theta_w[w.clone()];
        let lp = |x: &[f64]| smooth(x, r.daq.dt, 1.0);
        let ft = lp(&force_error(&r.daq)[w.clone()]);
        let vel = smooth_derivative(th, r.daq.dt, 1.0);
        let sn = lp(&th.iter().map(|x| x.sin()).collect::<Vec<_>>());
        let cs = lp(&th.iter().map(|x| x.cos()).collect::<Vec<_>>());
        let sg = lp(&vel.iter().map(|&v| sgn(v)).collect::<Vec<_>>());
        let b = fit_columns(&[&sn, &cs, &sg], &ft)?;
        n.beta_m_by_force.push([b[0], b[1], b[2], b[3]]);
        let model: Vec<f64> = (0..ft.len())
            .map(|i| b[0] + b[1] * sn[i] + b[2] * cs[i] + b[3] * sg[i])
            .collect();
        let (x, y) = thin(th, &ft);
        panel = panel.points(&format!("f_c = {fc} N"), &x, &y);
        let (x, y) = thin(th, &model);
        panel = panel.points(&format!("model {fc} N"), &x, &y);
        pooled[0].extend_from_slice(&sn);
        pooled[1].extend_from_slice(&cs);
        pooled[2].extend_from_slice(&sg);
        pooled[3].extend_from_slice(&ft);
    }
    let b = fit_columns(&[&pooled[0], &pooled[1], &pooled[2]], &pooled[3])?;
    n.beta_m = [b[0], b[1], b[2], b[3]];
    n.c_s_r = -b[3];
    let fe = FigureEntry {
        number: 14,
        title: "(From Test 3) Resulting forces with slow end effector trajectory and regression model, f̃ filtered at 1 Hz".into(),
        paper: "The force error splits into a directional part c_s,r·sgn(θ̇w) and an angle-dependent part f0 + k1 sin θw + k2 cos θw; the regression on X_m = [1 sin cos sgn] follows the trend.".into(),
        ours: format!(
            "Pooled fit β_m = [{:.4}, {:.4}, {:.4}, {:.4}] N against the simulator's [0, {:.3}, {:.3}, {:.3}]; c_s,r = {:.4} N. Per force: {}.",
            b[0], b[1], b[2], b[3], n.beta_m_truth[1], n.beta_m_truth[2], n.beta_m_truth[3], n.c_s_r,
            n.beta_m_by_force.iter().zip(&forces).map(|(b, f)| format!("{f} N: β_sgn {:.4}, β_cos {:.4}", b[3], b[2])).collect::<Vec<_>>().join("; ")
        ),
        figure: Figure::new("Figure 14 — Test 3: force error against drum angle, slow trajectory").panel(panel),
    };
    Ok((n, vec![fe]))
}

// ---------------------------------------------------------------- Test 4 and Table 3

fn fast_scenario(kind: ControllerKind, duration: f64, seed: u64) -> Scenario {
    let ee = EeTrajectory::fast(driver_offset(2.0 * PI / 3.0));
    scenario(
        Configuration::Driven,
        ee,
        ForceTrajectory::constant(8.0),
        kind,
        duration,
        seed,
    )
}

fn test4(
    o: &PaperOptions,
    beta_sgn: f64,
    progress: Progress,
) -> Result<(Test4, Table3, Vec<FigureEntry>), SimError> {
    let d = if o.quick { 20.0 } else { 60.0 };
    let mut n = Test4::default();
    let mut t3 = Table3::default();
    let k = physics::ActuatorModel::paper().actuator.k_theta_r;
    let mut err_panel = Panel::new("force error f̃ (1 Hz), one run per T_d", "t [s]", "N");
    let mut tau_panel = Panel::new("delays estimated by (18) on 8 s windows", "t [s]", "ms");
    let (mut tw, mut twc, mut tws, mut tcs) = (vec![], vec![], vec![], vec![]);
    for (j, td) in [0.005, 0.010, 0.020].into_iter().enumerate() {
        let mut s = fast_scenario(ControllerKind::Eq7, d, o.seed + 20 + j as u64);
        s.td = td;
        s.estimator = base_estimator(td, 0.0);
        let r = sim(&format!("test 4 (T_d = {} ms)", ms(td)), &s, progress)?;
        let off = j as f64 * d;
        let w = window(&r.daq.t, 8.0, d);
        let est = delays(&r.daq, w.clone(), k, Some(beta_sgn))?;
        n.td_ms.push(ms(td));
        n.tau_wc_ms.push(ms(est.tau_wc));
        n.tau_wc_expected_ms.push(ms(1.5 * td));
        n.tau_ws_ms.push(ms(est.tau_ws_eq18));
        n.tau_cs_ms.push(ms(est.tau_cs));
        n.mae_n.push(analysis::mae(&r.daq, w)?);
        if j == 0 {
            t3 = Table3 {
                tau_ws_ms_eq18: ms(est.tau_ws_eq18),
                tau_ws_ms_eq19: ms(est.tau_ws_eq19),
                tau_wc_ms: ms(est.tau_wc),
                tau_cs_ms: ms(est.tau_cs),
                truth_ms: [
                    ms(r.truth.tau_ws),
                    ms(r.truth.tau_ws + r.truth.tau_damping),
                    ms(r.truth.tau_wc),
                    ms(r.truth.tau_cs),
                ],
            };
        }
        let ft = smooth(&force_error(&r.daq), r.daq.dt, 1.0);
        let t: Vec<f64> = r.daq.t.iter().map(|x| x + off).collect();
        err_panel = line(err_panel, &format!("T_d = {} ms", ms(td)), &t, &ft);
        let mut a = 8.0;
        while a + 8.0 <= d {
            let e = delays(&r.daq, window(&r.daq.t, a, a + 8.0), k, Some(beta_sgn))?;
            tw.push(off + a + 4.0);
            twc.push(ms(e.tau_wc));
            tws.push(ms(e.tau_ws_eq18));
            tcs.push(ms(e.tau_cs));
            a += 8.0;
        }
        tau_panel = tau_panel.hline(ms(1.5 * td), &format!("1.5·T_d = {} ms", ms(1.5 * td)));
    }
    tau_panel = tau_panel
        .points("τ̂_wc", &tw, &twc)
        .points("τ̂_ws", &tw, &tws)
        .points("τ̂_cs", &tw, &tcs);
    let fe = FigureEntry {
        number: 15,
        title: "(From Test 4) Delay estimation with fast end effector trajectory and f_c = 8 N, increasing control cycle times T_d".into(),
        paper: "The effective delay of sampling at T_d is T_d/2; with the cycle delay τ_cc = T_d, τ_wc = 1.5·T_d holds as T_d increases (5, 10, 20 ms).".into(),
        ours: format!(
            "τ̂_wc = {} ms for T_d = {} ms (1.5·T_d = {} ms); τ̂_cs = {} ms (servo truth {:.1} ms).",
            fmt_list(&n.tau_wc_ms), fmt_list(&n.td_ms), fmt_list(&n.tau_wc_expected_ms), fmt_list(&n.tau_cs_ms), t3.truth_ms[3]
        ),
        figure: Figure::new("Figure 15 — Test 4: delays against the control cycle time").panel(err_panel).panel(tau_panel),
    };
    Ok((n, t3, vec![fe]))
}

fn fmt_list(x: &[f64]) -> String {
    x.iter()
        .map(|v| format!("{v:.2}"))
        .collect::<Vec<_>>()
        .join(", ")
}

// ---------------------------------------------------------------- Test 5

fn test5(o: &PaperOptions, progress: Progress) -> Result<(Test5, Vec<FigureEntry>), SimError> {
    let periods = if o.quick { 3.0 } else { 10.0 };
    let seg = 4.0 * periods;
    let steps = 5u32;
    let mut s = fast_scenario(ControllerKind::Eq7, seg * steps as f64, o.seed + 30);
    s.events = (0..steps)
        .map(|i| (i as f64 * seg, Event::ExtraDelayCycles(i)))
        .collect();
    let r = sim("test 5", &s, progress)?;
    let k = s.actuator.actuator.k_theta_r;
    let ft = force_error(&r.daq);
    let vel = smooth_derivative(&r.daq.theta_w, r.daq.dt, 10.0);
    let om = 2.0 * PI / 4.0;
    let mut n = Test5::default();
    for i in 0..steps {
        let w = window(&r.daq.t, i as f64 * seg + 4.0, (i + 1) as f64 * seg);
        let t = &r.daq.t[w.clone()];
        n.added_delay_ms.push(ms(i as f64 * TD));
        n.force_amplitude_n.push(amplitude(t, &ft[w.clone()], om));
        n.velocity_amplitude_rad_s
            .push(amplitude(t, &vel[w.clone()], om));
        let e = delays(&r.daq, w, k, None)?;
        n.tau_ws_ms.push(ms(e.tau_ws_eq18));
        n.tau_wc_ms.push(ms(e.tau_wc));
        n.tau_cs_ms.push(ms(e.tau_cs));
    }
    n.delta_force_amplitude_n = mean_step(&n.force_amplitude_n);
    n.expected_delta_force_amplitude_n = TD * mean(&n.velocity_amplitude_rad_s) * k;
    n.delta_tau_ws_ms = mean_step(&n.tau_ws_ms);
    n.delta_tau_wc_ms = mean_step(&n.tau_wc_ms);
    n.delta_tau_cs_ms = mean_step(&n.tau_cs_ms);
    let ft1 = smooth(&ft, r.daq.dt, 1.0);
    let mid: Vec<f64> = (0..steps).map(|i| (i as f64 + 0.5) * seg).collect();
    let expected: Vec<f64> = (0..steps)
        .map(|i| n.force_amplitude_n[0] + i as f64 * n.expected_delta_force_amplitude_n)
        .collect();
    let fig = Figure::new("Figure 16 — Test 5: artificial delay +5 ms every 10th period")
        .panel(line(
            Panel::new("force error f̃ (1 Hz)", "t [s]", "N"),
            "f̃",
            &r.daq.t,
            &ft1,
        ))
        .panel(
            Panel::new("amplitude of f̃ at the trajectory frequency", "t [s]", "N")
                .points("measured", &mid, &n.force_amplitude_n)
                .line("first + Δτ·a·k per step", &mid, &expected),
        )
        .panel(
            Panel::new("delays by (18)", "t [s]", "ms")
                .points("τ̂_ws", &mid, &n.tau_ws_ms)
                .points("τ̂_wc", &mid, &n.tau_wc_ms)
                .points("τ̂_cs", &mid, &n.tau_cs_ms),
        );
    let fe = FigureEntry {
        number: 16,
        title: "(From Test 5) Delay estimation with fast end effector trajectory and f_c = 8 N, artificial delay +5 ms every 10th period".into(),
        paper: "With a = 1.36 rad/s, each +5 ms raises the force amplitude by ΔF = Δτ·a·k = 0.056 N, and τ̂_ws, τ̂_wc, τ̂_cs each by 5 ms; this holds closely.".into(),
        ours: format!(
            "a = {:.3} rad/s; the force amplitude grows by {:.4} N per step against Δτ·a·k = {:.4} N; the delays grow by {:.2} (τ̂_ws), {:.2} (τ̂_wc), {:.2} (τ̂_cs) ms per step.",
            mean(&n.velocity_amplitude_rad_s), n.delta_force_amplitude_n, n.expected_delta_force_amplitude_n,
            n.delta_tau_ws_ms, n.delta_tau_wc_ms, n.delta_tau_cs_ms
        ),
        figure: fig,
    };
    Ok((n, vec![fe]))
}

// ---------------------------------------------------------------- sweeping runs

/// The Table 2 sweeping trajectory (10 periods a step; 1 in quick mode, cut at 90 s).
fn sweep(o: &PaperOptions) -> (EeTrajectory, f64) {
    let amp = 2.0 * PI / 3.0;
    let mut ee = EeTrajectory::sweeping(driver_offset(amp), if o.quick { 1 } else { 10 });
    ee.offset = driver_offset(amp);
    let d = ee.schedule.duration();
    (ee, if o.quick { d.min(90.0) } else { d })
}

/// Analysis windows of a sweep: `(T_2, t0, t1)` per step that fits in `duration`,
/// skipping the first period of a step (the transient of the step) when it has more.
fn sweep_windows(ee: &EeTrajectory, duration: f64) -> Vec<(f64, f64, f64)> {
    let sch = &ee.schedule;
    sch.segments()
        .iter()
        .zip(sch.starts())
        .filter_map(|(&(p, c), &t0)| {
            let t1 = t0 + p * c as f64;
            let a = if c > 1 { t0 + p } else { t0 };
            (t1 <= duration + 1e-9).then_some((p, a, t1))
        })
        .collect()
}

fn sweep_scenario(o: &PaperOptions, kind: ControllerKind, seed: u64) -> (Scenario, EeTrajectory) {
    let (ee, d) = sweep(o);
    let mut s = scenario(
        Configuration::Driven,
        ee.clone(),
        ForceTrajectory::constant(8.0),
        kind,
        d,
        seed,
    );
    s.log_every = if o.quick { 1 } else { 2 };
    (s, ee)
}

/// Per step of a sweep: `T_2` and MAE_f*; and the whole-sweep MAE_f*.
type SweepMae = (Vec<f64>, Vec<f64>, f64);

/// Per-step MAE_f* and the whole-sweep MAE_f* (after the first 10 s).
fn sweep_mae(r: &Run, ee: &EeTrajectory, duration: f64) -> Result<SweepMae, SimError> {
    let mut per = vec![];
    let mut periods = vec![];
    for (p, a, b) in sweep_windows(ee, duration) {
        periods.push(p);
        per.push(analysis::mae(&r.daq, window(&r.daq.t, a, b))?);
    }
    let all = analysis::mae(&r.daq, window(&r.daq.t, 10.0, duration))?;
    Ok((periods, per, all))
}

// ---------------------------------------------------------------- Test 6 and Table 4

/// The Table 4 regression on a log and its (filtered) columns.
struct Table4Fit {
    beta: Vec<f64>,
    range: std::ops::Range<usize>,
    sin: Vec<f64>,
    cos: Vec<f64>,
    sgn: Vec<f64>,
    vel: Vec<f64>,
    acc: Vec<f64>,
    y: Vec<f64>,
}

/// Table 4: y = f̃, X = [1 sin cos sgn θ̇w θ̈w] on all data after 10 s.
///
/// The regressors come from θw smoothed at 20 Hz (derivatives of a quantised
/// encoder need it); then y and every column pass the same 5 Hz zero-phase
/// low-pass, which keeps the linear relation between them exact.
fn table4_fit(r: &Run, duration: f64) -> Result<Table4Fit, SimError> {
    let dt = r.daq.dt;
    let range = window(&r.daq.t, 10.0, duration);
    let th = smooth(&r.daq.theta_w[range.clone()], dt, 20.0);
    let vel = dsp::derivative(&th, dt);
    let acc = smooth_derivative(&vel, dt, 20.0);
    let lp = |x: &[f64]| smooth(x, dt, 5.0);
    let y = lp(&force_error(&r.daq)[range.clone()]);
    let sin = lp(&th.iter().map(|x| x.sin()).collect::<Vec<_>>());
    let cos = lp(&th.iter().map(|x| x.cos()).collect::<Vec<_>>());
    let sgn_ = lp(&vel.iter().map(|&v| sgn(v)).collect::<Vec<_>>());
    let (vel, acc) = (lp(&vel), lp(&acc));
    let beta = fit_columns(&[&sin, &cos, &sgn_, &vel, &acc], &y)?;
    Ok(Table4Fit {
        beta,
        range,
        sin,
        cos,
        sgn: sgn_,
        vel,
        acc,
        y,
    })
}

/// Table 4 again on a plant without spring creep: what the regression finds when
/// the actuator does not drift during the 69-minute sweep.
fn test6_stationary(o: &PaperOptions, progress: Progress) -> Result<Table4, SimError> {
    let (mut s, _) = sweep_scenario(o, ControllerKind::Eq7, o.seed + 61);
    s.actuator.effects.spring_creep = None;
    let r = sim("test 6 (no creep)", &s, progress)?;
    let b = table4_fit(&r, s.duration)?.beta;
    Ok(Table4 {
        beta_0: b[0],
        beta_sin: b[1],
        beta_cos: b[2],
        beta_sgn: b[3],
        beta_dtheta: b[4],
        beta_ddtheta: b[5],
    })
}

struct Test6Out {
    n: Test6,
    table4: Table4,
    truth: Table4,
    mae_all: f64,
    figs: Vec<FigureEntry>,
}

fn test6(o: &PaperOptions, progress: Progress) -> Result<Test6Out, SimError> {
    let horizon = 0.015;
    let (mut s, ee) = sweep_scenario(o, ControllerKind::Eq7, o.seed + 60);
    // prediction is only monitored in Test 6
    s.estimator.delay = DelayMode::Fixed { tau_pred: horizon };
    let r = sim("test 6", &s, progress)?;
    let d = s.duration;
    let dt = r.daq.dt;
    let k = s.actuator.actuator.k_theta_r;
    // Table 4: y = f̃, X = [1 sin cos sgn θ̇w θ̈w] on all data after 10 s
    let fit = table4_fit(&r, d)?;
    let (b, w) = (fit.beta, fit.range.clone());
    let (sn, cs, sg, vel, acc, ft) = (&fit.sin, &fit.cos, &fit.sgn, &fit.vel, &fit.acc, &fit.y);
    let table4 = Table4 {
        beta_0: b[0],
        beta_sin: b[1],
        beta_cos: b[2],
        beta_sgn: b[3],
        beta_dtheta: b[4],
        beta_ddtheta: b[5],
    };
    let e = &s.actuator.effects;
    let tau = r.truth.tau_ws;
    let c_w = e.viscous_damping.map_or(0.0, |c| c.c_w);
    let inertia = e.drum_inertia.map_or(0.0, |c| c.inertia);
    let adm = e
        .angle_dependent_moment
        .unwrap_or(physics::effects::AngleDependentMoment {
            b_sin: 0.0,
            b_cos: 0.0,
        });
    let truth = Table4 {
        beta_0: e.force_sensor_bias.map_or(0.0, |b| b.b0),
        beta_sin: adm.b_sin,
        beta_cos: adm.b_cos,
        beta_sgn: -e.coulomb_friction.map_or(0.0, |c| c.c_s),
        // f̃ = k(θw(t−τ) − θw(t)) − c_w θ̇ − I θ̈ …, seen through the load cell's filter
        beta_dtheta: -(k * tau + c_w),
        beta_ddtheta: -inertia + 0.5 * k * tau * tau + (k * tau + c_w) * r.truth.tau_aa,
    };
    let model: Vec<f64> = (0..ft.len())
        .map(|i| b[0] + b[1] * sn[i] + b[2] * cs[i] + b[3] * sg[i] + b[4] * vel[i] + b[5] * acc[i])
        .collect();
    // per step
    let mut n = Test6 {
        prediction_horizon_ms: ms(horizon),
        ..Test6::default()
    };
    let offset = w.start;
    for (p, a, bnd) in sweep_windows(&ee, d) {
        let wi = window(&r.daq.t, a.max(10.0), bnd);
        if wi.len() < 50 {
            continue;
        }
        n.period_s.push(p);
        n.mae_n.push(analysis::mae(&r.daq, wi.clone())?);
        let left: Vec<f64> = wi.clone().map(|i| r.daq.f[i] - model[i - offset]).collect();
        let c: Vec<f64> = wi.clone().map(|i| r.daq.f_c[i]).collect();
        n.mae_after_model_n
            .push(control::mae_f_star(&left, &c, 1.0 / dt)?);
        let dl = delays(&r.daq, wi, k, Some(table4.beta_sgn))?;
        n.tau_ws_ms.push(ms(dl.tau_ws_eq18));
        n.tau_ws_eq19_ms.push(ms(dl.tau_ws_eq19));
    }
    let (_, _, mae_all) = sweep_mae(&r, &ee, d)?;
    // Figures 18 and 19: predictions at T_2 = 1 s (the last step) against what came
    let last = sweep_windows(&ee, d)
        .last()
        .copied()
        .unwrap_or((1.0, d - 5.0, d));
    let (t_a, t_b) = (last.1.max(last.2 - 3.0), last.2);
    let age = r.truth.sample_age;
    let interp = |x: &[f64], t: f64| -> f64 {
        let i = r
            .daq
            .t
            .partition_point(|&v| v < t)
            .clamp(1, r.daq.t.len() - 1);
        let (t0, t1) = (r.daq.t[i - 1], r.daq.t[i]);
        let u = ((t - t0) / (t1 - t0)).clamp(0.0, 1.0);
        x[i - 1] + u * (x[i] - x[i - 1])
    };
    let vel_full = smooth_derivative(&r.daq.theta_w, dt, 10.0);
    let acc_full = smooth_derivative(&vel_full, dt, 10.0);
    let (mut tp, mut pred, mut actual, mut now_) = (vec![], vec![], vec![], vec![]);
    let (mut pv, mut av, mut pa, mut aa) = (vec![], vec![], vec![], vec![]);
    for (i, &tc) in r.cycles.t.iter().enumerate() {
        if tc < t_a || tc > t_b - horizon {
            continue;
        }
        let e = r.cycles.estimate[i];
        let target = tc - age + horizon;
        tp.push(target);
        pred.push(e.theta_w_pred);
        actual.push(interp(&r.daq.theta_w, target));
        now_.push(interp(&r.daq.theta_w, tc - age));
        pv.push(e.theta_w_dot_pred);
        av.push(interp(&vel_full, target));
        pa.push(e.theta_w_ddot_pred);
        aa.push(interp(&acc_full, target));
    }
    let diff = |a: &[f64], b: &[f64]| -> f64 {
        dsp::rms(&a.iter().zip(b).map(|(x, y)| x - y).collect::<Vec<_>>())
    };
    n.prediction_rms_rad = diff(&pred, &actual);
    n.motion_over_horizon_rms_rad = diff(&actual, &now_);
    n.velocity_rms_error = diff(&pv, &av);
    n.acceleration_rms_error = diff(&pa, &aa);

    // Figure 17
    let thirds = sweep_windows(&ee, d);
    let picks: Vec<(f64, f64, f64)> = [0usize, thirds.len() / 2, thirds.len().saturating_sub(1)]
        .iter()
        .filter_map(|&i| thirds.get(i).copied())
        .collect();
    let mut fig17 = Figure::new(
        "Figure 17 — Test 6: sweeping end effector trajectory, f_c = 8 N, controller (7)",
    );
    for &(p, a, _) in &picks {
        let wi = window(&r.daq.t, a.max(10.0), a.max(10.0) + 2.0 * p);
        let idx: Vec<usize> = wi
            .clone()
            .map(|i| i - offset)
            .filter(|&i| i < ft.len())
            .collect();
        let t: Vec<f64> = idx.iter().map(|&i| r.daq.t[i + offset]).collect();
        let comp = |f: &dyn Fn(usize) -> f64| idx.iter().map(|&i| f(i)).collect::<Vec<f64>>();
        fig17 = fig17.panel(
            Panel::new(
                &format!("(a) force error components, T_2 = {p:.2} s"),
                "t [s]",
                "N",
            )
            .line("f̃ (5 Hz)", &t, &comp(&|i| ft[i]))
            .line(
                "angle β_sin sin + β_cos cos",
                &t,
                &comp(&|i| b[1] * sn[i] + b[2] * cs[i]),
            )
            .line("friction β_sgn sgn θ̇w", &t, &comp(&|i| b[3] * sg[i]))
            .line("delay/damping β_θ̇ θ̇w", &t, &comp(&|i| b[4] * vel[i]))
            .line("inertia β_θ̈ θ̈w", &t, &comp(&|i| b[5] * acc[i])),
        );
    }
    fig17 = fig17
        .panel(
            Panel::new("(b) MAE_f* per period", "T_2 [s]", "N")
                .points("f − f_c", &n.period_s, &n.mae_n)
                .points("after the Table 4 model", &n.period_s, &n.mae_after_model_n),
        )
        .panel(
            Panel::new("(c) estimated delays over the trajectory", "T_2 [s]", "ms")
                .points("τ̂_ws (18)", &n.period_s, &n.tau_ws_ms)
                .points("τ̃_ws (19)", &n.period_s, &n.tau_ws_eq19_ms),
        );
    let fig18 = Figure::new("Figure 18 — Test 6: prediction of θw 15 ms ahead, T_2 = 1 s")
        .panel(
            Panel::new("θw", "t [s]", "rad")
                .line("θw(t + τ) measured", &tp, &actual)
                .line("θ̂w(t + τ) predicted", &tp, &pred)
                .line("θw(t) (no prediction)", &tp, &now_),
        )
        .panel(
            Panel::new("prediction error", "t [s]", "rad").line(
                "θ̂w − θw",
                &tp,
                &pred
                    .iter()
                    .zip(&actual)
                    .map(|(a, b)| a - b)
                    .collect::<Vec<_>>(),
            ),
        );
    let fig19 = Figure::new(
        "Figure 19 — Test 6: predicted derivatives against smoothed benchmarks, T_2 = 1 s",
    )
    .panel(
        Panel::new("θ̇w", "t [s]", "rad/s")
            .line("benchmark (10 Hz zero-phase)", &tp, &av)
            .line("predicted", &tp, &pv),
    )
    .panel(
        Panel::new("θ̈w", "t [s]", "rad/s²")
            .line("benchmark (10 Hz zero-phase)", &tp, &aa)
            .line("predicted", &tp, &pa),
    );
    let figs = vec![
        FigureEntry {
            number: 17,
            title: "(From Test 6) Force tracking with sweeping end effector trajectory and f_c = 8 N".into(),
            paper: "The force error shows similar component trends for varying T_2; the Table 4 model explains most of MAE_f* at every period; τ_ws stays mostly independent of the period, so a pure time delay models motor dynamics, communication and sampling well.".into(),
            ours: format!(
                "MAE_f* from {:.4} N (T_2 = {:.1} s) to {:.4} N (T_2 = {:.1} s); after the model {:.4} to {:.4} N. τ̂_ws (18) spans {:.2}-{:.2} ms over the sweep.",
                n.mae_n.first().copied().unwrap_or(f64::NAN), n.period_s.first().copied().unwrap_or(f64::NAN),
                n.mae_n.last().copied().unwrap_or(f64::NAN), n.period_s.last().copied().unwrap_or(f64::NAN),
                n.mae_after_model_n.first().copied().unwrap_or(f64::NAN), n.mae_after_model_n.last().copied().unwrap_or(f64::NAN),
                n.tau_ws_ms.iter().cloned().fold(f64::INFINITY, f64::min), n.tau_ws_ms.iter().cloned().fold(f64::NEG_INFINITY, f64::max)
            ),
            figure: fig17,
        },
        FigureEntry {
            number: 18,
            title: "(From Test 6) Prediction performance for θw with T_2 = 1 s".into(),
            paper: "The predictor (N = 23, p = 3) estimates θw 15 ms ahead well (monitored only, not used in the control input).".into(),
            ours: format!(
                "RMS prediction error {:.2e} rad, against {:.2e} rad of motion over the horizon ({:.1} % left).",
                n.prediction_rms_rad, n.motion_over_horizon_rms_rad, 100.0 * n.prediction_rms_rad / n.motion_over_horizon_rms_rad
            ),
            figure: fig18,
        },
        FigureEntry {
            number: 19,
            title: "(From Test 6) Prediction performance for θ̇w and θ̈w".into(),
            paper: "Speeds are predicted quite well; accelerations are noisier, and filtering them would add unacceptable delay: why (21) does not compensate inertia.".into(),
            ours: format!(
                "RMS error of the predicted speed {:.3} rad/s, of the predicted acceleration {:.2} rad/s².",
                n.velocity_rms_error, n.acceleration_rms_error
            ),
            figure: fig19,
        },
    ];
    Ok(Test6Out {
        n,
        table4,
        truth,
        mae_all,
        figs,
    })
}

// ---------------------------------------------------------------- Tests 7 and 8

fn adaptive(k_tau: f64) -> DelayMode {
    DelayMode::Adaptive(AdaptiveDelayConfig {
        k_tau,
        dt: TD,
        ..AdaptiveDelayConfig::default()
    })
}

fn test7(
    o: &PaperOptions,
    beta_m: [f64; 4],
    progress: Progress,
) -> Result<(Test7, Vec<FigureEntry>), SimError> {
    let d = if o.quick { 100.0 } else { 300.0 };
    let start = 50.0;
    let mut s = fast_scenario(ControllerKind::Eq17, d, o.seed + 70);
    s.estimator.delay = adaptive(2e-3);
    s.estimator.adaptive_friction_correction = true;
    s.estimator.offline.beta_m = beta_m;
    s.events = vec![
        (0.0, Event::AdaptiveDelay(false)),
        (start, Event::AdaptiveDelay(true)),
    ];
    let r = sim("test 7", &s, progress)?;
    let c = &r.cycles;
    let tau: Vec<f64> = c.estimate.iter().map(|e| ms(e.tau_pred)).collect();
    let tail = window(&c.t, d - 10.0, d);
    let k = s.actuator.actuator.k_theta_r;
    let n = Test7 {
        tau_pred_final_ms: mean(&tau[tail]),
        tau_ws_true_ms: ms(r.truth.tau_ws + r.truth.tau_damping),
        tau_ws_signal_ms: ms(r.truth.tau_ws),
        mae_first_n: analysis::mae(&r.daq, window(&r.daq.t, 8.0, start))?,
        mae_last_n: analysis::mae(&r.daq, window(&r.daq.t, d - 40.0, d))?,
        tau_ws_eq19_final_ms: ms(delays(
            &r.daq,
            window(&r.daq.t, d - 40.0, d),
            k,
            Some(beta_m[3]),
        )?
        .tau_ws_eq19),
    };
    // per period (4 s)
    let (mut tm, mut mae_p, mut t19) = (vec![], vec![], vec![]);
    let mut a = 4.0;
    while a + 4.0 <= d {
        let wi = window(&r.daq.t, a, a + 4.0);
        tm.push(a + 2.0);
        mae_p.push(analysis::mae(&r.daq, wi.clone())?);
        t19.push(ms(delays(&r.daq, wi, k, Some(beta_m[3]))?.tau_ws_eq19));
        a += 4.0;
    }
    let ft = smooth(&force_error(&r.daq), r.daq.dt, 1.0);
    let fig = Figure::new(
        "Figure 20 — Test 7: adaptive τ_pred with controller (17), k_τ = 2e-3, started at 50 s",
    )
    .panel(
        line(Panel::new("delays", "t [s]", "ms"), "τ_pred", &c.t, &tau)
            .points("τ̃_ws (19) per period", &tm, &t19)
            .hline(n.tau_ws_true_ms, "true τ_ws + c_w/k"),
    )
    .panel(line(
        Panel::new("force error f̃ (1 Hz)", "t [s]", "N"),
        "f̃",
        &r.daq.t,
        &ft,
    ))
    .panel(Panel::new("MAE_f* per period", "t [s]", "N").points("MAE_f*", &tm, &mae_p));
    let fe = FigureEntry {
        number: 20,
        title: "(From Test 7) Force tracking performance and time delay estimation with adaptive τ_pred".into(),
        paper: "τ_pred rises until it settles near 15.5 ms while the τ_ws estimates fall towards zero; the position-feedforward errors shrink markedly.".into(),
        ours: format!(
            "τ_pred settles at {:.2} ms; the delay it should find is {:.2} ms (signal delay {:.2} ms + damping c_w,r/k). MAE_f* {:.4} N before adaptation, {:.4} N at the end; τ̃_ws (19) at the end {:.2} ms.",
            n.tau_pred_final_ms, n.tau_ws_true_ms, n.tau_ws_signal_ms, n.mae_first_n, n.mae_last_n, n.tau_ws_eq19_final_ms
        ),
        figure: fig,
    };
    Ok((n, vec![fe]))
}

fn test8(
    o: &PaperOptions,
    beta_m: [f64; 4],
    progress: Progress,
) -> Result<(Test8, Vec<FigureEntry>), SimError> {
    let seg = if o.quick { 20.0 } else { 80.0 };
    let steps = 5u32;
    let mut s = fast_scenario(ControllerKind::Eq17, seg * steps as f64, o.seed + 80);
    s.estimator.delay = adaptive(2e-2);
    s.estimator.adaptive_friction_correction = true;
    s.estimator.offline.beta_m = beta_m;
    s.events = (0..steps)
        .map(|i| (i as f64 * seg, Event::ExtraDelayCycles(i)))
        .collect();
    let r = sim("test 8", &s, progress)?;
    let c = &r.cycles;
    let tau: Vec<f64> = c.estimate.iter().map(|e| ms(e.tau_pred)).collect();
    let base = ms(r.truth.tau_ws + r.truth.tau_damping);
    let mut n = Test8::default();
    for i in 0..steps {
        let t1 = (i + 1) as f64 * seg;
        n.tau_pred_ms.push(mean(&tau[window(&c.t, t1 - 10.0, t1)]));
        n.tau_true_ms.push(base + ms(i as f64 * TD));
    }
    let truth_t: Vec<f64> = c.t.clone();
    let truth_y: Vec<f64> = c
        .extra_delay
        .iter()
        .map(|&x| base + ms(x as f64 * TD))
        .collect();
    let ft = smooth(&force_error(&r.daq), r.daq.dt, 1.0);
    let fig = Figure::new(
        "Figure 21 — Test 8: adaptive τ_pred, k_τ = 2e-2, artificial delay +5 ms every 80 s",
    )
    .panel(line(
        line(Panel::new("delays", "t [s]", "ms"), "τ_pred", &c.t, &tau),
        "true τ_ws + c_w/k",
        &truth_t,
        &truth_y,
    ))
    .panel(line(
        Panel::new("force error f̃ (1 Hz)", "t [s]", "N"),
        "f̃",
        &r.daq.t,
        &ft,
    ));
    let fe = FigureEntry {
        number: 21,
        title: "(From Test 8) Force tracking performance and time delay estimation with adaptive τ_pred, τ_add +5 ms every 80 s".into(),
        paper: "With k_τ = 2e-2 the adaptive τ_pred follows each added 5 ms accurately.".into(),
        ours: format!(
            "τ_pred at the end of each segment {} ms against {} ms.",
            fmt_list(&n.tau_pred_ms), fmt_list(&n.tau_true_ms)
        ),
        figure: fig,
    };
    Ok((n, vec![fe]))
}

// ---------------------------------------------------------------- Tests 9-12

/// The estimator of the compensated controllers: τ_pred from Test 7, β_m from Test 3.
fn tuned(s: &mut Scenario, tau_pred: f64, beta_m: [f64; 4]) {
    s.estimator.delay = DelayMode::Fixed { tau_pred };
    s.estimator.offline.beta_m = beta_m;
}

fn test9(
    o: &PaperOptions,
    tau_pred: f64,
    beta_m: [f64; 4],
    progress: Progress,
) -> Result<(Test9, Vec<FigureEntry>), SimError> {
    let seg = if o.quick { 20.0 } else { 60.0 };
    let mut s = fast_scenario(ControllerKind::Eq7, 3.0 * seg, o.seed + 90);
    tuned(&mut s, tau_pred, beta_m);
    s.events = vec![
        (seg, Event::SetController(ControllerKind::Eq17)),
        (2.0 * seg, Event::SetController(ControllerKind::Eq21)),
    ];
    let r = sim("test 9", &s, progress)?;
    let mut n = Test9::default();
    for i in 0..3 {
        let a = i as f64 * seg + 8.0;
        n.mae_n[i] = analysis::mae(&r.daq, window(&r.daq.t, a, (i + 1) as f64 * seg))?;
    }
    let f10 = smooth(&r.daq.f, r.daq.dt, 10.0);
    let e: Vec<f64> = f10.iter().zip(&r.daq.f_c).map(|(a, b)| a - b).collect();
    let fig =
        Figure::new("Figure 22 — Test 9: fast trajectory, f_c = 8 N, controller (7) → (17) → (21)")
            .panel(
                line(
                    Panel::new("force error f − f_c (10 Hz); shaded: (17)", "t [s]", "N"),
                    "f̃",
                    &r.daq.t,
                    &e,
                )
                .span(seg, 2.0 * seg),
            );
    let fe = FigureEntry {
        number: 22,
        title: "(From Test 9) Force tracking with fast end effector trajectory and f_c = 8 N, progressively changing controller".into(),
        paper: "Each step from (7) to (17) to (21) reduces the force error markedly.".into(),
        ours: format!(
            "MAE_f* {:.4} N under (7), {:.4} N under (17), {:.4} N under (21).",
            n.mae_n[0], n.mae_n[1], n.mae_n[2]
        ),
        figure: fig,
    };
    Ok((n, vec![fe]))
}

fn sweep_controller(
    o: &PaperOptions,
    kind: ControllerKind,
    tau_pred: f64,
    beta_m: [f64; 4],
    seed: u64,
    progress: Progress,
) -> Result<SweepMae, SimError> {
    let (mut s, ee) = sweep_scenario(o, kind, seed);
    tuned(&mut s, tau_pred, beta_m);
    let name = match kind {
        ControllerKind::Eq7 => "test 6",
        ControllerKind::Eq17 => "test 10",
        ControllerKind::Eq21 => "test 11",
    };
    let r = sim(name, &s, progress)?;
    sweep_mae(&r, &ee, s.duration)
}

fn test12(
    o: &PaperOptions,
    tau_pred: f64,
    beta_m: [f64; 4],
    progress: Progress,
) -> Result<(Test12, Vec<FigureEntry>), SimError> {
    let (ee, d) = sweep(o);
    let mut s = scenario(
        Configuration::Driven,
        ee.clone(),
        ForceTrajectory::sweeping(true),
        ControllerKind::Eq21,
        d,
        o.seed + 120,
    );
    s.log_every = if o.quick { 1 } else { 2 };
    tuned(&mut s, tau_pred, beta_m);
    s.estimator.spring = windowed_spring(TD);
    s.estimator.model = Some(WindowedModelConfig {
        dt: TD,
        regression: ModelRegression::Separate,
        ..WindowedModelConfig::default()
    });
    let r = sim("test 12", &s, progress)?;
    let dt = r.daq.dt;
    let tau_fs = s.actuator.servo_delay() + 0.5 * TD + r.truth.tau_aa;
    let f10 = smooth(&r.daq.f, dt, 10.0);
    let e: Vec<f64> = f10.iter().zip(&r.daq.f_c).map(|(a, b)| a - b).collect();
    let w = window(&r.daq.t, 10.0, d);
    let mut abs: Vec<f64> = e[w.clone()].iter().map(|x| x.abs()).collect();
    abs.sort_by(|a, b| a.total_cmp(b));
    let fsch = &s.force.schedule;
    let slow_force = w
        .clone()
        // slow for at least the last second (the 10 Hz filter's memory)
        .filter(|&i| {
            let t = r.daq.t[i];
            fsch.period_at(t).0 >= 2.0 && fsch.period_at(t - 1.0).0 >= 2.0
        })
        .map(|i| e[i].abs())
        .fold(0.0, f64::max);
    let n = Test12 {
        max_abs_error_n: abs.last().copied().unwrap_or(f64::NAN),
        max_abs_error_slow_force_n: slow_force,
        mae_n: analysis::mae(&r.daq, w)?,
        p99_abs_error_n: abs
            .get((abs.len() as f64 * 0.99) as usize)
            .copied()
            .unwrap_or(f64::NAN),
    };
    let mut fig = Figure::new(
        "Figure 24 — Test 12: variable target force on a moving end effector, controller (21)",
    )
    .panel(line(
        line(
            Panel::new("(a) force, f filtered at 10 Hz", "t [s]", "N"),
            "f",
            &r.daq.t,
            &f10,
        ),
        "f_c",
        &r.daq.t,
        &r.daq.f_c,
    ))
    .panel(
        line(Panel::new("f − f_c", "t [s]", "N"), "error", &r.daq.t, &e)
            .hline(0.2, "0.2 N")
            .hline(-0.2, "−0.2 N"),
    );
    let wins = sweep_windows(&ee, d);
    for i in [0usize, wins.len() / 2, wins.len().saturating_sub(1)] {
        if let Some(&(p, a, _)) = wins.get(i) {
            let wi = window(&r.daq.t, a.max(10.0), a.max(10.0) + 3.0 * p);
            let t = &r.daq.t[wi.clone()];
            fig = fig.panel(
                Panel::new(&format!("(b) T_2 = {p:.2} s"), "t [s]", "N")
                    .line("f (10 Hz)", t, &f10[wi.clone()])
                    .line("f_c", t, &r.daq.f_c[wi.clone()])
                    .line(
                        "f − f_c + 6",
                        t,
                        &e[wi].iter().map(|x| x + 6.0).collect::<Vec<_>>(),
                    ),
            );
        }
    }
    let fe = FigureEntry {
        number: 24,
        title: "(From Test 12) Tracking a variable target force with a moving end effector".into(),
        paper: "The errors stay below about 0.2 N throughout the test (f filtered at 10 Hz).".into(),
        ours: format!(
            "max |f' − f_c| = {:.3} N after the first 10 s, 99th percentile {:.3} N, MAE_f* {:.4} N. The peaks come once per force sweep, at its fastest periods (T_c → 0.7 s, 1.4 Hz): there the force feedforward lag alone, A·ω·τ_fs with τ_fs = τ_cs + T_d/2 + τ_aa ≈ {:.1} ms, is {:.3} N. Where T_c has been ≥ 2 s for a second, the largest error is {:.3} N.",
            n.max_abs_error_n, n.p99_abs_error_n, n.mae_n,
            ms(tau_fs), 2.0 * 2.0 * PI / 0.7 * tau_fs, n.max_abs_error_slow_force_n
        ),
        figure: fig,
    };
    Ok((n, vec![fe]))
}

// ---------------------------------------------------------------- all of them

enum Out {
    T1(Test1, Vec<FigureEntry>),
    T2(Test2, Vec<FigureEntry>),
    T3(Test3, Vec<FigureEntry>),
    T5(Test5, Vec<FigureEntry>),
    T4(Test4, Table3, Vec<FigureEntry>),
    T6(Box<Test6Out>),
    T6Stationary(Table4),
    T7(Test7, Vec<FigureEntry>),
    T8(Test8, Vec<FigureEntry>),
    T9(Test9, Vec<FigureEntry>),
    Sweep(ControllerKind, SweepMae),
    T12(Test12, Vec<FigureEntry>),
}

type Job<'a> = Box<dyn FnOnce() -> Result<Out, SimError> + Send + 'a>;

/// Runs Tests 1-12, in three waves (what later tests need from earlier ones:
/// β_m from Test 3, τ_pred from Test 7), each on `threads` workers.
pub fn run_all(o: &PaperOptions, progress: Progress) -> Result<PaperResults, SimError> {
    let mut numbers = PaperNumbers {
        quick: o.quick,
        seed: o.seed,
        ..PaperNumbers::default()
    };
    let mut figures: Vec<FigureEntry> = vec![];
    let mut sweeps: Vec<(ControllerKind, SweepMae)> = vec![];
    let mut absorb =
        |out: Out, numbers: &mut PaperNumbers, figures: &mut Vec<FigureEntry>| match out {
            Out::T1(n, f) => {
                numbers.test1 = n;
                figures.extend(f)
            }
            Out::T2(n, f) => {
                numbers.test2 = n;
                figures.extend(f)
            }
            Out::T3(n, f) => {
                numbers.test3 = n;
                figures.extend(f)
            }
            Out::T4(n, t3, f) => {
                numbers.test4 = n;
                numbers.table3 = t3;
                figures.extend(f)
            }
            Out::T5(n, f) => {
                numbers.test5 = n;
                figures.extend(f)
            }
            Out::T6(out) => {
                numbers.test6 = out.n.clone();
                numbers.table4 = out.table4.clone();
                numbers.table4_truth = out.truth.clone();
                sweeps.push((
                    ControllerKind::Eq7,
                    (out.n.period_s.clone(), out.n.mae_n.clone(), out.mae_all),
                ));
                figures.extend(out.figs)
            }
            Out::T6Stationary(t) => numbers.table4_no_creep = t,
            Out::T7(n, f) => {
                numbers.test7 = n;
                figures.extend(f)
            }
            Out::T8(n, f) => {
                numbers.test8 = n;
                figures.extend(f)
            }
            Out::T9(n, f) => {
                numbers.test9 = n;
                figures.extend(f)
            }
            Out::Sweep(k, v) => sweeps.push((k, v)),
            Out::T12(n, f) => {
                numbers.test12 = n;
                figures.extend(f)
            }
        };
    let wave = |jobs: Vec<Job>| -> Result<Vec<Out>, SimError> {
        parallel(o.threads, jobs).into_iter().collect()
    };

    let first: Vec<Job> = vec![
        Box::new(|| test6(o, progress).map(|x| Out::T6(Box::new(x)))),
        Box::new(|| test3(o, progress).map(|(n, f)| Out::T3(n, f))),
        Box::new(|| test1(o, progress).map(|(n, f)| Out::T1(n, f))),
        Box::new(|| test2(o, progress).map(|(n, f)| Out::T2(n, f))),
        Box::new(|| test5(o, progress).map(|(n, f)| Out::T5(n, f))),
    ];
    for out in wave(first)? {
        absorb(out, &mut numbers, &mut figures);
    }
    // Table 3 corrects (19) with Test 3's c_s,r, as the paper does. The compensation
    // uses the angle terms of Test 3 (a whole revolution of θw) and the friction of
    // Table 4, whose fit separates it from the velocity term that Test 3's slow
    // motion still carries.
    let t3 = numbers.test3.beta_m;
    let beta_m = [t3[0], t3[1], t3[2], numbers.table4.beta_sgn];
    let second: Vec<Job> = vec![
        Box::new(move || test7(o, beta_m, progress).map(|(n, f)| Out::T7(n, f))),
        Box::new(move || test8(o, beta_m, progress).map(|(n, f)| Out::T8(n, f))),
        Box::new(move || test4(o, t3[3], progress).map(|(n, t, f)| Out::T4(n, t, f))),
    ];
    for out in wave(second)? {
        absorb(out, &mut numbers, &mut figures);
    }
    let tau_pred = numbers.test7.tau_pred_final_ms * 1e-3;
    let third: Vec<Job> = vec![
        Box::new(move || test12(o, tau_pred, beta_m, progress).map(|(n, f)| Out::T12(n, f))),
        Box::new(move || {
            sweep_controller(
                o,
                ControllerKind::Eq17,
                tau_pred,
                beta_m,
                o.seed + 100,
                progress,
            )
            .map(|v| Out::Sweep(ControllerKind::Eq17, v))
        }),
        Box::new(move || {
            sweep_controller(
                o,
                ControllerKind::Eq21,
                tau_pred,
                beta_m,
                o.seed + 110,
                progress,
            )
            .map(|v| Out::Sweep(ControllerKind::Eq21, v))
        }),
        Box::new(move || test9(o, tau_pred, beta_m, progress).map(|(n, f)| Out::T9(n, f))),
        Box::new(move || test6_stationary(o, progress).map(Out::T6Stationary)),
    ];
    for out in wave(third)? {
        absorb(out, &mut numbers, &mut figures);
    }
    let m = &mut numbers.mae_by_controller;
    let mut fig23 = Panel::new("MAE_f* per period of the sweep", "T_2 [s]", "N");
    for (k, (periods, per, all)) in &sweeps {
        let label = match k {
            ControllerKind::Eq7 => {
                m.eq7 = *all;
                m.period_s = periods.clone();
                m.eq7_by_period = per.clone();
                "(7)"
            }
            ControllerKind::Eq17 => {
                m.eq17 = *all;
                m.eq17_by_period = per.clone();
                "(17)"
            }
            ControllerKind::Eq21 => {
                m.eq21 = *all;
                m.eq21_by_period = per.clone();
                "(21)"
            }
        };
        fig23 = fig23.points(label, periods, per);
    }
    figures.push(FigureEntry {
        number: 23,
        title: "(From Test 6, 10 and 11) MAE_f* for sweeping trajectory with different controllers".into(),
        paper: "The force error falls significantly as the feedforward model grows from (7) to (17) to (21).".into(),
        ours: format!(
            "MAE_f* over the sweep: {:.4} N with (7), {:.4} N with (17), {:.4} N with (21) ({:.0} % of (7)).",
            m.eq7, m.eq17, m.eq21, 100.0 * m.eq21 / m.eq7
        ),
        figure: Figure::new("Figure 23 — Tests 6, 10, 11: MAE_f* for the sweeping trajectory by controller").panel(fig23),
    });
    figures.sort_by_key(|f| f.number);
    let checks = checks(&numbers);
    Ok(PaperResults {
        numbers,
        figures,
        checks,
    })
}

/// A check; `note` says why it fails and is dropped when it holds.
fn check(claim: &str, measured: String, pass: bool, note: &str) -> Check {
    Check {
        claim: claim.into(),
        measured,
        pass,
        note: if pass { String::new() } else { note.into() },
    }
}

/// What the reproduction must show (the issue's list), measured.
fn checks(n: &PaperNumbers) -> Vec<Check> {
    let mut c = vec![];
    let t4 = &n.test4;
    for i in 0..t4.td_ms.len() {
        let (got, want) = (t4.tau_wc_ms[i], t4.tau_wc_expected_ms[i]);
        c.push(check(
            &format!("τ_wc ≈ 1.5·T_d at T_d = {} ms", t4.td_ms[i]),
            format!("τ̂_wc = {got:.2} ms, 1.5·T_d = {want:.2} ms"),
            (got - want).abs() <= 0.1 * want + 0.5,
            "the DAQ sample a cycle reads is up to one physics step old, which adds to 1.5·T_d",
        ));
    }
    let t5 = &n.test5;
    let r = rel_err(
        t5.delta_force_amplitude_n,
        t5.expected_delta_force_amplitude_n,
    );
    c.push(check(
        "Test 5: per +5 ms the force amplitude grows by Δτ·a·k within 15 %",
        format!(
            "{:.4} N against {:.4} N ({:.1} %)",
            t5.delta_force_amplitude_n,
            t5.expected_delta_force_amplitude_n,
            100.0 * r
        ),
        r <= 0.15,
        "see Figure 16",
    ));
    for (name, v) in [
        ("τ̂_ws", t5.delta_tau_ws_ms),
        ("τ̂_wc", t5.delta_tau_wc_ms),
        ("τ̂_cs", t5.delta_tau_cs_ms),
    ] {
        c.push(check(
            &format!("Test 5: per +5 ms {name} grows by 5 ± 1 ms"),
            format!("{v:.2} ms per step"),
            (v - 5.0).abs() <= 1.0,
            "τ_ws = τ_wc + τ_cs, so the three cannot all grow by 5 ms: the delay added inside the control cycle sits before the servo input, where θc is logged, so τ_wc and τ_ws take it and τ_cs does not (the paper's sentence cannot hold literally)",
        ));
    }
    let (t, g, st) = (&n.table4_truth, &n.table4, &n.table4_no_creep);
    for (name, truth, got, stationary) in [
        ("β_sin", t.beta_sin, g.beta_sin, st.beta_sin),
        ("β_cos", t.beta_cos, g.beta_cos, st.beta_cos),
        ("β_sgn", t.beta_sgn, g.beta_sgn, st.beta_sgn),
        ("β_θ̇w", t.beta_dtheta, g.beta_dtheta, st.beta_dtheta),
        ("β_θ̈w", t.beta_ddtheta, g.beta_ddtheta, st.beta_ddtheta),
    ] {
        let r = rel_err(got, truth);
        c.push(check(
            &format!("Table 4: identified {name} within 20 % of the simulator's"),
            format!("{got:.4} against {truth:.4} ({:.1} %)", 100.0 * r),
            r <= 0.2,
            &format!(
                "the simulated spring creeps during the 69-minute sweep (k by −0.8 %, θ0 by +4 mrad), a slowly drifting force bias the regression cannot model; over the 1.7 rad of θw the sweep covers, sin θw, cos θw and 1 are nearly collinear, so the drift leaks into the angle terms. The same fit on the same sweep without creep gives {name} = {stationary:.4} ({:.1} %)",
                100.0 * rel_err(stationary, truth)
            ),
        ));
    }
    let t7 = &n.test7;
    c.push(check(
        "Test 7: adaptive τ_pred within 1.5 ms of the true delay",
        format!(
            "{:.2} ms against {:.2} ms",
            t7.tau_pred_final_ms, t7.tau_ws_true_ms
        ),
        (t7.tau_pred_final_ms - t7.tau_ws_true_ms).abs() <= 1.5,
        "see Figure 20",
    ));
    let m = &n.mae_by_controller;
    c.push(check(
        "MAE_f* falls from (7) to (17) to (21), with (21) at most half of (7)",
        format!("{:.4} → {:.4} → {:.4} N", m.eq7, m.eq17, m.eq21),
        m.eq7 > m.eq17 && m.eq17 > m.eq21 && m.eq21 <= 0.5 * m.eq7,
        "see Figure 23",
    ));
    c.push(check(
        "Test 12: force error below the paper's 0.2 N",
        format!("max |f' − f_c| = {:.3} N", n.test12.max_abs_error_n),
        n.test12.max_abs_error_n < 0.2,
        "the peaks are at the fastest target-force periods (1.4 Hz), where the lag of the force feedforward (servo delay, half a cycle of hold, the load cell filter) alone is about 0.17 N; with T_c ≥ 2 s the error stays lower (Figure 24). The paper does not give its Test 12 force sweep range",
    ));
    let t1 = &n.test1;
    let r = rel_err(t1.k_est_after, t1.k_true_after);
    c.push(check(
        "Test 1: online k̂_θ,r follows the spring change (within 2 %)",
        format!("{:.3} against {:.3} N/rad", t1.k_est_after, t1.k_true_after),
        r <= 0.02,
        "see Figure 12",
    ));
    c
}
