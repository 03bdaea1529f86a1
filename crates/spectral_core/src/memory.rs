//! Guards against requests that would exhaust the machine's memory: better a
//! clear error before allocating than an abort from the allocator.

use crate::error::{Result, SpectralError};

/// Fallback when the available memory cannot be read (non-Linux systems).
const FALLBACK_LIMIT_BYTES: u64 = 8 << 30;

/// Bytes of memory the system reports as available for new allocations.
pub fn available_bytes() -> u64 {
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
