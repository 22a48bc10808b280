//! The model file: `[actuator]` and `[effects.<id>]` as [`physics::ActuatorModel`],
//! plus an optional `[sensor]` table for the load cell's anti-aliasing filter.

use physics::{ActuatorModel, ActuatorParams, Effects};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The load cell chain between the force and the recorded `f`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensorChain {
    /// Anti-aliasing low-pass cut-off [Hz]; its group delay is applied to the model force.
    pub aa_cutoff: f64,
    /// Butterworth order (0: no filter).
    pub aa_order: usize,
}

impl Default for SensorChain {
    /// The paper's DAQ (section III-1): 200 Hz, 2nd order.
    fn default() -> Self {
        SensorChain {
            aa_cutoff: 200.0,
            aa_order: 2,
        }
    }
}

impl SensorChain {
    /// The load cell filter applied to a model signal sampled every `dt`: the causal
    /// Butterworth itself when the recording's rate resolves it, else its group delay.
    pub fn apply(&self, x: &[f64], dt: f64) -> Vec<f64> {
        if self.aa_order == 0 || x.is_empty() {
            return x.to_vec();
        }
        let fs = 1.0 / dt;
        if self.aa_cutoff < 0.45 * fs {
            if let Ok(mut f) = dsp::Butterworth::lowpass(self.aa_order, self.aa_cutoff, fs) {
                f.reset_to(x[0]);
                return x.iter().map(|&v| f.process(v)).collect();
            }
        }
        crate::stage::delay_samples(x, self.group_delay() / dt)
    }

    /// Whether at sample interval `dt` the filter is applied as its group delay (the
    /// rate does not resolve it) rather than run sample by sample.
    pub fn is_delay(&self, dt: f64) -> bool {
        self.aa_order > 0 && self.aa_cutoff >= 0.45 / dt
    }

    /// The filter's unit step response `s` after the step.
    pub fn step_response(&self, s: f64) -> f64 {
        if self.aa_order == 0 || s <= 0.0 {
            return if s < 0.0 { 0.0 } else { 1.0 };
        }
        let fs = 400.0 * self.aa_cutoff;
        let Ok(mut f) = dsp::Butterworth::lowpass(self.aa_order, self.aa_cutoff, fs) else {
            return 1.0;
        };
        f.reset_to(0.0);
        let k = (s * fs).round().max(1.0) as usize;
        let mut y = 0.0;
        for _ in 0..k {
            y = f.process(1.0);
        }
        y
    }

    /// The load cell filter on a model force `f_raw` whose shaft part `gain·θs` is the
    /// drive's held staircase (one row per control cycle): the smooth rest through the
    /// filter's group delay, the staircase as the filter's step response `since` after
    /// the latest step (earlier steps have settled). Other recordings: [`Self::apply`].
    pub fn apply_held(
        &self,
        f_raw: &[f64],
        shaft: &[f64],
        gain: &[f64],
        since: Option<f64>,
        dt: f64,
    ) -> Vec<f64> {
        let Some(since) = since.filter(|_| self.is_delay(dt) && !f_raw.is_empty()) else {
            return self.apply(f_raw, dt);
        };
        let smooth: Vec<f64> = (0..f_raw.len())
            .map(|i| f_raw[i] - gain[i] * shaft[i])
            .collect();
        let over = self.step_response(since) - 1.0;
        let mut out = self.apply(&smooth, dt);
        for i in 0..out.len() {
            let step = if i > 0 { shaft[i] - shaft[i - 1] } else { 0.0 };
            out[i] += gain[i] * (shaft[i] + over * step);
        }
        out
    }

    /// Low-frequency group delay of the filter [s].
    pub fn group_delay(&self) -> f64 {
        if self.aa_order == 0 {
            0.0
        } else {
            sim::closed_loop::butterworth_group_delay(self.aa_order, self.aa_cutoff)
        }
    }
}

/// A model file.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelFile {
    /// Nominal actuator parameters.
    pub actuator: ActuatorParams,
    /// Effects the simulation already has.
    #[serde(default)]
    pub effects: Effects,
    /// The load cell chain; absent: the paper's 200 Hz 2nd-order anti-aliasing filter.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sensor: Option<SensorChain>,
}

/// Why a model file could not be used. `Display` is one line.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ModelError {
    /// Not readable.
    #[error("{file}: cannot read: {reason}")]
    Io {
        /// File.
        file: String,
        /// Reason.
        reason: String,
    },
    /// Not valid TOML, an unknown key, a missing key, a wrong type.
    #[error("{file}:{line}: {message}{table} (byte {offset})")]
    Parse {
        /// File.
        file: String,
        /// 1-based line.
        line: usize,
        /// Byte offset.
        offset: usize,
        /// The parser's message.
        message: String,
        /// ` in [table]` when known.
        table: String,
    },
    /// A parameter out of range.
    #[error("{file}: {reason}")]
    Invalid {
        /// File.
        file: String,
        /// The physics crate's message naming the key.
        reason: String,
    },
}

impl ModelFile {
    /// The actuator model.
    pub fn actuator_model(&self) -> ActuatorModel {
        ActuatorModel {
            actuator: self.actuator,
            effects: self.effects,
        }
    }

    /// The sensor chain (default when absent).
    pub fn sensor_chain(&self) -> SensorChain {
        self.sensor.unwrap_or_default()
    }

    /// Reads and validates a model file.
    pub fn read(path: &Path) -> Result<Self, ModelError> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| ModelError::Io {
            file: file.clone(),
            reason: e.to_string(),
        })?;
        Self::parse(&text, &file)
    }

    /// Parses and validates TOML text; `file` names it in errors.
    pub fn parse(text: &str, file: &str) -> Result<Self, ModelError> {
        let m: ModelFile = toml::from_str(text).map_err(|e| {
            let mut offset = e.span().map_or(0, |s| s.start).min(text.len());
            while !text.is_char_boundary(offset) {
                offset -= 1;
            }
            let line = text[..offset].matches('\n').count() + 1;
            // the table the error is in: the last header up to the error's line (a
            // missing key is reported at its table's header)
            let line_end = text[offset..].find('\n').map_or(text.len(), |p| offset + p);
            let table = text[..line_end]
                .lines()
                .rev()
                .find_map(|l| {
                    let l = l.trim();
                    (l.starts_with('[') && l.contains(']'))
                        .then(|| format!(" in {}", &l[..=l.find(']').unwrap_or(0)]))
                })
                .unwrap_or_default();
            ModelError::Parse {
                file: file.to_string(),
                line,
                offset,
                message: match e.message().trim() {
                    "" => "a value is missing or malformed here".to_string(),
                    m => m.replace('\n', " "),
                },
                table,
            }
        })?;
        m.actuator_model()
            .validate()
            .map_err(|e| ModelError::Invalid {
                file: file.to_string(),
                reason: e.to_string(),
            })?;
        if let Some(s) = m.sensor {
            let invalid = |reason: String| ModelError::Invalid {
                file: file.to_string(),
                reason,
            };
            if s.aa_order > 8 {
                return Err(invalid(format!(
                    "invalid parameter `sensor.aa_order` = {}: must be 0 (no filter) to 8",
                    s.aa_order
                )));
            }
            if !(1e-2..=1e6).contains(&s.aa_cutoff) {
                return Err(invalid(format!(
                    "invalid parameter `sensor.aa_cutoff` = {}: must be 0.01 to 1e6 Hz",
                    physics::error::Short(s.aa_cutoff)
                )));
            }
        }
        Ok(m)
    }

    /// The model file text.
    pub fn to_toml(&self) -> String {
        toml::to_string(self).unwrap_or_default()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const ISSUE_FORM: &str = "[actuator]\nk_theta_r = 8.235   # N/rad\ntheta_0 = 0.30      # rad\ntau_cs = 0.0062     # s\nr0 = 0.06           # m\n[effects.coulomb_friction]   # optional\nc_s = 0.03\n";

    #[test]
    fn accepts_the_issue_form_and_round_trips() {
        let m = ModelFile::parse(ISSUE_FORM, "m.toml").unwrap();
        assert_eq!(m.actuator.k_theta_r, 8.235);
        assert_eq!(m.effects.coulomb_friction.unwrap().c_s, 0.03);
        assert_eq!(m.sensor_chain(), SensorChain::default());
        let again = ModelFile::parse(&m.to_toml(), "again.toml").unwrap();
        assert_eq!(again, m);
    }

    #[test]
    fn unknown_and_missing_keys_are_one_line_with_the_place() {
        let e = ModelFile::parse(&ISSUE_FORM.replace("c_s", "c_x"), "m.toml")
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with("m.toml:7: unknown field `c_x`")
                && e.contains("[effects.coulomb_friction]"),
            "{e}"
        );
        assert!(!e.contains('\n'));
        let e = ModelFile::parse(&ISSUE_FORM.replace("r0 = 0.06", ""), "m.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("missing field `r0`"), "{e}");
        assert!(e.starts_with("m.toml:"), "{e}");
        let e = ModelFile::parse(
            &ISSUE_FORM.replace("[effects.coulomb_friction]", "[effects.stribeck]"),
            "m.toml",
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("unknown field `stribeck`"), "{e}");
        let e = ModelFile::parse(&ISSUE_FORM.replace("8.235", "-8.235"), "m.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("actuator.k_theta_r"), "{e}");
        let e = ModelFile::parse(
            &format!("{ISSUE_FORM}[effects.stribeck_friction]\nc_st = 0.01\nv_st = -0.1\n"),
            "m.toml",
        )
        .unwrap_err()
        .to_string();
        assert!(
            e.starts_with("m.toml: ") && e.contains("effects.stribeck_friction.v_st"),
            "{e}"
        );
        let m = ModelFile::parse(
            &format!(
                "{ISSUE_FORM}[effects.second_harmonic_moment]\nb2_sin = 0.01\nb2_cos = -0.02\n"
            ),
            "m.toml",
        )
        .unwrap();
        assert_eq!(m.effects.second_harmonic_moment.unwrap().b2_cos, -0.02);
    }

    #[test]
    fn a_missing_key_is_placed_in_its_table_and_a_missing_value_is_said() {
        let two = "[actuator]\nk_theta_r = 8.235\ntheta_0 = 0.3\ntau_cs = 0.0062\nr0 = 0.06\n[effects.angle_dependent_moment]\nb_sin = 1.0\nb_cos = 2.0\n[effects.servo_delay]\n";
        assert_eq!(
            ModelFile::parse(two, "m.toml").unwrap_err().to_string(),
            "m.toml:9: missing field `tau` in [effects.servo_delay] (byte 126)"
        );
        let cut = format!("{ISSUE_FORM}[sensor]\naa_cutoff = 200.0\naa_order = ");
        let e = ModelFile::parse(&cut, "m.toml").unwrap_err().to_string();
        assert_eq!(
            e,
            format!(
                "m.toml:10: a value is missing or malformed here in [sensor] (byte {})",
                cut.len()
            )
        );
    }

    #[test]
    fn parameters_beyond_the_physical_range_name_the_key_and_the_reason() {
        let e = ModelFile::parse(&ISSUE_FORM.replace("0.03", "1e300"), "m.toml")
            .unwrap_err()
            .to_string();
        assert_eq!(
            e,
            "m.toml: invalid parameter `effects.coulomb_friction.c_s` = 1e300: beyond the physical range: at most 1e6 N in magnitude"
        );
        let e = ModelFile::parse(&ISSUE_FORM.replace("0.0062", "inf"), "m.toml")
            .unwrap_err()
            .to_string();
        assert_eq!(
            e,
            "m.toml: invalid parameter `actuator.tau_cs` = inf: must be finite and >= 0"
        );
        let e = ModelFile::parse(&ISSUE_FORM.replace("0.0062", "12.0"), "m.toml")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("`actuator.tau_cs` = 12: ") && e.contains("at most 1 s"),
            "{e}"
        );
        let e = ModelFile::parse(
            &format!("{ISSUE_FORM}[sensor]\naa_cutoff = 1e300\naa_order = 2\n"),
            "m.toml",
        )
        .unwrap_err()
        .to_string();
        assert_eq!(
            e,
            "m.toml: invalid parameter `sensor.aa_cutoff` = 1e300: must be 0.01 to 1e6 Hz"
        );
        // found by the fuzz bench: a subnormal cut-off made the filter's delay infinite
        let e = ModelFile::parse(
            &format!("{ISSUE_FORM}[sensor]\naa_cutoff = 1e-320\naa_order = 2\n"),
            "m.toml",
        )
        .unwrap_err()
        .to_string();
        assert_eq!(
            e,
            "m.toml: invalid parameter `sensor.aa_cutoff` = 1e-320: must be 0.01 to 1e6 Hz"
        );
        let e = ModelFile::parse(
            &format!("{ISSUE_FORM}[sensor]\naa_cutoff = 200.0\naa_order = 9\n"),
            "m.toml",
        )
        .unwrap_err()
        .to_string();
        assert_eq!(
            e,
            "m.toml: invalid parameter `sensor.aa_order` = 9: must be 0 (no filter) to 8"
        );
    }
}
