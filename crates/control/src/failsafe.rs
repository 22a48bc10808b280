//! What a winch does when a process of its loop is missing: the servo driver's
//! watchdog (no shaft command: hold the spring deflection, so the tension stays where
//! it was, then ramp it to a safe tension; hand back to the controller without a
//! shaft jump), and the controller's fallbacks for a missing estimate or target force.
//! Pure: cycles are counted by the caller, nothing reads a clock.

use serde::{Deserialize, Serialize};

/// The fail-safe settings of a deployment (`[safety]`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SafetyConfig {
    /// The tension a winch settles at when its loop is broken [N].
    pub safe_tension: f64,
    /// How fast the tension goes there [N/s].
    pub ramp_rate: f64,
    /// Cycles without a shaft command before the driver's watchdog takes over.
    pub watchdog_cycles: u32,
    /// How long the driver blends from its own target back to the controller's [s].
    pub handover_s: f64,
    /// How old the last estimate may be before the controller uses the offline
    /// parameters instead [s]. A stale estimate's prediction is never used.
    pub estimate_max_age_s: f64,
    /// How long the controller holds the last target force when the outer loop is
    /// silent, before it ramps to `safe_tension` [s].
    pub force_hold_s: f64,
}

impl Default for SafetyConfig {
    fn default() -> Self {
        SafetyConfig {
            safe_tension: 4.0,
            ramp_rate: 4.0,
            watchdog_cycles: 3,
            handover_s: 0.2,
            estimate_max_age_s: 0.5,
            force_hold_s: 0.5,
        }
    }
}

impl SafetyConfig {
    /// Checks every value; the error names the key.
    pub fn validate(&self) -> Result<(), (&'static str, String)> {
        let pos = |k: &'static str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err((k, format!("{v} must be > 0")))
            }
        };
        pos("safety.safe_tension", self.safe_tension)?;
        pos("safety.ramp_rate", self.ramp_rate)?;
        pos("safety.handover_s", self.handover_s)?;
        pos("safety.estimate_max_age_s", self.estimate_max_age_s)?;
        pos("safety.force_hold_s", self.force_hold_s)?;
        if self.watchdog_cycles == 0 {
            return Err(("safety.watchdog_cycles", "must be >= 1".into()));
        }
        Ok(())
    }
}

/// What the driver sends to the drive this cycle, and why.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum DriveMode {
    /// The controller's command.
    Normal,
    /// The watchdog's: the controller is silent.
    Watchdog,
    /// Blending back to the controller's command.
    Handover,
}

/// The servo driver's watchdog of one winch.
///
/// Each cycle the driver calls [`Watchdog::target`] with the cycle's fresh
/// controller command (if any) and measurement (if any); it returns the target to
/// send. While the controller is silent for more than `watchdog_cycles`, the target
/// keeps the spring deflection `θs − θw` it had (constant tension) and moves it at
/// `ramp_rate / k_θ,r` towards the deflection of the safe tension; when commands
/// come back, the target blends from the watchdog's to the controller's over
/// `handover_s`, so the shaft never jumps.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Watchdog {
    cfg: SafetyConfig,
    td: f64,
    k_theta_r: f64,
    theta_0: f64,
    silent: u32,
    mode: DriveMode,
    /// The deflection held, once a measurement showed it.
    deflection: Option<f64>,
    last_target: Option<f64>,
    blend: f64,
    takeovers: u64,
}

impl Watchdog {
    /// A watchdog for cycle time `td` [s] and the offline spring `k_theta_r` [N/rad],
    /// `theta_0` [rad] (the safe tension's deflection comes from them).
    pub fn new(cfg: SafetyConfig, td: f64, k_theta_r: f64, theta_0: f64) -> Self {
        Watchdog {
            cfg,
            td,
            k_theta_r,
            theta_0,
            silent: 0,
            mode: DriveMode::Normal,
            deflection: None,
            last_target: None,
            blend: 1.0,
            takeovers: 0,
        }
    }

    /// The mode of the last cycle.
    pub fn mode(&self) -> DriveMode {
        self.mode
    }

    /// How often the watchdog took over so far.
    pub fn takeovers(&self) -> u64 {
        self.takeovers
    }

    /// Starts from the drive's present target (a driver that restarts).
    pub fn seed(&mut self, target: f64) {
        if self.last_target.is_none() && target.is_finite() {
            self.last_target = Some(target);
        }
    }

    /// The target of this cycle. `command`: the controller's θc for this cycle, if
    /// it came (NaN counts as a hold: the last target); `measured`: (θw, θs) of a
    /// fresh sample, if there is one. `None` until there is anything to hold.
    pub fn target(&mut self, command: Option<f64>, measured: Option<(f64, f64)>) -> Option<f64> {
        let cfg = self.cfg;
        match command {
            Some(c) => {
                self.silent = 0;
                let c = if c.is_finite() { c } else { self.last_target? };
                if self.mode == DriveMode::Watchdog {
                    self.mode = DriveMode::Handover;
                    self.blend = 0.0;
                }
                let out = match (self.mode, self.last_target) {
                    (DriveMode::Handover, Some(hold)) => {
                        self.blend = (self.blend + self.td / cfg.handover_s).min(1.0);
                        // the watchdog's target moves with the drum as before
                        let own = match (measured, self.deflection) {
                            (Some((w, _)), Some(d)) => w + d,
                            _ => hold,
                        };
                        if self.blend >= 1.0 {
                            self.mode = DriveMode::Normal;
                        }
                        own + self.blend * (c - own)
                    }
                    _ => {
                        self.mode = DriveMode::Normal;
                        c
                    }
                };
                self.last_target = Some(out);
                Some(out)
            }
            None => {
                self.silent = self.silent.saturating_add(1);
                let hold = self.last_target?;
                if self.silent <= cfg.watchdog_cycles && self.mode != DriveMode::Watchdog {
                    // a late command, not yet a dead controller: the drive keeps its target
                    return Some(hold);
                }
                if self.mode != DriveMode::Watchdog {
                    self.mode = DriveMode::Watchdog;
                    self.takeovers += 1;
                    self.deflection = None;
                }
                let Some((w, _)) = measured else {
                    // no measurement either: hold the target
                    return Some(hold);
                };
                // the deflection the drive has when first measured: hold it
                let d = self.deflection.unwrap_or(hold - w);
                let safe = cfg.safe_tension / self.k_theta_r + self.theta_0;
                let step = cfg.ramp_rate / self.k_theta_r * self.td;
                let d = d + (safe - d).clamp(-step, step);
                self.deflection = Some(d);
                let out = w + d;
                self.last_target = Some(out);
                Some(out)
            }
        }
    }
}

/// The target force the controller uses when the outer loop is silent: the last
/// one for `force_hold_s`, then a ramp to the safe tension.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ForceFallback {
    cfg: SafetyConfig,
    td: f64,
    last: Option<f64>,
    silent: u32,
    value: f64,
}

impl ForceFallback {
    /// A fallback for cycle time `td` [s].
    pub fn new(cfg: SafetyConfig, td: f64) -> Self {
        ForceFallback {
            cfg,
            td,
            last: None,
            silent: 0,
            value: cfg.safe_tension,
        }
    }

    /// The target force of this cycle, given the outer loop's (if it came).
    /// Returns `None` before any target force was ever seen.
    pub fn f_c(&mut self, fresh: Option<f64>) -> Option<f64> {
        match fresh {
            Some(f) if f.is_finite() => {
                self.silent = 0;
                self.last = Some(f);
                self.value = f;
                Some(f)
            }
            _ => {
                self.last?;
                self.silent = self.silent.saturating_add(1);
                if self.silent as f64 * self.td > self.cfg.force_hold_s {
                    let step = self.cfg.ramp_rate * self.td;
                    self.value += (self.cfg.safe_tension - self.value).clamp(-step, step);
                }
                Some(self.value)
            }
        }
    }

    /// Cycles since the last fresh target force.
    pub fn silent_cycles(&self) -> u32 {
        self.silent
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const TD: f64 = 0.005;

    fn dog() -> Watchdog {
        Watchdog::new(SafetyConfig::default(), TD, 8.0, 0.3)
    }

    #[test]
    fn a_late_command_holds_then_the_watchdog_holds_the_deflection() {
        let mut w = dog();
        assert_eq!(
            w.target(None, Some((0.0, 1.0))),
            None,
            "nothing to hold yet"
        );
        assert_eq!(w.target(Some(1.5), Some((0.2, 1.5))), Some(1.5));
        // up to watchdog_cycles silent cycles: the target stays
        for _ in 0..3 {
            assert_eq!(w.target(None, Some((0.25, 1.5))), Some(1.5));
        }
        assert_eq!(w.mode(), DriveMode::Normal);
        // then the deflection of that moment, 1.5 − 0.35 = 1.15, moves with the drum
        // and one ramp step towards the safe one
        let t = w.target(None, Some((0.35, 1.5))).unwrap();
        assert_eq!(w.mode(), DriveMode::Watchdog);
        let step = 4.0 / 8.0 * TD;
        assert!((t - (0.35 + 1.15 - step)).abs() < 1e-12, "{t}");
        let t = w.target(None, Some((0.45, 1.5))).unwrap();
        assert!((t - (0.45 + 1.15 - 2.0 * step)).abs() < 1e-12, "{t}");
        // at the safe tension it stays: 4 N / 8 N/rad + 0.3 rad
        for _ in 0..2000 {
            w.target(None, Some((0.1, 0.0)));
        }
        let t = w.target(None, Some((0.1, 0.0))).unwrap();
        assert!((t - (0.1 + 0.8)).abs() < 1e-12, "{t}");
        assert_eq!(w.takeovers(), 1);
    }

    #[test]
    fn the_handover_blends_without_a_jump() {
        let mut w = dog();
        w.target(Some(2.0), Some((0.0, 2.0)));
        for _ in 0..200 {
            w.target(None, Some((0.0, 2.0)));
        }
        let held = w.target(None, Some((0.0, 2.0))).unwrap();
        // the controller comes back asking for 0.5 rad more
        let mut prev = held;
        let mut worst: f64 = 0.0;
        for _ in 0..100 {
            let t = w.target(Some(held + 0.5), Some((0.0, 2.0))).unwrap();
            worst = worst.max((t - prev).abs());
            prev = t;
        }
        assert_eq!(w.mode(), DriveMode::Normal);
        assert!((prev - (held + 0.5)).abs() < 1e-12);
        // 0.5 rad over 0.2 s at 5 ms: 0.0125 rad a cycle
        assert!(worst <= 0.5 * TD / 0.2 + 1e-12, "step {worst}");
    }

    #[test]
    fn without_a_measurement_the_watchdog_holds_the_target() {
        let mut w = dog();
        w.target(Some(1.0), None);
        for _ in 0..50 {
            assert_eq!(w.target(None, None), Some(1.0));
        }
        // the first measurement shows the deflection to hold: 1.0 − 0.2, no jump
        let t = w.target(None, Some((0.2, 1.0))).unwrap();
        assert!((t - 1.0).abs() <= 4.0 / 8.0 * TD + 1e-12, "{t}");
        // a NaN command is a hold too
        let mut w = dog();
        w.target(Some(1.0), None);
        assert_eq!(w.target(Some(f64::NAN), None), Some(1.0));
    }

    #[test]
    fn a_silent_outer_loop_is_held_then_ramped() {
        let cfg = SafetyConfig::default();
        let mut f = ForceFallback::new(cfg, TD);
        assert_eq!(f.f_c(None), None);
        assert_eq!(f.f_c(Some(10.0)), Some(10.0));
        let hold = (cfg.force_hold_s / TD) as usize;
        for _ in 0..hold {
            assert_eq!(f.f_c(None), Some(10.0));
        }
        let next = f.f_c(None).unwrap();
        assert!((next - (10.0 - cfg.ramp_rate * TD)).abs() < 1e-12, "{next}");
        for _ in 0..1000 {
            f.f_c(None);
        }
        assert_eq!(f.f_c(None), Some(cfg.safe_tension));
        assert_eq!(f.f_c(Some(9.0)), Some(9.0));
    }

    #[test]
    fn bad_settings_name_their_key() {
        let c = SafetyConfig {
            ramp_rate: -1.0,
            ..SafetyConfig::default()
        };
        assert_eq!(c.validate().unwrap_err().0, "safety.ramp_rate");
        let c = SafetyConfig {
            watchdog_cycles: 0,
            ..SafetyConfig::default()
        };
        assert_eq!(c.validate().unwrap_err().0, "safety.watchdog_cycles");
    }
}
