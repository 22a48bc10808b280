//! A process's owner and the signals that end it: the stop signals (SIGINT, SIGTERM,
//! SIGHUP) are taken as a request to stop cleanly, and a child started with
//! [`dies_with_parent`] is sent SIGTERM when the process that started it dies, however
//! it dies (SIGKILL included), so that no service outlives its supervisor.

use std::os::unix::process::CommandExt;
use std::process::Command;
use std::sync::atomic::{AtomicI32, Ordering};

/// The stop signal received (0: none).
static RECEIVED: AtomicI32 = AtomicI32::new(0);

extern "C" fn on_stop(sig: libc::c_int) {
    RECEIVED.store(sig, Ordering::SeqCst);
}

/// Takes SIGINT, SIGTERM and SIGHUP as a request to stop ([`received`]) instead of
/// dying at once. A handler (unlike an ignored signal) is reset to the default in a
/// child on exec.
pub fn handle_stop_signals() -> Result<(), String> {
    for sig in [libc::SIGINT, libc::SIGTERM, libc::SIGHUP] {
        // SAFETY: a zeroed sigaction with a handler that only stores to an atomic
        let r = unsafe {
            let mut sa: libc::sigaction = std::mem::zeroed();
            sa.sa_sigaction = on_stop as extern "C" fn(libc::c_int) as libc::sighandler_t;
            libc::sigemptyset(&mut sa.sa_mask);
            libc::sigaction(sig, &sa, std::ptr::null_mut())
        };
        if r != 0 {
            return Err(format!(
                "cannot handle {}: {}",
                name(sig),
                std::io::Error::last_os_error()
            ));
        }
    }
    Ok(())
}

/// The stop signal this process received, if any.
pub fn received() -> Option<i32> {
    match RECEIVED.load(Ordering::SeqCst) {
        0 => None,
        s => Some(s),
    }
}

/// A signal's name (`SIGTERM`), or its number.
pub fn name(sig: i32) -> String {
    match sig {
        libc::SIGINT => "SIGINT (Ctrl-C)".into(),
        libc::SIGTERM => "SIGTERM".into(),
        libc::SIGHUP => "SIGHUP".into(),
        libc::SIGKILL => "SIGKILL".into(),
        libc::SIGSEGV => "SIGSEGV".into(),
        libc::SIGABRT => "SIGABRT".into(),
        s => format!("signal {s}"),
    }
}

/// `cmd`'s process gets SIGTERM when this thread's process dies (the kernel's
/// parent-death signal), and runs in a process group of its own, so that
/// [`kill_group`] reaches what it starts itself (a wrapper script's children). If
/// this process is already gone when the child starts, the child does not run.
pub fn dies_with_parent(cmd: &mut Command) {
    // SAFETY: getpid has no preconditions
    let parent = unsafe { libc::getpid() };
    cmd.process_group(0);
    // SAFETY: between fork and exec the closure makes two system calls
    // (async-signal-safe) on a value read before the fork.
    unsafe {
        cmd.pre_exec(move || {
            if libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM as libc::c_ulong) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            if libc::getppid() != parent {
                return Err(std::io::Error::other("its parent has exited"));
            }
            Ok(())
        });
    }
}

/// Sends `sig` to the process group that process `pid` leads (a child started with
/// [`dies_with_parent`]), and to `pid` itself should it have left the group.
pub fn kill_group(pid: u32, sig: i32) {
    let Ok(pid) = i32::try_from(pid) else {
        return;
    };
    if pid <= 0 {
        return;
    }
    // SAFETY: signalling a process group and a process by id
    unsafe {
        libc::kill(-pid, sig);
        libc::kill(pid, sig);
    }
}

/// Whether process `pid` exists (and is not a zombie).
pub fn alive(pid: u32) -> bool {
    std::fs::read_to_string(format!("/proc/{pid}/stat"))
        .ok()
        .and_then(|s| {
            let rest = &s[s.rfind(')')? + 2..];
            rest.split_whitespace()
                .next()
                .map(|st| st != "Z" && st != "X")
        })
        .unwrap_or(false)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_child_leads_its_own_group_and_the_group_is_killed() {
        // (its death with its parent is tested on the real stack: tests/faults.rs)
        let mut cmd = Command::new("sleep");
        cmd.arg("30");
        dies_with_parent(&mut cmd);
        let mut child = cmd.spawn().unwrap();
        let pid = child.id();
        assert!(alive(pid));
        // its own group: the group id is its pid
        // SAFETY: getpgid of a child
        assert_eq!(unsafe { libc::getpgid(pid as i32) }, pid as i32);
        kill_group(pid, libc::SIGTERM);
        let st = child.wait().unwrap();
        assert!(!st.success());
        assert!(!alive(pid));
    }

    #[test]
    fn names() {
        assert_eq!(name(libc::SIGTERM), "SIGTERM");
        assert_eq!(name(64), "signal 64");
        assert!(!alive(u32::MAX));
    }
}
