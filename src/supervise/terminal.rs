//! The progress line on a terminal, with every other line of the run above it.
//!
//! `fleet up` redraws one progress line at the bottom of the terminal. Its children share
//! its standard error, and a line one of them (or the supervisor's own log) wrote while the
//! progress line stood was glued onto the end of it. While a [`Screen`] lives, standard
//! error (descriptor 2, which every child inherits) is the write end of a pipe; one thread
//! reads whole lines from it and writes each above the progress line, then draws the
//! progress line again. Every process writes a line in one `write`, and a pipe keeps writes
//! of up to 4 KiB whole, so lines of different processes never mix.

use std::io::{BufRead, BufReader, Write};
use std::os::fd::{AsFd, OwnedFd};
use std::sync::{mpsc, Arc, Mutex};
use std::time::Duration;

/// What is on the terminal: where it is, and the progress line last drawn.
struct Terminal {
    out: std::fs::File,
    progress: String,
}

impl Terminal {
    fn line(&mut self, line: &str) {
        let _ = write!(self.out, "\r\x1b[2K{line}\n{}", self.progress);
    }

    fn progress(&mut self, text: String) {
        self.progress = text;
        let _ = write!(self.out, "\r\x1b[2K{}", self.progress);
    }
}

/// Standard error relayed above a progress line; put back as it was on drop.
pub struct Screen {
    terminal: Arc<Mutex<Terminal>>,
    /// Descriptor 2 as it was before.
    saved: OwnedFd,
    /// Says when the relay has read the last line (every writer has closed the pipe).
    drained: mpsc::Receiver<()>,
}

impl Screen {
    /// Puts the pipe in place of standard error and starts the relay.
    pub fn start() -> std::io::Result<Self> {
        let (reader, writer) = std::io::pipe()?;
        // A copy of the terminal, close-on-exec, so children do not inherit it behind the
        // relay's back.
        let saved = std::io::stderr().as_fd().try_clone_to_owned()?;
        let out = std::fs::File::from(saved.try_clone()?);
        // Descriptor 2 itself becomes the pipe's write end (dup2 leaves it inheritable), not
        // only the children's: the supervisor's own log lines must pass above the progress
        // line too, and they go to descriptor 2 wherever they come from.
        rustix::stdio::dup2_stderr(&writer)?;
        drop(writer);
        let terminal = Arc::new(Mutex::new(Terminal {
            out,
            progress: String::new(),
        }));
        let (done, drained) = mpsc::channel();
        let relay = Arc::clone(&terminal);
        let spawned = std::thread::Builder::new()
            .name("stderr-relay".to_string())
            .spawn(move || {
                let mut reader = BufReader::new(reader);
                let mut buf = Vec::new();
                loop {
                    buf.clear();
                    match reader.read_until(b'\n', &mut buf) {
                        Ok(0) | Err(_) => break,
                        Ok(_) => {
                            let text = String::from_utf8_lossy(&buf);
                            let line = text.trim_end_matches(['\n', '\r']);
                            if let Ok(mut t) = relay.lock() {
                                t.line(line);
                            }
                        }
                    }
                }
                let _ = done.send(());
            });
        let screen = Self {
            terminal,
            saved,
            drained,
        };
        // On failure `screen` drops here and puts standard error back.
        spawned?;
        Ok(screen)
    }

    /// Draws the progress line again with `text`.
    pub fn progress(&self, text: String) {
        if let Ok(mut t) = self.terminal.lock() {
            t.progress(text);
        }
    }
}

impl Drop for Screen {
    fn drop(&mut self) {
        let _ = std::io::stderr().flush();
        // Descriptor 2 is the terminal again, and the pipe's write end it held is closed.
        let _ = rustix::stdio::dup2_stderr(&self.saved);
        // The relay reads on until the children that still hold the pipe are gone; those
        // are ended before the screen is, so this waits only for the lines in flight.
        let _ = self.drained.recv_timeout(Duration::from_secs(1));
        if let Ok(mut t) = self.terminal.lock() {
            let _ = writeln!(t.out);
            t.progress.clear();
        }
    }
}
