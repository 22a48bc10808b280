//! Whose a late cycle was. Every message of a realtime cycle carries when it was
//! sent after the cycle's release (`sent_us`; the truth record has the release's own
//! lateness, when the drive's command went on the bus and when the bus slot was
//! due), so a winch's cycle reads as a chain of stages: the master's release,
//! acquisition, estimate, command, bus slot. A miss is owed to the stage that took
//! longest from its input to its output, or to the first whose output never came.

use msgs::LogEntry;
use serde::Serialize;
use std::collections::{BTreeMap, BTreeSet};

/// A stage of a winch's cycle, in chain order.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Stage {
    /// fake-hardware's wake-up that releases the cycle.
    Release,
    /// sensor-acq's sample.
    SensorAcq,
    /// The estimator's estimate.
    Estimator,
    /// The controller's command.
    Controller,
    /// The servo driver's bus slot.
    ServoDriver,
}

impl Stage {
    /// Every stage, in chain order.
    pub const ALL: [Stage; 5] = [
        Stage::Release,
        Stage::SensorAcq,
        Stage::Estimator,
        Stage::Controller,
        Stage::ServoDriver,
    ];

    /// The process kind that runs it.
    pub fn process(self) -> &'static str {
        match self {
            Stage::Release => "fake-hardware",
            Stage::SensorAcq => "sensor-acq",
            Stage::Estimator => "estimator",
            Stage::Controller => "winch-controller",
            Stage::ServoDriver => "servo-driver",
        }
    }

    /// What it does in the cycle.
    pub fn what(self) -> &'static str {
        match self {
            Stage::Release => "release",
            Stage::SensorAcq => "sample",
            Stage::Estimator => "estimate",
            Stage::Controller => "command",
            Stage::ServoDriver => "bus slot",
        }
    }
}

/// When each stage's output of one winch's cycle was sent, after the cycle's
/// release [µs]; `None` for an output that never came.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct CycleTimes {
    /// How late the master released the cycle.
    pub release_us: Option<f64>,
    /// The sensor sample.
    pub sensor_us: Option<f32>,
    /// The estimate.
    pub estimate_us: Option<f32>,
    /// The controller's command.
    pub command_us: Option<f32>,
    /// The drive's command on the bus.
    pub bus_us: Option<f32>,
    /// When the bus slot was due.
    pub slot_us: Option<f32>,
}

impl CycleTimes {
    /// Takes in one entry of the cycle, for winch `w`.
    pub fn add(&mut self, w: u8, e: &LogEntry) {
        match e {
            LogEntry::Sensor(i, s) if *i == w => self.sensor_us = Some(s.sent_us),
            LogEntry::Estimate(i, m) if *i == w => self.estimate_us = Some(m.sent_us),
            LogEntry::ServoCmd(i, c) if *i == w => self.command_us = Some(c.sent_us),
            LogEntry::Truth(i, t) if *i == w => {
                self.release_us = Some(t.release_lateness_us);
                self.bus_us = (t.bus_us > 0.0).then_some(t.bus_us);
                self.slot_us = (t.slot_us > 0.0).then_some(t.slot_us);
            }
            _ => {}
        }
    }
}

/// The stage a late cycle is owed to: the first in chain order whose output never
/// came; otherwise the one that took longest from its input to its output (the
/// release: its own lateness; the bus slot: how far past its due time it went).
/// `None` when the record has no timing (a lockstep run).
pub fn culprit(t: &CycleTimes) -> Option<Stage> {
    let release = t.release_us? as f32;
    let Some(sensor) = t.sensor_us else {
        return Some(Stage::SensorAcq);
    };
    if t.command_us.is_none() {
        // a controller that had no estimate waited it out, and still sent a command
        return Some(match t.estimate_us {
            None => Stage::Estimator,
            Some(_) => Stage::Controller,
        });
    }
    let command = t.command_us?;
    let own = [
        (Stage::Release, release),
        (Stage::SensorAcq, sensor - release),
        (
            Stage::Estimator,
            t.estimate_us.map_or(f32::INFINITY, |e| e - sensor),
        ),
        (Stage::Controller, command - t.estimate_us.unwrap_or(sensor)),
        (
            Stage::ServoDriver,
            match (t.bus_us, t.slot_us) {
                (Some(b), Some(s)) => b - s,
                // no drive command reached the drive in time
                (None, _) => f32::INFINITY,
                (Some(_), None) => 0.0,
            },
        ),
    ];
    if release == 0.0 && t.slot_us.is_none() && command == 0.0 {
        return None;
    }
    own.iter()
        .copied()
        .fold(None, |best: Option<(Stage, f32)>, (s, d)| match best {
            Some((_, b)) if b >= d => best,
            _ => Some((s, d)),
        })
        .map(|(s, _)| s)
}

/// Where the late cycles of a log went, gathered one entry at a time, and the
/// samples the logger could not take. A log has a cycle's entries together (the
/// truth records last but the motion's); a few cycles of slack are kept.
#[derive(Clone, Debug, Default)]
pub struct LateStages {
    /// Recent cycles: each winch's stage times, and the stages of its late winches.
    times: BTreeMap<(u64, u8), CycleTimes>,
    late: BTreeMap<u64, BTreeSet<Stage>>,
    /// Older cycles, by stage.
    counts: BTreeMap<Stage, u64>,
    dropped: u64,
}

/// Cycles of entries kept apart before they are counted.
const SLACK: u64 = 8;

impl LateStages {
    /// Takes in one entry: a missed winch's cycle is put down to its late stage
    /// when its truth record comes.
    pub fn add(&mut self, e: &LogEntry) {
        let w = match e {
            LogEntry::Sensor(i, _)
            | LogEntry::Estimate(i, _)
            | LogEntry::ServoCmd(i, _)
            | LogEntry::Truth(i, _) => *i,
            LogEntry::Dropped(d) => {
                self.dropped += d.count;
                return;
            }
            _ => return,
        };
        let k = e.stamp();
        let t = self.times.entry((k, w)).or_default();
        t.add(w, e);
        if let LogEntry::Truth(_, truth) = e {
            if truth.missed == 1 {
                if let Some(s) = culprit(t) {
                    self.late.entry(k).or_default().insert(s);
                }
            }
            // older cycles are complete
            let keep = self.times.split_off(&(k.saturating_sub(SLACK), 0));
            self.times = keep;
            let keep = self.late.split_off(&k.saturating_sub(SLACK));
            for s in std::mem::replace(&mut self.late, keep)
                .into_values()
                .flatten()
            {
                *self.counts.entry(s).or_default() += 1;
            }
        }
    }

    /// Late cycles by the stage they are owed to (a cycle whose winches were late
    /// at different stages counts for each), in chain order.
    pub fn by_stage(&self) -> Vec<(Stage, u64)> {
        let mut m = self.counts.clone();
        for s in self.late.values().flatten() {
            *m.entry(*s).or_default() += 1;
        }
        m.into_iter().collect()
    }

    /// Samples the logger could not take.
    pub fn dropped(&self) -> u64 {
        self.dropped
    }
}

/// `estimator estimate 5, servo-driver bus slot 1`: late cycles by stage.
pub fn describe(by_stage: &[(Stage, u64)]) -> String {
    by_stage
        .iter()
        .map(|(s, n)| format!("{} {} {n}", s.process(), s.what()))
        .collect::<Vec<_>>()
        .join(", ")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn times(release: f64, sensor: f32, estimate: f32, command: f32, bus: f32) -> CycleTimes {
        CycleTimes {
            release_us: Some(release),
            sensor_us: Some(sensor),
            estimate_us: Some(estimate),
            command_us: Some(command),
            bus_us: Some(bus),
            slot_us: Some(750.0),
        }
    }

    #[test]
    fn the_stage_that_took_longest_is_named() {
        // an estimator preempted for 900 µs: its command came after the slot
        assert_eq!(
            culprit(&times(10.0, 40.0, 940.0, 960.0, 751.0)),
            Some(Stage::Estimator)
        );
        // the master woke 1.2 ms late
        assert_eq!(
            culprit(&times(1200.0, 1230.0, 1260.0, 1290.0, 1300.0)),
            Some(Stage::Release)
        );
        // every command early, the driver woke 400 µs past its slot
        assert_eq!(
            culprit(&times(10.0, 40.0, 70.0, 100.0, 1150.0)),
            Some(Stage::ServoDriver)
        );
        // the controller sat on its estimate
        assert_eq!(
            culprit(&times(10.0, 40.0, 70.0, 900.0, 751.0)),
            Some(Stage::Controller)
        );
    }

    #[test]
    fn the_first_output_that_never_came_is_named() {
        let mut t = times(10.0, 40.0, 70.0, 100.0, 751.0);
        t.sensor_us = None;
        assert_eq!(culprit(&t), Some(Stage::SensorAcq));
        let mut t = times(10.0, 40.0, 70.0, 100.0, 751.0);
        t.estimate_us = None;
        t.command_us = None;
        assert_eq!(culprit(&t), Some(Stage::Estimator));
        let mut t = times(10.0, 40.0, 70.0, 100.0, 751.0);
        t.bus_us = None;
        assert_eq!(culprit(&t), Some(Stage::ServoDriver));
        // lockstep: nothing timed
        assert_eq!(culprit(&CycleTimes::default()), None);
        let zero = CycleTimes {
            slot_us: None,
            ..times(0.0, 0.0, 0.0, 0.0, 0.0)
        };
        assert_eq!(culprit(&zero), None);
    }
}
