//! The echo process's half of `hop` and `sweep` (the hidden `echo` subcommand). The measuring
//! side starts it through `echo_process`.

use super::echo_process::EchoKind;
use super::iceoryx::{bytes_inbox, transport};
use super::names;
use super::socket::{read_message, write_message, WireFrame};
use anyhow::{Context, Result};
use ipc::{Header, IdleStrategy, Receiver, Sender, ServeOptions, TactileFrame};
use std::os::unix::net::UnixListener;
use std::path::Path;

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
        EchoKind::Wakeup => anyhow::bail!("the wake-up echo is `wakeup::echo` (needs --wake)"),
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
