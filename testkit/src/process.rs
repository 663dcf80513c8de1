//! A binary under test as a process: killed when dropped, so that a failing
//! test leaves no server or agent running behind it.

use std::io::BufRead as _;
use std::process::{Child, ChildStdout, Command, Output, Stdio};

/// A running child process, killed and reaped when dropped.
#[derive(Debug)]
pub struct Running {
    child: Option<Child>,
    stdout: Option<std::io::BufReader<ChildStdout>>,
}

impl Running {
    /// Starts `command` with its standard output piped, for
    /// [`Running::line`].
    ///
    /// # Panics
    /// When the binary does not start.
    pub fn spawn(command: &mut Command) -> Self {
        let mut child = command
            .stdout(Stdio::piped())
            .spawn()
            .expect("the binary starts");
        let stdout = child.stdout.take().map(std::io::BufReader::new);
        Self {
            child: Some(child),
            stdout,
        }
    }

    /// The process id.
    ///
    /// # Panics
    /// After [`Running::terminate`].
    pub fn id(&self) -> u32 {
        self.child.as_ref().expect("running").id()
    }

    /// The next line it writes to standard output, without its newline;
    /// empty when it closed its output.
    ///
    /// # Panics
    /// When its output cannot be read.
    pub fn line(&mut self) -> String {
        let mut line = String::new();
        if let Some(stdout) = &mut self.stdout {
            stdout.read_line(&mut line).expect("its standard output");
        }
        line.trim_end().to_owned()
    }

    /// SIGKILL, and waits until it is gone: a crash, as far as it knows.
    ///
    /// # Panics
    /// When it cannot be waited for.
    pub fn kill(&mut self) {
        if let Some(mut child) = self.child.take() {
            let _ = child.kill();
            child.wait().expect("the killed process is reaped");
        }
    }

    /// SIGTERM, as systemd or a user's ^C would stop it, and what it then
    /// wrote and exited with.
    ///
    /// # Panics
    /// When the signal cannot be sent or the process waited for.
    pub fn terminate(mut self) -> Output {
        let child = self.child.take().expect("running");
        let sent = Command::new("kill")
            .args(["-TERM", &child.id().to_string()])
            .status()
            .expect("kill runs");
        assert!(sent.success(), "SIGTERM to {}", child.id());
        let mut out = child.wait_with_output().expect("the process is reaped");
        if let Some(mut stdout) = self.stdout.take() {
            std::io::Read::read_to_end(&mut stdout, &mut out.stdout).expect("its standard output");
        }
        out
    }
}

impl Drop for Running {
    fn drop(&mut self) {
        self.kill();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_process_is_read_line_by_line_and_gone_when_dropped() {
        let mut sleeper = Running::spawn(Command::new("sh").args(["-c", "echo ready; sleep 30"]));
        assert_eq!(sleeper.line(), "ready");
        let pid = sleeper.id();
        drop(sleeper);
        let alive = Command::new("kill")
            .args(["-0", &pid.to_string()])
            .stderr(Stdio::null())
            .status()
            .expect("kill runs");
        assert!(!alive.success(), "{pid} still runs");
    }

    #[test]
    fn terminate_returns_what_it_wrote_and_how_it_ended() {
        let mut trapper = Running::spawn(Command::new("sh").args([
            "-c",
            "trap 'echo stopping; exit 3' TERM; echo ready; while true; do sleep 0.05; done",
        ]));
        assert_eq!(trapper.line(), "ready");
        let out = trapper.terminate();
        assert_eq!(out.status.code(), Some(3));
        assert_eq!(String::from_utf8_lossy(&out.stdout), "stopping\n");
    }
}
