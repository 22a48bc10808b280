//! Wake-ups between the processes of a deployment: a bell per topic. The data
//! travels by iceoryx2 publish-subscribe (zero copy); a process that waits for a
//! topic's samples sleeps on the topic's bell, a futex word in a table of shared
//! memory every process of the deployment maps, and a publisher rings it after a
//! send. A process waits on all its bells at once (`futex_waitv`).
//!
//! Measured on this VM (the pipeline bench, 4 processes, 176 B samples), an
//! iceoryx2 event service woken through a WaitSet cost 47 µs per end-to-end hop
//! chain where a futex cost 29 µs, 1→3 fan-out 44 against 20 µs; a datagram
//! socket per notified listener is two system calls, a futex wake one, and none
//! when nobody waits (each bell counts its sleepers).
//!
//! * A bell's sequence number counts its rings. A wait names the number it last
//!   saw of each of its bells and sleeps only while all are unchanged (the kernel
//!   checks them as it queues the sleeper), so a ring between a process's last
//!   receive and its wait is never lost, and a ring it has seen never wakes it
//!   again.
//! * The table (`/dev/shm/{prefix}winch_bells`) is made by the first process that
//!   needs it and removed with the deployment's other leftovers
//!   ([`crate::remove_domain_leftovers`]). A slot is claimed for a topic name with
//!   a compare-and-swap and found again by the same hash. A process maps the table
//!   of the prefix it had at its first bell, for its whole life: one process, one
//!   deployment.
//! * A bell also counts the samples sent on its topics, rung or quiet, so that a
//!   subscriber looks into its queue (an iceoryx2 receive, a few hundred
//!   nanoseconds with its connection bookkeeping) only when something was sent.
//! * A process killed asleep leaves its count on the bell: its rings then make the
//!   wake-up system call that nobody needs (harmless, and only for that topic).

use std::sync::atomic::{fence, AtomicU32, AtomicU64, Ordering};
use std::sync::OnceLock;
use std::time::Duration;

/// Slots of the table (a deployment's topics, with room to spare).
const SLOTS: usize = 1024;
/// Bytes of a slot: one cache line.
const SLOT_BYTES: usize = 64;
/// Bytes of a topic's key in its slot.
const KEY_WORDS: usize = 5;

/// One slot: a topic's bell.
#[repr(C, align(64))]
struct Slot {
    /// 0 free, 1 being claimed, 2 a topic's.
    state: AtomicU32,
    /// Rings so far.
    seq: AtomicU32,
    /// Processes asleep on it.
    waiters: AtomicU32,
    /// Samples sent on its topics so far (quiet ones too): a subscriber that found
    /// its queue empty at this count need not look again until it moves.
    sent: AtomicU32,
    /// A gate's tally ([`Bell::arrive`]): the cycle (its low 32 bits) in the high
    /// word, its arrivals in the low one.
    tally: AtomicU64,
    /// The topic's key (its name, or for a long one a prefix and a hash).
    key: [AtomicU64; KEY_WORDS],
}

const _: () = assert!(std::mem::size_of::<Slot>() == SLOT_BYTES);

/// The mapped table of this process.
struct Table {
    slots: &'static [Slot],
    path: std::path::PathBuf,
}

// SAFETY: the slots are only touched through atomics
unsafe impl Sync for Table {}
unsafe impl Send for Table {}

static TABLE: OnceLock<Result<Table, String>> = OnceLock::new();

/// The table's file: in /dev/shm, under the deployment's iceoryx2 prefix.
pub fn table_path() -> std::path::PathBuf {
    let prefix = std::env::var(crate::ENV_PREFIX).unwrap_or_else(|_| "iox2_".into());
    std::path::PathBuf::from(format!("/dev/shm/{prefix}winch_bells"))
}

fn table() -> Result<&'static Table, String> {
    TABLE.get_or_init(map_table).as_ref().map_err(Clone::clone)
}

fn map_table() -> Result<Table, String> {
    use std::os::unix::io::AsRawFd;
    let path = table_path();
    let bytes = SLOTS * SLOT_BYTES;
    let f = std::fs::OpenOptions::new()
        .read(true)
        .write(true)
        .create(true)
        .truncate(false)
        .open(&path)
        .and_then(|f| {
            // every process sets the same length: a second set changes nothing
            if f.metadata()?.len() < bytes as u64 {
                f.set_len(bytes as u64)?;
            }
            Ok(f)
        })
        .map_err(|e| format!("{}: cannot open the wake-up table: {e}", path.display()))?;
    // SAFETY: a shared mapping of a file of `bytes` bytes, kept for the life of the
    // process; a fresh file reads as zeros, a valid table of free slots
    let base = unsafe {
        libc::mmap(
            std::ptr::null_mut(),
            bytes,
            libc::PROT_READ | libc::PROT_WRITE,
            libc::MAP_SHARED,
            f.as_raw_fd(),
            0,
        )
    };
    if base == libc::MAP_FAILED {
        return Err(format!(
            "{}: cannot map the wake-up table: {}",
            path.display(),
            std::io::Error::last_os_error()
        ));
    }
    // SAFETY: `base` is page aligned and maps SLOTS slots that live as long as the
    // process (never unmapped); every field is an atomic or padding
    let slots = unsafe { std::slice::from_raw_parts(base.cast::<Slot>(), SLOTS) };
    Ok(Table { slots, path })
}

/// FNV-1a of a name.
fn hash(name: &[u8]) -> u64 {
    name.iter().fold(0xcbf2_9ce4_8422_2325, |h, &b| {
        (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

/// The key of a topic: its name, zero padded; a name too long for the key keeps its
/// first 32 bytes and its hash.
fn key(name: &str) -> [u64; KEY_WORDS] {
    let mut bytes = [0u8; KEY_WORDS * 8];
    let b = name.as_bytes();
    if b.len() <= bytes.len() {
        bytes[..b.len()].copy_from_slice(b);
    } else {
        bytes[..32].copy_from_slice(&b[..32]);
        bytes[32..].copy_from_slice(&hash(b).to_le_bytes());
    }
    let mut k = [0u64; KEY_WORDS];
    for (i, w) in k.iter_mut().enumerate() {
        *w = u64::from_le_bytes(bytes[i * 8..i * 8 + 8].try_into().unwrap_or([0; 8]));
    }
    k
}

/// A topic's bell.
#[derive(Debug)]
pub struct Bell {
    slot: &'static Slot,
}

impl std::fmt::Debug for Slot {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "bell(seq {})", self.seq.load(Ordering::Relaxed))
    }
}

impl Bell {
    /// The bell of `topic` in this deployment (claimed if no process has yet).
    pub fn open(topic: &str) -> Result<Bell, String> {
        let t = table()?;
        let k = key(topic);
        let start = hash(topic.as_bytes()) as usize % SLOTS;
        for probe in 0..SLOTS {
            let slot = &t.slots[(start + probe) % SLOTS];
            loop {
                match slot.state.load(Ordering::Acquire) {
                    0 => {
                        if slot
                            .state
                            .compare_exchange(0, 1, Ordering::AcqRel, Ordering::Acquire)
                            .is_ok()
                        {
                            for (w, v) in slot.key.iter().zip(k) {
                                w.store(v, Ordering::Relaxed);
                            }
                            slot.state.store(2, Ordering::Release);
                            return Ok(Bell { slot });
                        }
                    }
                    // another process writes its key: a few instructions (one
                    // killed in them would leave the slot claimed for good; the
                    // window is a handful of stores at a process's start)
                    1 => std::hint::spin_loop(),
                    _ => {
                        if slot
                            .key
                            .iter()
                            .zip(k)
                            .all(|(w, v)| w.load(Ordering::Relaxed) == v)
                        {
                            return Ok(Bell { slot });
                        }
                        break;
                    }
                }
            }
        }
        Err(format!(
            "`{topic}`: the wake-up table is full ({SLOTS} topics)"
        ))
    }

    /// Wakes every process asleep on this bell (a system call only if one is).
    pub fn ring(&self) {
        self.slot.seq.fetch_add(1, Ordering::SeqCst);
        if self.slot.waiters.load(Ordering::SeqCst) > 0 {
            // SAFETY: FUTEX_WAKE on a mapped word; the other arguments are unused
            unsafe {
                libc::syscall(
                    libc::SYS_futex,
                    self.slot.seq.as_ptr(),
                    libc::FUTEX_WAKE,
                    i32::MAX,
                    std::ptr::null::<libc::timespec>(),
                    std::ptr::null::<u32>(),
                    0,
                )
            };
        }
    }

    /// Counts a sample sent on one of its topics (after the send: a subscriber
    /// that reads the new count finds the sample).
    pub fn count_sent(&self) {
        self.slot.sent.fetch_add(1, Ordering::Release);
    }

    /// A gate: one of the `n` arrivals that make cycle `k` complete; the one that
    /// completes it rings the bell (so that its waiter wakes once a cycle, not once
    /// an arrival). An arrival for a cycle older than the tally's is too late and
    /// is not counted; one for a newer cycle starts its count. Says whether it rang.
    pub fn arrive(&self, k: u64, n: u32) -> bool {
        let tag = u64::from(k as u32) << 32;
        let mut cur = self.slot.tally.load(Ordering::Acquire);
        loop {
            let behind = (k as u32).wrapping_sub((cur >> 32) as u32) as i32;
            let next = match behind {
                0 => cur + 1,
                b if b > 0 => tag | 1,
                _ => return false,
            };
            match self.slot.tally.compare_exchange_weak(
                cur,
                next,
                Ordering::AcqRel,
                Ordering::Acquire,
            ) {
                Ok(_) => {
                    let full = (next & 0xffff_ffff) as u32 == n;
                    if full {
                        self.ring();
                    }
                    return full;
                }
                Err(now) => cur = now,
            }
        }
    }

    /// Samples sent on its topics so far.
    pub fn sent(&self) -> u32 {
        self.slot.sent.load(Ordering::Acquire)
    }

    /// Rings so far.
    pub fn seq(&self) -> u32 {
        self.slot.seq.load(Ordering::SeqCst)
    }
}

/// One entry of `futex_waitv`'s array (linux/futex.h).
#[repr(C)]
struct FutexWaitv {
    val: u64,
    uaddr: u64,
    flags: u32,
    reserved: u32,
}

/// A 32-bit futex shared between processes (FUTEX2_SIZE_U32, not private).
const FUTEX2_SIZE_U32: u32 = 0x02;
/// The most bells one wait may have (the kernel allows 128; a service waits on a
/// handful).
pub const MAX_BELLS: usize = 32;

/// Sleeps until a bell of `bells` rings past the number `seen` has for it, or until
/// `timeout`; then `seen` holds each bell's number now (its rings consumed).
/// Returns at once if one rang since `seen` was taken; says whether one rang (not
/// the timeout).
pub fn wait(bells: &[&Bell], seen: &mut [u32], timeout: Duration) -> Result<bool, String> {
    debug_assert_eq!(bells.len(), seen.len());
    if bells.is_empty() {
        std::thread::sleep(timeout);
        return Ok(false);
    }
    if bells.len() > MAX_BELLS {
        return Err(format!(
            "a wait on {} bells; at most {MAX_BELLS}",
            bells.len()
        ));
    }
    let rang = bells.iter().zip(seen.iter()).any(|(b, &s)| b.seq() != s);
    if !rang {
        for b in bells {
            b.slot.waiters.fetch_add(1, Ordering::SeqCst);
        }
        fence(Ordering::SeqCst);
        let mut v = [const {
            FutexWaitv {
                val: 0,
                uaddr: 0,
                flags: 0,
                reserved: 0,
            }
        }; MAX_BELLS];
        // (32 entries of 24 bytes: cheap to clear)
        for (i, (b, &s)) in bells.iter().zip(seen.iter()).enumerate() {
            v[i] = FutexWaitv {
                val: u64::from(s),
                uaddr: b.slot.seq.as_ptr() as u64,
                flags: FUTEX2_SIZE_U32,
                reserved: 0,
            };
        }
        let until = crate::clock::now_ns().saturating_add(timeout.as_nanos() as u64);
        let ts = libc::timespec {
            tv_sec: (until / 1_000_000_000) as libc::time_t,
            tv_nsec: (until % 1_000_000_000) as libc::c_long,
        };
        // SAFETY: `v` holds bells.len() valid entries on mapped words; the timeout
        // is an absolute CLOCK_MONOTONIC time
        let r = unsafe {
            libc::syscall(
                libc::SYS_futex_waitv,
                v.as_ptr(),
                bells.len() as libc::c_uint,
                0 as libc::c_uint,
                &ts as *const libc::timespec,
                libc::CLOCK_MONOTONIC,
            )
        };
        let err = (r < 0).then(std::io::Error::last_os_error);
        for b in bells {
            b.slot.waiters.fetch_sub(1, Ordering::SeqCst);
        }
        if let Some(e) = err {
            // a ring before it slept, the timeout, a signal: all a normal return
            if !matches!(
                e.raw_os_error(),
                Some(libc::EAGAIN) | Some(libc::ETIMEDOUT) | Some(libc::EINTR)
            ) {
                return Err(format!("futex_waitv: {e}"));
            }
        }
    }
    let mut rang = false;
    for (b, s) in bells.iter().zip(seen.iter_mut()) {
        let now = b.seq();
        rang |= now != *s;
        *s = now;
    }
    Ok(rang)
}

/// Removes this deployment's table (after every process of it has exited): the one
/// this process mapped, or else the one its prefix names.
pub fn remove_table() -> Result<(), String> {
    let p = match TABLE.get() {
        Some(Ok(t)) => t.path.clone(),
        _ => table_path(),
    };
    match std::fs::remove_file(&p) {
        Ok(()) => Ok(()),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(()),
        Err(e) => Err(format!("{}: cannot remove: {e}", p.display())),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Instant;

    /// The tests of this module share one table (the process's), with names of
    /// their own.
    fn prefix() {
        static ONCE: std::sync::Once = std::sync::Once::new();
        ONCE.call_once(|| {
            std::env::set_var(
                crate::ENV_PREFIX,
                format!("belltest_{}_", std::process::id()),
            );
        });
    }

    #[test]
    fn a_topic_has_one_bell_and_long_names_are_told_apart() {
        prefix();
        let a = Bell::open("winch/0/sensor").unwrap();
        let b = Bell::open("winch/0/sensor").unwrap();
        assert!(std::ptr::eq(a.slot, b.slot));
        let c = Bell::open("winch/1/sensor").unwrap();
        assert!(!std::ptr::eq(a.slot, c.slot));
        let long = "bus/".to_string() + &"x".repeat(60);
        let l1 = Bell::open(&(long.clone() + "1")).unwrap();
        let l2 = Bell::open(&(long + "2")).unwrap();
        assert!(!std::ptr::eq(l1.slot, l2.slot));
    }

    #[test]
    fn a_ring_wakes_a_waiter_in_another_thread_and_is_consumed() {
        prefix();
        let bell = Bell::open("test/ring").unwrap();
        let other = Bell::open("test/other").unwrap();
        let mut seen = [bell.seq(), other.seq()];
        // nothing rang: the wait times out
        let t = Instant::now();
        wait(&[&bell, &other], &mut seen, Duration::from_millis(20)).unwrap();
        assert!(
            t.elapsed() >= Duration::from_millis(19),
            "{:?}",
            t.elapsed()
        );
        // a ring before the wait: it returns at once, and consumes it
        other.ring();
        let t = Instant::now();
        wait(&[&bell, &other], &mut seen, Duration::from_secs(5)).unwrap();
        assert!(t.elapsed() < Duration::from_secs(1));
        let t = Instant::now();
        wait(&[&bell, &other], &mut seen, Duration::from_millis(20)).unwrap();
        assert!(t.elapsed() >= Duration::from_millis(19), "consumed");
        // a ring while asleep wakes it
        let ringer = std::thread::spawn(|| {
            std::thread::sleep(Duration::from_millis(50));
            Bell::open("test/ring").unwrap().ring();
        });
        let t = Instant::now();
        assert!(wait(&[&bell, &other], &mut seen, Duration::from_secs(5)).unwrap());
        let took = t.elapsed();
        ringer.join().unwrap();
        assert!(
            took >= Duration::from_millis(45) && took < Duration::from_secs(2),
            "{took:?}"
        );
        assert_eq!(bell.slot.waiters.load(Ordering::SeqCst), 0);
    }

    #[test]
    fn a_gate_rings_once_a_cycle_is_complete_and_ignores_late_arrivals() {
        prefix();
        let gate = Bell::open("test/gate").unwrap();
        let s0 = gate.seq();
        assert!(!gate.arrive(7, 3));
        assert!(!gate.arrive(7, 3));
        assert_eq!(gate.seq(), s0, "not yet complete");
        assert!(gate.arrive(7, 3));
        assert_eq!(gate.seq(), s0 + 1);
        // the next cycle starts its own count; a late arrival of cycle 7 is not one
        assert!(!gate.arrive(8, 2));
        assert!(!gate.arrive(7, 2));
        assert!(gate.arrive(8, 2));
        assert_eq!(gate.seq(), s0 + 2);
        // cycles skipped are no matter (less than 2^31 at a time); across the
        // 32-bit wrap still newer
        for k in [1 << 30, 2 << 30, 3 << 30] {
            assert!(gate.arrive(k, 1));
        }
        assert!(gate.arrive((1 << 32) - 1, 1));
        assert!(!gate.arrive(1 << 32, 2));
        assert!(!gate.arrive((1 << 32) - 1, 2));
        assert!(gate.arrive(1 << 32, 2));
        assert_eq!(gate.seq(), s0 + 7);
    }

    #[test]
    fn the_table_is_removed_with_the_deployment() {
        prefix();
        let _ = Bell::open("test/remove").unwrap();
        let p = match TABLE.get() {
            Some(Ok(t)) => t.path.clone(),
            _ => unreachable!("mapped"),
        };
        assert!(p.exists());
        remove_table().unwrap();
        assert!(!p.exists());
        // and once more is not an error
        remove_table().unwrap();
    }
}
