//! What the CLI tests share: a `servo-bus emulate` child on a pty.

use std::io::{BufRead, BufReader};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc;
use std::thread;
use std::time::Duration;

/// The `servo-bus` binary of this build.
pub const BIN: &str = env!("CARGO_BIN_EXE_servo-bus");

/// A running `servo-bus emulate`, killed on drop.
pub struct Emulate {
    /// The child process.
    pub child: Child,
    /// The pty it serves, as it printed it.
    pub path: String,
}

impl Emulate {
    /// Starts `servo-bus emulate ARGS` and waits at most `limit` for its pty path.
    pub fn start(args: &[&str], limit: Duration) -> Emulate {
        let mut child = Command::new(BIN)
            .arg("emulate")
            .args(args)
            .stdout(Stdio::piped())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        let stdout = child.stdout.take().unwrap();
        let (tx, rx) = mpsc::channel();
        thread::spawn(move || {
            let mut line = String::new();
            let _ = BufReader::new(stdout).read_line(&mut line);
            let _ = tx.send(line);
        });
        let line = rx
            .recv_timeout(limit)
            .expect("emulate printed its pty path");
        let path = line.trim().to_owned();
        assert!(path.starts_with("/dev/"), "{path:?}");
        Emulate { child, path }
    }
}

impl Drop for Emulate {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}
