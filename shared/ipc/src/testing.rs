//! Help for tests that start real pipeline processes: a unique prefix per test, a child that
//! is killed and cleaned up even when the test panics.

use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Child, Command, Stdio};

/// A prefix no other test (or test run) uses.
pub fn unique_prefix(tag: &str) -> String {
    use std::sync::atomic::{AtomicU32, Ordering};
    static NEXT: AtomicU32 = AtomicU32::new(0);
    format!(
        "tgrasp_{tag}_{}_{}",
        std::process::id(),
        NEXT.fetch_add(1, Ordering::Relaxed)
    )
}

/// A started pipeline process. Dropping it kills the process if it still runs and removes
/// the pipeline's shared-memory files.
#[derive(Debug)]
pub struct ServiceProcess {
    child: Option<Child>,
    prefix: String,
}

impl ServiceProcess {
    /// Starts `exe` with `args` and waits for its `ready` line.
    pub fn start(exe: &str, args: &[&str], prefix: &str) -> std::io::Result<Self> {
        let mut child = Command::new(exe)
            .args(args)
            .stdout(Stdio::piped())
            // TGRASP_CHILD_STDERR=1 shows the child's log, for a test or bench that fails.
            .stderr(if std::env::var_os("TGRASP_CHILD_STDERR").is_some() {
                Stdio::inherit()
            } else {
                Stdio::null()
            })
            .spawn()?;
        let mut line = String::new();
        if let Some(out) = child.stdout.take() {
            BufReader::new(out).read_line(&mut line)?;
        }
        let process = ServiceProcess {
            child: Some(child),
            prefix: prefix.to_string(),
        };
        if line.trim() != "ready" {
            return Err(std::io::Error::other(format!(
                "{exe} did not get ready (said {line:?})"
            )));
        }
        Ok(process)
    }

    /// The process id.
    pub fn pid(&self) -> u32 {
        self.child.as_ref().map_or(0, |c| c.id())
    }

    /// Sends SIGTERM and waits: the exit code.
    pub fn terminate(mut self) -> std::io::Result<Option<i32>> {
        let mut child = self
            .child
            .take()
            .ok_or_else(|| std::io::Error::other("already stopped"))?;
        Command::new("kill")
            .args(["-TERM", &child.id().to_string()])
            .status()?;
        Ok(child.wait()?.code())
    }
}

impl Drop for ServiceProcess {
    fn drop(&mut self) {
        if let Some(mut child) = self.child.take() {
            let _ = child.kill();
            let _ = child.wait();
            let _ = crate::remove_pipeline_files(Path::new("/dev/shm"), &self.prefix);
        }
    }
}

/// The processes (pids, sorted) with a subscriber on the pub-sub service `name`: who reads
/// what, for the checks that only the right process takes a service's messages.
pub fn subscriber_pids<T: std::fmt::Debug + iceoryx2::prelude::ZeroCopySend + Copy + 'static>(
    node: &crate::PipelineNode,
    name: &str,
) -> Result<Vec<u32>, crate::TransportError> {
    use iceoryx2::prelude::CallbackProgression;
    use iceoryx2::service::port_factory::PortFactory;
    let (ps, _) = crate::channel::open_services::<T>(node, name)?;
    let mut pids = Vec::new();
    ps.dynamic_config().list_subscribers(|details| {
        if let Ok(pid) = details.node_id.pid::<crate::Transport>() {
            pids.push(pid.value() as u32);
        }
        CallbackProgression::Continue
    });
    pids.sort_unstable();
    pids.dedup();
    Ok(pids)
}
