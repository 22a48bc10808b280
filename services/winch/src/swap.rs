//! `winch swap estimator --winch N [--binary PATH]`: a new estimator generation takes
//! over from the running one while the deployment runs. The supervisor starts it; it
//! warms up from the old one's state; the controller switches when it speaks; the old
//! one exits. Meanwhile this command watches the winch's shaft commands and reports
//! the largest estimate age any control cycle saw.

use msgs::{topic, ServoCmd, NO_STAMP};
use runtime::supervision::{SwapRequest, SwapResult};
use std::path::PathBuf;
use std::time::{Duration, Instant};

/// Options of `winch swap`.
#[derive(clap::Args)]
pub struct SwapArgs {
    /// What to swap: `estimator`.
    pub service: String,
    /// The winch.
    #[arg(long)]
    pub winch: usize,
    /// The new generation's binary (default: the running one's).
    #[arg(long)]
    pub binary: Option<PathBuf>,
    /// The run directory (default: the one running deployment of this machine).
    #[arg(long)]
    pub run: Option<PathBuf>,
}

/// Runs it.
pub fn run(a: &SwapArgs) -> Result<(), String> {
    if a.service != msgs::ServiceKind::Estimator.binary() {
        return Err(format!(
            "swap {}: only the estimator can be swapped while it runs (`winch swap estimator --winch N`)",
            a.service
        ));
    }
    let dir = crate::status::pick(&a.run)?;
    let status = crate::status::read(&dir)?;
    if !status.running {
        return Err(format!("{}: the deployment has ended", dir.display()));
    }
    let binary = match &a.binary {
        Some(b) => Some(
            std::fs::canonicalize(b)
                .map_err(|e| format!("--binary {}: {e}", b.display()))?
                .display()
                .to_string(),
        ),
        None => None,
    };
    // join the deployment's namespace to watch the winch's commands
    std::env::set_var(runtime::ENV_PREFIX, &status.iox_prefix);
    std::env::set_var(runtime::ENV_ROOT, &status.iox_root);
    let node = runtime::create_node("swap")?;
    let cmds = runtime::Sub::<ServoCmd>::new(&node, &topic::winch(a.winch, topic::SERVO_CMD))?;
    let requests = dir.join("requests");
    std::fs::create_dir_all(&requests)
        .map_err(|e| format!("{}: cannot create: {e}", requests.display()))?;
    let id = format!("swap-{}-{}", std::process::id(), runtime::clock::now_ns());
    let req = SwapRequest {
        service: a.service.clone(),
        winch: a.winch,
        binary,
    };
    let tmp = requests.join(format!("{id}.tmp"));
    std::fs::write(
        &tmp,
        serde_json::to_string(&req).map_err(|e| e.to_string())?,
    )
    .map_err(|e| format!("{}: cannot write: {e}", tmp.display()))?;
    std::fs::rename(&tmp, requests.join(format!("{id}.request.json")))
        .map_err(|e| format!("{}: cannot write: {e}", requests.display()))?;
    let result_file = requests.join(format!("{id}.result.json"));
    let started = Instant::now();
    let mut watch = Watch::default();
    let result: SwapResult = loop {
        while let Some(c) = cmds.receive()? {
            watch.see(&c);
        }
        if let Ok(text) = std::fs::read_to_string(&result_file) {
            break serde_json::from_str(&text)
                .map_err(|e| format!("{}: {e}", result_file.display()))?;
        }
        if started.elapsed() > Duration::from_secs(30) {
            return Err("the supervisor did not answer the swap within 30 s".into());
        }
        std::thread::sleep(Duration::from_millis(1));
    };
    // a few cycles after the old one left, to see the new one carry on
    let until = Instant::now() + Duration::from_millis(200);
    while Instant::now() < until {
        while let Some(c) = cmds.receive()? {
            watch.see(&c);
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    let td = 1.0 / crate::status::rate_hz(&dir)?;
    if result.ok {
        println!(
            "estimator[{}]: generation {} → {} (pid {}) in {:.2} s; {}",
            a.winch,
            result.from_generation,
            result.to_generation,
            result.pid,
            result.took_s,
            result.message
        );
    }
    println!(
        "  controller switched at cycle {}; {} cycles watched, largest estimate age {} cycles ({:.1} ms), {} cycles on the offline parameters",
        watch
            .switched_at
            .map_or("-".to_string(), |k| k.to_string()),
        watch.cycles,
        watch.max_age,
        watch.max_age as f64 * td * 1e3,
        watch.offline
    );
    if !result.ok {
        return Err(format!(
            "swap of estimator[{}] failed: {}",
            a.winch, result.message
        ));
    }
    if watch.switched_at.is_none() {
        return Err("the controller never used the new generation".into());
    }
    Ok(())
}

/// What the shaft commands show of the estimates they used.
#[derive(Default, Debug)]
struct Watch {
    cycles: u64,
    max_age: u64,
    offline: u64,
    generation: Option<u64>,
    switched_at: Option<u64>,
}

impl Watch {
    fn see(&mut self, c: &ServoCmd) {
        self.cycles += 1;
        if c.estimate_stamp == NO_STAMP {
            self.offline += 1;
        } else {
            self.max_age = self.max_age.max(c.stamp.saturating_sub(c.estimate_stamp));
        }
        if let Some(g) = self.generation {
            if c.estimate_generation > g && self.switched_at.is_none() {
                self.switched_at = Some(c.stamp);
            }
        }
        self.generation = Some(
            self.generation
                .map_or(c.estimate_generation, |g| g.min(c.estimate_generation)),
        );
    }
}
