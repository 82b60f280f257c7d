//! The trace file: one [`Trace`], bincode 2 in serde mode with the standard configuration
//! (what `fleet render` reads), no header of its own.

use std::path::Path;

use crate::trace::{Trace, TRACE_VERSION};

use super::SimError;

/// A length prefix may claim at most this much, so a corrupt file is an error instead of an
/// attempt to allocate terabytes. The same ceiling as `fleet render`.
pub const TRACE_LIMIT_BYTES: usize = 2 << 30;

pub fn encode_trace(trace: &Trace) -> Result<Vec<u8>, SimError> {
    bincode::serde::encode_to_vec(trace, bincode::config::standard())
        .map_err(|source| SimError::TraceEncode { source })
}

/// Decodes one whole trace of the current version; `origin` names the bytes in errors.
pub fn decode_trace(bytes: &[u8], origin: &str) -> Result<Trace, SimError> {
    let config = bincode::config::standard().with_limit::<TRACE_LIMIT_BYTES>();
    let (trace, read): (Trace, usize) =
        bincode::serde::decode_from_slice(bytes, config).map_err(|source| {
            SimError::TraceDecode {
                path: origin.to_string(),
                source,
            }
        })?;
    if read != bytes.len() {
        return Err(SimError::TraceTrailingBytes {
            path: origin.to_string(),
            read,
            len: bytes.len(),
        });
    }
    if trace.version != TRACE_VERSION {
        return Err(SimError::TraceVersion {
            path: origin.to_string(),
            found: trace.version,
            expected: TRACE_VERSION,
        });
    }
    Ok(trace)
}

/// Writes the trace to a temporary file beside `path` and renames it into place, so a
/// reader never sees half a trace and a crash mid-write leaves any previous file intact.
pub fn write_trace(path: &Path, trace: &Trace) -> Result<(), SimError> {
    let bytes = encode_trace(trace)?;
    let write_error = |source| SimError::TraceWrite {
        path: path.display().to_string(),
        source,
    };
    let mut temporary = path.as_os_str().to_owned();
    temporary.push(".partial");
    std::fs::write(&temporary, &bytes).map_err(write_error)?;
    std::fs::rename(&temporary, path).map_err(|e| {
        // Best effort: the rename's error is the one worth reporting.
        let _ = std::fs::remove_file(&temporary);
        write_error(e)
    })
}

pub fn read_trace(path: &Path) -> Result<Trace, SimError> {
    let bytes = std::fs::read(path).map_err(|source| SimError::TraceRead {
        path: path.display().to_string(),
        source,
    })?;
    decode_trace(&bytes, &path.display().to_string())
}
