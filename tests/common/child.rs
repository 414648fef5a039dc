//! Child processes a test starts, waits on by what they print to stderr,
//! and stops with SIGTERM: [`Logger`] (`ads-gateway log`, stderr read line by
//! line in a thread) and [`Daemon`] (any command, stderr in a file kept for
//! post-mortems). Both kill the child when dropped, so a failing test leaves
//! no process behind. And [`run_to_end`] for a command that must succeed.

use std::fs::File;
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Output, Stdio};
use std::sync::mpsc::{self, Receiver};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use nix::sys::signal::Signal;

use super::exe::gateway_exe;
use super::vcan::IFACE;

/// Guards against a hang only (a log line that never comes); no test judges
/// speed.
pub const HANG_GUARD: Duration = Duration::from_secs(300);
/// How long a [`Daemon`] may take to say it is ready or to exit; a hang
/// guard too.
pub const STARTUP_TIMEOUT: Duration = Duration::from_secs(60);

/// Runs `command` to the end; it must succeed (`what` and its stderr go into
/// the failure message). Returns its output.
pub fn run_to_end(mut command: Command, what: &str) -> Output {
    let output = command.output().unwrap();
    assert!(
        output.status.success(),
        "{what} failed ({}): {}",
        output.status,
        String::from_utf8_lossy(&output.stderr)
    );
    output
}

fn send_signal(child: &Child, signal: Signal) {
    let pid = nix::unistd::Pid::from_raw(child.id() as i32);
    nix::sys::signal::kill(pid, signal).unwrap();
}

/// A running `ads-gateway log`, with its stderr collected line by line.
#[derive(Debug)]
pub struct Logger {
    child: Child,
    lines: Receiver<String>,
    seen: Vec<String>,
    stderr_reader: Option<JoinHandle<()>>,
}

impl Logger {
    /// Starts a logger on vcan0 writing `out`, and waits until it listens.
    pub fn start(out: &Path) -> Self {
        Self::start_with(out, &[])
    }

    /// As [`Logger::start`], with more command-line options.
    pub fn start_with(out: &Path, options: &[&str]) -> Self {
        let mut child = Command::new(gateway_exe())
            .args(["log", "--iface", IFACE, "--out"])
            .arg(out)
            .args(options)
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let stderr = child.stderr.take().unwrap();
        let (tx, lines) = mpsc::channel();
        let stderr_reader = std::thread::spawn(move || {
            for line in BufReader::new(stderr).lines().map_while(Result::ok) {
                eprintln!("    [logger] {line}");
                if tx.send(line).is_err() {
                    break;
                }
            }
        });
        let mut logger = Logger {
            child,
            lines,
            seen: Vec::new(),
            stderr_reader: Some(stderr_reader),
        };
        logger.wait_for("listening on vcan0");
        logger
    }

    /// Waits for a stderr line containing `needle` (lines seen before count).
    pub fn wait_for(&mut self, needle: &str) {
        if !self.says_within(needle, HANG_GUARD) {
            panic!(
                "logger never said {needle:?}; it said:\n{}",
                self.seen.join("\n")
            );
        }
    }

    /// Whether a stderr line containing `needle` comes within `wait` (lines
    /// seen before count).
    pub fn says_within(&mut self, needle: &str, wait: Duration) -> bool {
        let deadline = Instant::now() + wait;
        while !self.seen.iter().any(|l| l.contains(needle)) {
            let left = deadline.saturating_duration_since(Instant::now());
            match self.lines.recv_timeout(left) {
                Ok(line) => self.seen.push(line),
                Err(_) => return false,
            }
        }
        true
    }

    pub fn signal(&self, signal: Signal) {
        send_signal(&self.child, signal);
    }

    /// SIGTERM (the logger drains its socket and flushes), wait for the
    /// exit; returns the status and all stderr lines.
    pub fn stop(mut self) -> (ExitStatus, Vec<String>) {
        self.signal(Signal::SIGTERM);
        let status = self.child.wait().unwrap();
        if let Some(reader) = self.stderr_reader.take() {
            reader.join().unwrap();
        }
        self.seen.extend(self.lines.try_iter());
        (status, std::mem::take(&mut self.seen))
    }
}

impl Drop for Logger {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// A background process with its stderr in `DIR/NAME.err`.
#[derive(Debug)]
pub struct Daemon {
    name: &'static str,
    child: Option<Child>,
    stderr_path: PathBuf,
}

impl Daemon {
    pub fn spawn(name: &'static str, mut command: Command, dir: &Path) -> Self {
        let stderr_path = dir.join(format!("{name}.err"));
        let stderr = File::create(&stderr_path).unwrap();
        let child = command
            .stdout(Stdio::null())
            .stderr(Stdio::from(stderr))
            .spawn()
            .unwrap();
        Daemon {
            name,
            child: Some(child),
            stderr_path,
        }
    }

    pub fn stderr(&self) -> String {
        std::fs::read_to_string(&self.stderr_path).unwrap_or_default()
    }

    /// Waits until stderr contains `needle`; fails if the process exits first.
    pub fn wait_for(&mut self, needle: &str) {
        let deadline = Instant::now() + STARTUP_TIMEOUT;
        while !self.stderr().contains(needle) {
            if let Some(status) = self.child.as_mut().unwrap().try_wait().unwrap() {
                panic!("{} exited ({status}): {}", self.name, self.stderr());
            }
            assert!(
                Instant::now() < deadline,
                "{} never said `{needle}`: {}",
                self.name,
                self.stderr()
            );
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    /// Sends `signal` (SIGHUP, say) and lets the process run on.
    pub fn signal(&self, signal: Signal) {
        send_signal(self.child.as_ref().unwrap(), signal);
    }

    /// The process id (to name the files it makes).
    pub fn pid(&self) -> u32 {
        self.child.as_ref().unwrap().id()
    }

    /// Whether the process is still running.
    pub fn is_running(&mut self) -> bool {
        self.child.as_mut().unwrap().try_wait().unwrap().is_none()
    }

    /// SIGKILL, then waits for the exit; returns stderr.
    pub fn kill(mut self) -> String {
        let mut child = self.child.take().unwrap();
        child.kill().unwrap();
        child.wait().unwrap();
        self.stderr()
    }

    /// SIGTERM, then waits for the exit; returns the status and stderr.
    pub fn terminate(mut self) -> (ExitStatus, String) {
        let mut child = self.child.take().unwrap();
        send_signal(&child, Signal::SIGTERM);
        let deadline = Instant::now() + STARTUP_TIMEOUT;
        loop {
            if let Some(status) = child.try_wait().unwrap() {
                return (status, self.stderr());
            }
            if Instant::now() > deadline {
                let _ = child.kill();
                panic!(
                    "{} did not exit after SIGTERM: {}",
                    self.name,
                    self.stderr()
                );
            }
            std::thread::sleep(Duration::from_millis(20));
        }
    }
}

impl Drop for Daemon {
    fn drop(&mut self) {
        if let Some(child) = &mut self.child {
            let _ = child.kill();
            let _ = child.wait();
        }
    }
}

/// The number on the line of a daemon's end-of-run summary (stderr) that
/// starts with `label`.
pub fn summary_value(stderr: &str, label: &str) -> u64 {
    let line = stderr
        .lines()
        .find(|l| l.trim_start().starts_with(label))
        .unwrap_or_else(|| panic!("no `{label}` in the summary: {stderr}"));
    line.split_whitespace()
        .find_map(|w| w.parse().ok())
        .unwrap_or_else(|| panic!("no number in `{line}`"))
}
