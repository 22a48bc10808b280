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

/// Sleeps until CLOCK_MONOTONIC reaches `ns` (an absolute deadline: no drift from
/// the time it takes to compute it).
pub fn sleep_until(ns: u64) {
    let ts = libc::timespec {
        tv_sec: (ns / 1_000_000_000) as libc::time_t,
        tv_nsec: (ns % 1_000_000_000) as libc::c_long,
    };
    loop {
        // SAFETY: a valid timespec; with TIMER_ABSTIME no remainder is written
        let r = unsafe {
            libc::clock_nanosleep(
                libc::CLOCK_MONOTONIC,
                libc::TIMER_ABSTIME,
                &ts,
                std::ptr::null_mut(),
            )
        };
        if r != libc::EINTR {
            return;
        }
    }
}

/// Realtime: the run's first cycles, which have no deadline. In them every process
/// runs its code and connects its ports for the first time (a few hundred µs a
/// port on this VM, and a first cycle's estimates took a millisecond): each is
/// released once the one before is through, as in lockstep, and the realtime
/// schedule starts after them. Every process learns the schedule from the ticks.
pub const WARMUP_CYCLES: u64 = 3;

/// Whether cycle `k` of a realtime run is one of the warm-up's.
pub fn is_warmup(k: u64) -> bool {
    k < WARMUP_CYCLES
}

/// Cycles of lateness a process keeps for its p99 (a few seconds at 1 kHz).
pub const WINDOW: usize = 4096;

/// Histogram bins: 1 µs wide below [`FINE_US`], then each 1/8 of an octave wider.
const FINE_US: usize = 1024;
const BINS: usize = FINE_US + 8 * 10;

/// The bin of a lateness [µs] (negative: 0).
fn bin(us: f32) -> usize {
    let us = us.max(0.0);
    if us < FINE_US as f32 {
        return us as usize;
    }
    let octaves = (us / FINE_US as f32).log2();
    (FINE_US + (octaves * 8.0) as usize).min(BINS - 1)
}

/// The lower edge of a bin [µs].
fn edge(b: usize) -> f32 {
    if b < FINE_US {
        b as f32
    } else {
        FINE_US as f32 * 2f32.powf((b - FINE_US) as f32 / 8.0)
    }
}

/// The lateness of a process's recent cycles: a fixed ring and the histogram of
/// what it holds, so that a heartbeat's p99 costs a walk of the bins, not a sort,
/// and nothing is allocated after the start.
#[derive(Clone, Debug)]
pub struct Lateness {
    ring: Box<[f32; WINDOW]>,
    hist: Box<[u16; BINS]>,
    len: usize,
    next: usize,
    max: f32,
}

impl Default for Lateness {
    fn default() -> Self {
        Lateness {
            ring: Box::new([0.0; WINDOW]),
            hist: Box::new([0; BINS]),
            len: 0,
            next: 0,
            max: 0.0,
        }
    }
}

impl Lateness {
    /// Records one cycle's lateness [µs].
    pub fn record(&mut self, us: f32) {
        if self.len == WINDOW {
            self.hist[bin(self.ring[self.next])] -= 1;
        }
        self.ring[self.next] = us;
        self.hist[bin(us)] += 1;
        self.next = (self.next + 1) % WINDOW;
        self.len = (self.len + 1).min(WINDOW);
        self.max = self.max.max(us);
    }

    /// The 99th percentile over the window [µs] (0 with no cycles): to 1 µs below
    /// 1 ms, to 9 % above.
    pub fn p99(&self) -> f32 {
        if self.len == 0 {
            return 0.0;
        }
        // the value of rank round(0.99 (n − 1)) from the bottom
        let rank = ((self.len - 1) as f64 * 0.99).round() as usize;
        let mut seen = 0;
        for (b, &n) in self.hist.iter().enumerate() {
            seen += n as usize;
            if seen > rank {
                return edge(b);
            }
        }
        self.max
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
    newest: Option<u64>,
}

impl CycleClock {
    /// A clock for cycle time `td` [s], not yet calibrated.
    pub fn new(td: f64) -> Self {
        CycleClock {
            td_ns: td * 1e9,
            epoch_ns: None,
            newest: None,
        }
    }

    /// Learns the epoch from a tick (`release_ns` 0, lockstep, teaches nothing).
    pub fn calibrate(&mut self, stamp: u64, release_ns: u64) {
        if release_ns > 0 {
            self.epoch_ns = Some(release_ns as f64 - stamp as f64 * self.td_ns);
            self.newest = self.newest.max(Some(stamp));
        }
    }

    /// The newest cycle a tick has released, once one has.
    pub fn newest(&self) -> Option<u64> {
        self.newest
    }

    /// The newest cycle whose point `frac` of a cycle after its release has come by
    /// `now_ns`, once calibrated (`None` also before cycle 0's).
    pub fn cycle_at_phase(&self, frac: f64, now_ns: u64) -> Option<u64> {
        let e = self.epoch_ns?;
        let j = ((now_ns as f64 - e) / self.td_ns - frac).floor();
        (j >= 0.0).then_some(j as u64)
    }

    /// When cycle `k` is due, CLOCK_MONOTONIC [ns], once calibrated.
    pub fn due_ns(&self, k: u64) -> Option<u64> {
        self.epoch_ns.map(|e| (e + k as f64 * self.td_ns) as u64)
    }

    /// The first instant after `now_ns` that sits `frac` of a cycle after the
    /// release of cycle `k` or of a later cycle, CLOCK_MONOTONIC [ns], once
    /// calibrated: when a service that acts at that phase of each cycle wakes next.
    pub fn next_phase_ns(&self, k: u64, frac: f64, now_ns: u64) -> Option<u64> {
        let e = self.epoch_ns?;
        let at = |j: f64| e + (j + frac) * self.td_ns;
        let mut j = k as f64;
        if at(j) <= now_ns as f64 {
            // the phase of a later cycle: the first one still to come
            j = ((now_ns as f64 - e) / self.td_ns - frac).floor() + 1.0;
            j = j.max(k as f64);
            while at(j) <= now_ns as f64 {
                j += 1.0;
            }
        }
        Some(at(j) as u64)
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
        // above a millisecond the bins are an eighth of an octave wide
        for _ in 0..WINDOW {
            l.record(3000.0);
        }
        let p = l.p99();
        assert!(p <= 3000.0 && p > 3000.0 / 1.1, "{p}");
        assert!(bin(1e9) == BINS - 1 && bin(-5.0) == 0);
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
        assert_eq!(c.due_ns(20), Some(1_020_000_000));
        // the bus slot at 3/4 of a cycle: cycle 20's, then, once past, the next one
        assert_eq!(
            c.next_phase_ns(20, 0.75, 1_020_500_000),
            Some(1_020_750_000)
        );
        assert_eq!(
            c.next_phase_ns(20, 0.75, 1_020_750_000),
            Some(1_021_750_000)
        );
        assert_eq!(
            c.next_phase_ns(20, 0.75, 1_025_100_000),
            Some(1_025_750_000)
        );
        assert_eq!(
            c.next_phase_ns(30, 0.75, 1_025_100_000),
            Some(1_030_750_000)
        );
        assert_eq!(c.cycle_at_phase(0.75, 1_020_749_999), Some(19));
        assert_eq!(c.cycle_at_phase(0.75, 1_020_750_000), Some(20));
        assert_eq!(c.cycle_at_phase(0.75, 1_000_500_000), None);
        assert!(now_ns() > 0);
    }
}
