//! The measuring side's handle on the echo process: which half it runs (`EchoKind`), started
//! as this benchmark binary's hidden `echo` subcommand and stopped cleanly. Apart from
//! `echo` (the process's own half), so that the transports' modules and the echo's do not
//! lean on each other.

use anyhow::{bail, Result};
use ipc::IdleStrategy;
use std::path::Path;

/// The echo process's half of a benchmark (the hidden `echo` subcommand).
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum EchoKind {
    /// TactileFrames back over iceoryx2.
    Frames,
    /// TactileFrames back over a Unix socket, postcard both ways.
    SocketFrames,
    /// Byte payloads over iceoryx2, acknowledged.
    Bytes,
    /// Byte payloads over a Unix socket, acknowledged.
    SocketBytes,
    /// TactileFrames back over raw iceoryx2 ports, waiting as `--wake` says.
    Wakeup,
}

/// The echo process of a run, killed and cleaned up when dropped.
pub(super) struct EchoProcess {
    pub(super) process: ipc::testing::ServiceProcess,
}

impl EchoProcess {
    pub(super) fn start(
        kind: EchoKind,
        idle: IdleStrategy,
        prefix: &str,
        socket: &Path,
    ) -> Result<Self> {
        let exe = std::env::current_exe()?;
        let kind_arg = match kind {
            EchoKind::Frames => "frames",
            EchoKind::SocketFrames => "socket-frames",
            EchoKind::Bytes => "bytes",
            EchoKind::SocketBytes => "socket-bytes",
            EchoKind::Wakeup => "wakeup",
        };
        let idle_arg = idle.to_string();
        let socket_arg = socket.display().to_string();
        let mut args = vec![
            "echo", "--kind", kind_arg, "--idle", &idle_arg, "--prefix", prefix,
        ];
        if !socket_arg.is_empty() {
            args.extend(["--socket", socket_arg.as_str()]);
        }
        let process =
            ipc::testing::ServiceProcess::start(&exe.display().to_string(), &args, prefix)?;
        Ok(EchoProcess { process })
    }

    /// The echo of the wake-up rows: raw ports, waiting by `wake` (a `WakeUp::arg`).
    pub(super) fn start_wakeup(wake: &str, prefix: &str) -> Result<Self> {
        let exe = std::env::current_exe()?;
        let args = [
            "echo", "--kind", "wakeup", "--wake", wake, "--prefix", prefix,
        ];
        let process =
            ipc::testing::ServiceProcess::start(&exe.display().to_string(), &args, prefix)?;
        Ok(EchoProcess { process })
    }

    /// SIGTERM, so that the echo leaves iceoryx2's records clean (dropping kills it).
    pub(super) fn stop(self) -> Result<()> {
        match self.process.terminate()? {
            Some(0) => Ok(()),
            code => bail!("the echo process exited with {code:?}"),
        }
    }
}
