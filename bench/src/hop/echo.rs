//! The echo process's half of `hop` and `sweep` (the hidden `echo` subcommand), and the
//! handle that starts it from the measuring side and stops it.

use super::iceoryx::{bytes_inbox, transport};
use super::names;
use super::socket::{read_message, write_message, WireFrame};
use anyhow::{bail, Context, Result};
use ipc::{Header, IdleStrategy, Receiver, Sender, ServeOptions, TactileFrame};
use std::os::unix::net::UnixListener;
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
}

/// The echo process: answers until SIGTERM (iceoryx2) or the end of the stream (socket).
pub fn echo(kind: EchoKind, idle: IdleStrategy, prefix: &str, socket: Option<&Path>) -> Result<()> {
    let options = ServeOptions { idle, tick: None };
    let [ping, pong, bytes, ack] = names(prefix);
    match kind {
        EchoKind::Frames => {
            let (node, _) = ipc::open_node(prefix)?;
            let rx: Receiver<TactileFrame> = Receiver::open(&node, &ping)?;
            let tx: Sender<TactileFrame> = Sender::open(&node, &pong)?;
            ipc::serve(&[&rx], options, || {
                rx.for_each(|f| tx.send(*f))?;
                Ok(())
            })?;
        }
        EchoKind::Bytes => {
            let (node, _) = ipc::open_node(prefix)?;
            let rx = bytes_inbox(&node, &bytes)?;
            let tx: Sender<Header> = Sender::open(&node, &ack)?;
            ipc::serve(&[&rx], options, || {
                while let Some(sample) = rx
                    .subscriber
                    .receive()
                    .map_err(|e| transport("receive", &e))?
                {
                    // Read in place: the sequence number at the front, a byte at the end.
                    let p = sample.payload();
                    let seq = u32::from_le_bytes([p[0], p[1], p[2], p[3]]);
                    let last = p[p.len() - 1] as u32;
                    tx.send(Header {
                        seq,
                        _reserved: last,
                        ..Header::default()
                    })?;
                }
                Ok(())
            })?;
        }
        EchoKind::SocketFrames | EchoKind::SocketBytes => {
            let socket = socket.context("a socket echo needs --socket")?;
            let listener = UnixListener::bind(socket)
                .with_context(|| format!("binding {}", socket.display()))?;
            println!("ready");
            let (mut stream, _) = listener.accept()?;
            let mut buf = Vec::new();
            while read_message(&mut stream, &mut buf)? {
                if kind == EchoKind::SocketFrames {
                    let wire: WireFrame = postcard::from_bytes(&buf)?;
                    let frame = wire.to_frame();
                    write_message(&mut stream, &postcard::to_stdvec(&WireFrame::from(&frame))?)?;
                } else {
                    let mut reply = [0u8; 8];
                    reply[..4].copy_from_slice(&buf[..4]);
                    reply[4] = buf[buf.len() - 1];
                    write_message(&mut stream, &reply)?;
                }
            }
        }
    }
    Ok(())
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

    /// SIGTERM, so that the echo leaves iceoryx2's records clean (dropping kills it).
    pub(super) fn stop(self) -> Result<()> {
        match self.process.terminate()? {
            Some(0) => Ok(()),
            code => bail!("the echo process exited with {code:?}"),
        }
    }
}
