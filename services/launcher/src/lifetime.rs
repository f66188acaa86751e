//! The children's lifetime is bound to the launcher's: each child asks the kernel for SIGTERM
//! when the launcher dies, however it dies (`PR_SET_PDEATHSIG`, SIGKILL included), and runs
//! in a process group of its own, so that Ctrl-C in a terminal (SIGINT to the foreground
//! group) reaches the launcher alone, which then stops the children in order.

use std::os::unix::process::CommandExt;
use std::process::Command;

/// Sets up `command` so that its process ends with the launcher and ignores the terminal's
/// Ctrl-C (the launcher handles that).
#[allow(unsafe_code)]
pub fn bind_to_launcher(command: &mut Command) {
    let launcher = std::process::id() as libc::pid_t;
    // SAFETY: the closure runs in the child between fork and exec and calls only
    // async-signal-safe system calls (prctl, getppid, setpgid, _exit); it allocates nothing.
    unsafe {
        command.pre_exec(move || {
            if libc::prctl(
                libc::PR_SET_PDEATHSIG,
                libc::SIGTERM as libc::c_ulong,
                0,
                0,
                0,
            ) != 0
            {
                return Err(std::io::Error::last_os_error());
            }
            // The launcher died between fork and prctl: no signal will come, so end now.
            if libc::getppid() != launcher {
                libc::_exit(0);
            }
            if libc::setpgid(0, 0) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            Ok(())
        });
    }
}

/// Sends SIGTERM to a child.
#[allow(unsafe_code)]
pub fn terminate(pid: u32) {
    // SAFETY: kill(2) with a pid the launcher started (and has not reaped yet).
    unsafe {
        libc::kill(pid as libc::pid_t, libc::SIGTERM);
    }
}
