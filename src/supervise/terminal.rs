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
use std::os::fd::{AsRawFd, FromRawFd, OwnedFd};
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
        // SAFETY: fcntl(2) with F_DUPFD_CLOEXEC takes and returns plain descriptors and
        // touches no memory; the new descriptor is owned (and closed) by `saved` below. It is
        // close-on-exec, so children do not inherit the terminal behind the relay's back.
        let fd = unsafe { libc::fcntl(2, libc::F_DUPFD_CLOEXEC, 3) };
        if fd < 0 {
            return Err(std::io::Error::last_os_error());
        }
        // SAFETY: `fd` was just returned by fcntl and nothing else owns it.
        let saved = unsafe { OwnedFd::from_raw_fd(fd) };
        let out = std::fs::File::from(saved.try_clone()?);
        // SAFETY: dup2(2) takes plain descriptors: descriptor 2 becomes the pipe's write end
        // (without close-on-exec, so children inherit it). Nothing holds a pointer into
        // the descriptor table.
        if unsafe { libc::dup2(writer.as_raw_fd(), 2) } < 0 {
            return Err(std::io::Error::last_os_error());
        }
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
        // SAFETY: as in `start`; descriptor 2 is the terminal again, and the pipe's write end
        // it held is closed.
        unsafe { libc::dup2(self.saved.as_raw_fd(), 2) };
        // The relay reads on until the children that still hold the pipe are gone; those
        // are ended before the screen is, so this waits only for the lines in flight.
        let _ = self.drained.recv_timeout(Duration::from_secs(1));
        if let Ok(mut t) = self.terminal.lock() {
            let _ = writeln!(t.out);
            t.progress.clear();
        }
    }
}
