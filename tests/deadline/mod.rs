//! Running a binary from a test with a deadline: a child that hangs is killed and the test
//! fails, naming the command, instead of hanging the whole `cargo test` until CI's limit.

use std::io::Read;
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

/// Far beyond what any of these commands takes (seconds), even with two cores shared by
/// several builds: reaching it means the command hangs.
pub const DEADLINE: Duration = Duration::from_secs(300);

/// [`Command::output`] with [`DEADLINE`]: standard input empty, standard output and error
/// captured.
#[allow(dead_code)] // not every test file that includes this module calls both
pub fn output(command: &mut Command) -> Output {
    output_within(command, DEADLINE)
}

/// [`Command::output`] that kills the child and panics if it has not ended after
/// `deadline`.
pub fn output_within(command: &mut Command, deadline: Duration) -> Output {
    let mut child = command
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap_or_else(|e| panic!("cannot start {command:?}: {e}"));
    let drain = |pipe: Option<Box<dyn Read + Send>>| {
        std::thread::spawn(move || {
            let mut bytes = Vec::new();
            if let Some(mut pipe) = pipe {
                let _ = pipe.read_to_end(&mut bytes);
            }
            bytes
        })
    };
    let stdout = drain(
        child
            .stdout
            .take()
            .map(|p| Box::new(p) as Box<dyn Read + Send>),
    );
    let stderr = drain(
        child
            .stderr
            .take()
            .map(|p| Box::new(p) as Box<dyn Read + Send>),
    );
    let started = Instant::now();
    let status = loop {
        match child.try_wait() {
            Ok(Some(status)) => break status,
            Ok(None) if started.elapsed() < deadline => {
                std::thread::sleep(Duration::from_millis(20))
            }
            Ok(None) => {
                let _ = child.kill();
                let _ = child.wait();
                panic!("{command:?} did not end within {deadline:?}: killed it");
            }
            Err(e) => panic!("cannot wait for {command:?}: {e}"),
        }
    };
    Output {
        status,
        stdout: stdout.join().unwrap_or_default(),
        stderr: stderr.join().unwrap_or_default(),
    }
}
