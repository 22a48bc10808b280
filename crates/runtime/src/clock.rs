//! The machine's monotonic clock, which every process of a deployment shares, and a
//! process's record of its own cycle lateness.

/// CLOCK_MONOTONIC now [ns]: the same clock in every process of the machine.
pub fn now_ns() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime writes one timespec we own; CLOCK_MONOTONIC always exists
    unsafe {
        libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts);
    }
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

/// Cycles of lateness a process keeps for its p99 (a few seconds at 1 kHz).
pub const WINDOW: usize = 4096;

/// The lateness of a process's recent cycles: a fixed ring, no allocation per cycle.
#[derive(Clone, Debug)]
pub struct Lateness {
    ring: Box<[f32; WINDOW]>,
    len: usize,
    next: usize,
    max: f32,
}

impl Default for Lateness {
    fn default() -> Self {
        Lateness {
            ring: Box::new([0.0; WINDOW]),
            len: 0,
            next: 0,
            max: 0.0,
        }
    }
}

impl Lateness {
    /// Records one cycle's lateness [µs].
    pub fn record(&mut self, us: f32) {
        self.ring[self.next] = us;
        self.next = (self.next + 1) % WINDOW;
        self.len = (self.len + 1).min(WINDOW);
        self.max = self.max.max(us);
    }

    /// The 99th percentile over the window [µs] (0 with no cycles).
    pub fn p99(&self) -> f32 {
        if self.len == 0 {
            return 0.0;
        }
        // a selection, not a sort: every heartbeat asks
        let mut v = self.ring[..self.len].to_vec();
        let i = ((self.len - 1) as f64 * 0.99).round() as usize;
        *v.select_nth_unstable_by(i, f32::total_cmp).1
    }

    /// The largest lateness since the start [µs].
    pub fn max(&self) -> f32 {
        self.max
    }
}

/// Where cycle k was due in realtime: learnt from one tick of the master, which
/// paces cycle k at `epoch + k·T_d`.
#[derive(Clone, Copy, Debug)]
pub struct CycleClock {
    td_ns: f64,
    epoch_ns: Option<f64>,
}

impl CycleClock {
    /// A clock for cycle time `td` [s], not yet calibrated.
    pub fn new(td: f64) -> Self {
        CycleClock {
            td_ns: td * 1e9,
            epoch_ns: None,
        }
    }

    /// Learns the epoch from a tick (`release_ns` 0, lockstep, teaches nothing).
    pub fn calibrate(&mut self, stamp: u64, release_ns: u64) {
        if release_ns > 0 {
            self.epoch_ns = Some(release_ns as f64 - stamp as f64 * self.td_ns);
        }
    }

    /// How late `now_ns` is for cycle `k` [µs], once calibrated.
    pub fn lateness_us(&self, k: u64, now_ns: u64) -> Option<f32> {
        self.epoch_ns
            .map(|e| ((now_ns as f64 - (e + k as f64 * self.td_ns)) * 1e-3) as f32)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn p99_and_max_of_a_known_window() {
        let mut l = Lateness::default();
        for i in 0..100 {
            l.record(i as f32);
        }
        assert_eq!(l.p99(), 98.0);
        assert_eq!(l.max(), 99.0);
        // the window forgets, the max does not
        for _ in 0..WINDOW {
            l.record(1.0);
        }
        assert_eq!(l.p99(), 1.0);
        assert_eq!(l.max(), 99.0);
    }

    #[test]
    fn the_clock_learns_its_epoch_from_a_tick() {
        let mut c = CycleClock::new(0.001);
        assert_eq!(c.lateness_us(5, 10), None);
        c.calibrate(0, 0);
        assert_eq!(c.lateness_us(5, 10), None);
        c.calibrate(10, 1_000_000_000 + 10_000_000);
        // cycle 20 due at 1.02 s; now is 1.0205 s
        let l = c.lateness_us(20, 1_020_500_000).unwrap();
        assert!((l - 500.0).abs() < 1e-3, "{l}");
        assert!(now_ns() > 0);
    }
}
