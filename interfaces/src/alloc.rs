//! Allocator tuning for processes that move large messages.
//!
//! glibc returns freed blocks above its mmap threshold (≥ 128 KiB, adapting up to 32 MiB) to
//! the kernel, so every new multi-megabyte message buffer is fresh memory that page-faults once
//! per 4 KiB page on first touch — on a virtual machine this costs several times the copy itself
//! (measured: 3.9 ms to fill a fresh 8 MB buffer against 0.6 ms for a memcpy into a reused one).
//! [`keep_freed_memory`] raises both thresholds so freed message buffers stay in the heap and are
//! reused. The binaries of this workspace call it at start; libraries never do.

/// Keeps freed large blocks in the process heap (glibc only; a no-op elsewhere).
pub fn keep_freed_memory() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    {
        // SAFETY: mallopt only changes allocator tuning parameters; it is called with valid
        // parameter constants and values, before or between allocations of this thread.
        unsafe {
            libc::mallopt(libc::M_MMAP_THRESHOLD, 1 << 30);
            libc::mallopt(libc::M_TRIM_THRESHOLD, 2 << 30);
        }
    }
}
