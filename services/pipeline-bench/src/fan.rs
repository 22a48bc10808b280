//! The fan-out and large-sample roles: a fan-source publishes a block of words (a
//! header and a pattern, see `wire::fill_block`), each of N fan-sinks receives it,
//! reads every word (checks the pattern), stamps its receipt and acks; the source
//! sends the next block only when every sink has acked (ping-pong: one block in
//! flight). The latency of a sink is from the block's publish (stamped after it was
//! written, just before the send) to its receipt, checked, in the sink.
//!
//! Over iceoryx2 the block is written once in shared memory and read in place by
//! every sink, woken by the variant's wake-up (the stack's bell of the block topic,
//! which wakes every sink at once, or the event service's notify, a datagram per
//! sink's listener; see `iox`); the acks travel by the stack's ports
//! (`runtime::{Pub, Sub}`, through `iox::{Output, Input}`). Over Unix domain sockets
//! the source writes the block to one stream per sink (a copy into the kernel each),
//! and each sink reads it out (another copy).

use crate::iox::{self, BlockPub, BlockSub, SLICE};
use crate::roles::{accept, await_eof, await_go, bind, connect, say, IDLE};
use crate::wire::{check_block, fill_block, initial_word, read_frame, read_words, write_frame};
use crate::wire::{write_words, FanAck};
use crate::{max_per_sample, mono_ns, RoleArgs, Stats};
use std::os::unix::net::UnixStream;
use std::time::{Duration, Instant};

/// iceoryx2 service names (in the run's own namespace).
const DATA: &str = "bench/fan/block";
const ACK: &str = "bench/fan/ack";
/// The socket the source accepts the sinks' ack streams on.
const ACK_SOCK: &str = "fan-ack.sock";

/// The socket sink `i` accepts the source's block stream on.
fn data_sock(i: usize) -> String {
    format!("fan-block-{i}.sock")
}

/// Over iceoryx2, a block not acked by every sink this long after its publish is
/// taken for lost and published again, the cycle counted as lost and left out of the
/// latencies: a safety net. (Before the waits drained their listener after a
/// timeout, see `iox::Wait::wait`, fan-out runs stalled: every wait then timed out.)
const RESEND: Duration = Duration::from_millis(500);
/// Publishes of one block before the source gives up.
const MAX_SENDS: u32 = 4;

/// The acks of one cycle's block.
#[derive(Debug)]
pub struct Acks {
    k: u64,
    lat: Vec<Option<u64>>,
}

impl Acks {
    /// None yet of cycle `k`, from `subs` sinks.
    pub fn new(k: u64, subs: usize) -> Acks {
        Acks {
            k,
            lat: vec![None; subs],
        }
    }

    /// Takes an ack. One of an earlier cycle (a sink that had it acks a block
    /// published again) and a sink's second ack of this cycle are ignored.
    pub fn take(&mut self, ack: &FanAck) -> Result<(), String> {
        if ack.seq > self.k {
            return Err(format!("ack of cycle {} where {} was due", ack.seq, self.k));
        }
        let n = self.lat.len();
        let slot = self
            .lat
            .get_mut(ack.sub as usize)
            .ok_or_else(|| format!("ack from sink {} of {n}", ack.sub))?;
        if ack.seq == self.k && slot.is_none() {
            *slot = Some(ack.latency_ns);
        }
        Ok(())
    }

    /// Every sink has acked.
    pub fn done(&self) -> bool {
        self.lat.iter().all(Option::is_some)
    }

    /// How many have.
    pub fn count(&self) -> usize {
        self.lat.iter().filter(|l| l.is_some()).count()
    }

    /// Each sink's latency, once done.
    pub fn latencies(&self) -> impl Iterator<Item = u64> + '_ {
        self.lat.iter().map(|l| l.unwrap_or(0))
    }
}

/// The fan-source role: publishes, collects the acks, reports the latencies.
pub fn source(a: &RoleArgs, total: u64) -> Result<(), String> {
    let words = a.size / 8;
    let subs = a.subs;
    let mut lat: Vec<Vec<u64>> = vec![Vec::with_capacity(a.cycles as usize); subs];
    let (mut lost, mut stalls) = (0u64, 0u64);
    let mut record = |acks: &Acks, sends: u32, k: u64| {
        if sends > 1 {
            lost += 1;
        } else if k >= a.warmup {
            for (l, v) in lat.iter_mut().zip(acks.latencies()) {
                l.push(v);
            }
        }
    };
    if a.transport.is_iceoryx2() {
        let node = runtime::create_node("pbench-fan-source")?;
        let out = BlockPub::new(&node, DATA, words, subs, a.transport)?;
        let acks = iox::Input::<FanAck>::new(&node, ACK, a.transport)?;
        iox::with_wait(a.transport, acks.source()?, |wait| {
            say("ready\n");
            await_go()?;
            for k in 0..total {
                let mut got = Acks::new(k, subs);
                let mut sends = 0;
                while !got.done() {
                    if sends == MAX_SENDS {
                        return Err(format!(
                            "{} of {subs} acks of cycle {k} after {MAX_SENDS} publishes",
                            got.count()
                        ));
                    }
                    out.send(|j| initial_word(k, j), |w| w[1] = mono_ns())?;
                    sends += 1;
                    let since = Instant::now();
                    while !got.done() && since.elapsed() < RESEND {
                        let timed_out = wait.wait(SLICE)?;
                        let before = got.count();
                        while let Some(ack) = acks.receive()? {
                            got.take(&ack)?;
                        }
                        stalls += (timed_out && got.count() > before) as u64;
                    }
                }
                record(&got, sends, k);
            }
            Ok(())
        })?;
        report(lost, &lat);
        say(&format!("stalls {stalls}\n"));
        await_eof();
        drop((out, acks, node));
    } else {
        let listener = bind(&a.dir, ACK_SOCK)?;
        let mut outs = (0..subs)
            .map(|i| connect(&a.dir, &data_sock(i)))
            .collect::<Result<Vec<UnixStream>, _>>()?;
        let mut acks = (0..subs)
            .map(|_| accept(&listener, ACK_SOCK))
            .collect::<Result<Vec<UnixStream>, _>>()?;
        let mut block = vec![0u64; words];
        say("ready\n");
        await_go()?;
        for k in 0..total {
            fill_block(&mut block, k);
            block[1] = mono_ns();
            for (i, o) in outs.iter_mut().enumerate() {
                write_words(o, &block)
                    .map_err(|e| format!("cannot write to sink {i} (cycle {k}): {e}"))?;
            }
            let mut got = Acks::new(k, subs);
            for (i, s) in acks.iter_mut().enumerate() {
                let ack: FanAck = read_frame(s)
                    .map_err(|e| format!("cannot read ack stream {i} (cycle {k}): {e}"))?;
                got.take(&ack)?;
            }
            if !got.done() {
                return Err(format!("{} of {subs} acks of cycle {k}", got.count()));
            }
            record(&got, 1, k);
        }
        report(lost, &lat);
        say("stalls 0\n");
        await_eof();
    }
    Ok(())
}

/// Tells the parent `result LOST` (cycles whose block was published again) and then
/// `N P50 P99 MAX` of the largest latency of each cycle over the sinks, and of each
/// sink.
fn report(lost: u64, lat: &[Vec<u64>]) {
    let mut groups = vec![max_per_sample(lat)];
    groups.extend(lat.iter().cloned());
    let mut line = format!("result {lost}");
    for mut g in groups {
        g.sort_unstable();
        let s = Stats::of_sorted(&g);
        line += &format!(" {} {} {} {}", s.n, s.p50, s.p99, s.max);
    }
    say(&(line + "\n"));
}

/// The fan-sink role `a.index`: receives, checks, acks.
pub fn sink(a: &RoleArgs, total: u64) -> Result<(), String> {
    let words = a.size / 8;
    let me = a.index as u64;
    let checked = |w: &[u64]| -> Result<(u64, u64), String> {
        if w.len() != words {
            return Err(format!("a block of {} words, not {words}", w.len()));
        }
        let (seq, t_pub) = check_block(w).ok_or("a block failed its check")?;
        Ok((seq, mono_ns().saturating_sub(t_pub)))
    };
    if a.transport.is_iceoryx2() {
        let node = runtime::create_node(&format!("pbench-fan-sink-{me}"))?;
        let input = BlockSub::new(&node, DATA, a.subs, a.transport)?;
        let ack = iox::Output::<FanAck>::new(&node, ACK, a.transport)?;
        iox::with_wait(a.transport, input.source(), |wait| {
            say("ready\n");
            let (mut seen, mut last) = (0u64, Instant::now());
            let (mut last_seq, mut stalls) = (None, 0u64);
            while seen < total {
                let timed_out = wait.wait(SLICE)?;
                let mut got = false;
                while let Some(r) = input.receive(checked)? {
                    let (seq, latency_ns) = r?;
                    ack.send(&FanAck {
                        seq,
                        sub: me,
                        latency_ns,
                    })?;
                    // a block published again (lost by another sink) is acked again
                    if last_seq != Some(seq) {
                        seen += 1;
                        last_seq = Some(seq);
                    }
                    got = true;
                }
                stalls += (timed_out && got) as u64;
                if got {
                    last = Instant::now();
                } else if last.elapsed() > IDLE {
                    return Err(format!("no block for {IDLE:?} (cycle {seen})"));
                }
            }
            say(&format!("stalls {stalls}\n"));
            Ok(())
        })?;
        await_eof();
        drop((input, ack, node));
    } else {
        let sock = data_sock(a.index);
        let listener = bind(&a.dir, &sock)?;
        let mut ack = connect(&a.dir, ACK_SOCK)?;
        let mut input = accept(&listener, &sock)?;
        let mut block = vec![0u64; words];
        say("ready\n");
        for seen in 0..total {
            read_words(&mut input, &mut block)
                .map_err(|e| format!("cannot read `{sock}` (cycle {seen}): {e}"))?;
            let (seq, latency_ns) = checked(&block)?;
            write_frame(
                &mut ack,
                &FanAck {
                    seq,
                    sub: me,
                    latency_ns,
                },
            )
            .map_err(|e| format!("cannot write `{ACK_SOCK}` (cycle {seen}): {e}"))?;
        }
        say("stalls 0\n");
        await_eof();
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ack(seq: u64, sub: u64, latency_ns: u64) -> FanAck {
        FanAck {
            seq,
            sub,
            latency_ns,
        }
    }

    #[test]
    fn a_cycle_is_done_when_every_sink_acked_once() {
        let mut a = Acks::new(5, 3);
        a.take(&ack(5, 1, 10)).unwrap();
        a.take(&ack(5, 1, 99)).unwrap(); // a second ack keeps the first
        a.take(&ack(4, 0, 7)).unwrap(); // of an earlier cycle: ignored
        assert!(!a.done());
        assert_eq!(a.count(), 1);
        a.take(&ack(5, 0, 20)).unwrap();
        a.take(&ack(5, 2, 30)).unwrap();
        assert!(a.done());
        assert_eq!(a.latencies().collect::<Vec<_>>(), [20, 10, 30]);
        assert!(a.take(&ack(6, 0, 1)).is_err());
        assert!(a.take(&ack(5, 3, 1)).is_err());
    }
}
