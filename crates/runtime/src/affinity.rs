//! CPU affinity of the deployment's processes (`[supervisor] placement` and
//! `[supervisor.cpus]`): the CPUs this process may use, the one CPU a `one-cpu`
//! deployment runs on, and pinning a child before it executes.

use std::os::unix::process::CommandExt;
use std::process::Command;

/// The CPUs this process may run on (its affinity mask), in order.
pub fn allowed() -> Result<Vec<usize>, String> {
    // SAFETY: a zeroed cpu_set_t is a valid empty set; the call fills it.
    let mut set: libc::cpu_set_t = unsafe { std::mem::zeroed() };
    let r = unsafe { libc::sched_getaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &mut set) };
    if r != 0 {
        return Err(format!(
            "cannot read the CPU affinity: {}",
            std::io::Error::last_os_error()
        ));
    }
    Ok((0..crate::supervision::MAX_CPUS)
        .filter(|&c| unsafe { libc::CPU_ISSET(c, &set) })
        .collect())
}

/// The CPU a `one-cpu` deployment runs on: one of `allowed`, chosen by `salt` (the
/// supervisor's pid), so that deployments started side by side spread over the CPUs.
pub fn pick(allowed: &[usize], salt: u32) -> Option<usize> {
    (!allowed.is_empty()).then(|| allowed[salt as usize % allowed.len()])
}

/// Checks that `cpus` (from `key`) are all CPUs this process may use.
pub fn check(key: &str, cpus: &[usize], allowed: &[usize]) -> Result<(), String> {
    match cpus.iter().find(|c| !allowed.contains(c)) {
        Some(c) => Err(format!(
            "{key}: CPU {c} is not one this machine lets the deployment use ({})",
            list(allowed)
        )),
        None => Ok(()),
    }
}

/// `cmd`'s process runs on `cpus` only, from before it executes.
pub fn pin(cmd: &mut Command, cpus: &[usize]) {
    // SAFETY: a zeroed cpu_set_t is a valid empty set.
    let mut set: libc::cpu_set_t = unsafe { std::mem::zeroed() };
    for &c in cpus {
        unsafe { libc::CPU_SET(c, &mut set) };
    }
    // SAFETY: between fork and exec the closure only makes one system call
    // (async-signal-safe) on a set built before the fork.
    unsafe {
        cmd.pre_exec(move || {
            if libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            Ok(())
        });
    }
}

fn list(cpus: &[usize]) -> String {
    cpus.iter()
        .map(|c| c.to_string())
        .collect::<Vec<_>>()
        .join(", ")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn this_process_may_use_some_cpu() {
        let a = allowed().unwrap();
        assert!(!a.is_empty());
        assert!(a.windows(2).all(|w| w[0] < w[1]));
    }

    #[test]
    fn pick_spreads_by_salt_over_the_allowed_cpus() {
        assert_eq!(pick(&[], 7), None);
        assert_eq!(pick(&[2, 5], 0), Some(2));
        assert_eq!(pick(&[2, 5], 1), Some(5));
        assert_eq!(pick(&[2, 5], 4), Some(2));
    }

    #[test]
    fn a_cpu_outside_the_mask_is_named() {
        assert!(check("k", &[0, 1], &[0, 1]).is_ok());
        let e = check("supervisor.cpus.logger", &[1, 7], &[0, 1]).unwrap_err();
        assert_eq!(
            e,
            "supervisor.cpus.logger: CPU 7 is not one this machine lets the deployment use (0, 1)"
        );
    }

    #[test]
    fn a_pinned_child_runs_on_its_cpu_only() {
        let a = allowed().unwrap();
        let cpu = *a.last().unwrap();
        let mut cmd = Command::new("sh");
        cmd.args(["-c", "grep Cpus_allowed_list /proc/self/status"]);
        pin(&mut cmd, &[cpu]);
        let out = cmd.output().unwrap();
        let text = String::from_utf8_lossy(&out.stdout);
        assert_eq!(
            text.split_whitespace().last(),
            Some(cpu.to_string().as_str()),
            "{text}"
        );
    }
}
