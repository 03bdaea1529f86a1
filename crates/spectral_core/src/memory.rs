//! Guards against requests that would exhaust the machine's memory: better a
//! clear error before allocating than an abort from the allocator.

use std::sync::Mutex;
use std::time::{Duration, Instant};

use crate::error::{Result, SpectralError};

/// Fallback when the available memory cannot be read (non-Linux systems).
const FALLBACK_LIMIT_BYTES: u64 = 8 << 30;

/// A reading of the available memory serves this long: hot loops (a phase
/// correlation per rotation candidate, per scene region) ask many times a
/// second, and reading the system's report each time took a tenth of a pose
/// search.
const READING_LIFETIME: Duration = Duration::from_millis(250);

/// Bytes of memory the system reports as available for new allocations (a
/// reading at most [`READING_LIFETIME`] old).
pub fn available_bytes() -> u64 {
    static LAST: Mutex<Option<(Instant, u64)>> = Mutex::new(None);
    let mut last = LAST.lock().unwrap_or_else(|poisoned| poisoned.into_inner());
    if let Some((at, bytes)) = *last {
        if at.elapsed() < READING_LIFETIME {
            return bytes;
        }
    }
    let bytes = read_available_bytes();
    *last = Some((Instant::now(), bytes));
    bytes
}

fn read_available_bytes() -> u64 {
    std::fs::read_to_string("/proc/meminfo")
        .ok()
        .and_then(|text| {
            text.lines()
                .find(|line| line.starts_with("MemAvailable:"))
                .and_then(|line| line.split_whitespace().nth(1))
                .and_then(|kib| kib.parse::<u64>().ok())
        })
        .map(|kib| kib * 1024)
        .unwrap_or(FALLBACK_LIMIT_BYTES)
}

/// Fails with [`SpectralError::TooLarge`] when `needed_bytes` would take more
/// than half of the available memory (the rest is left for the caller's data).
pub fn ensure_fits(what: &'static str, needed_bytes: u64) -> Result<()> {
    let limit_bytes = available_bytes() / 2;
    if needed_bytes > limit_bytes {
        return Err(SpectralError::TooLarge {
            what,
            needed_bytes,
            limit_bytes,
        });
    }
    Ok(())
}
