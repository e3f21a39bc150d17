//! glibc malloc settings for a long-running service.
//!
//! Measured with the load bench (docs/RESULTS.md, "Service"): under glibc's defaults the server's
//! RSS grew 20 % in one minute at concurrency 16 (78 -> 94 MB), because every thread that
//! allocates gets its own arena (up to 8 per core) and freed blocks of one arena are not reused
//! by another, and because glibc's dynamic mmap threshold moves large buffers (decoded depth
//! images, grids) from `mmap` into the arenas after the first free, where they fragment. With at
//! most two arenas and a fixed threshold the growth was 5.7 % (70 -> 74 MB) at the same latency.
//! No allocator crate does this for the system allocator, and switching allocators would change
//! every other binary of the workspace; these are three documented `mallopt` calls.

/// Limits glibc to two malloc arenas, fixes the mmap threshold at 32 MiB (glibc's maximum:
/// larger blocks come from and go back to the kernel, smaller ones are reused from the heap) and
/// raises the trim threshold to 512 MiB (freed memory stays for the next request instead of being
/// returned and faulted in again). Process-wide and idempotent; returns whether the settings were
/// applied (only on Linux with glibc; elsewhere the system allocator is left alone).
pub fn tune_allocator() -> bool {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    {
        // SAFETY: mallopt only sets allocator parameters; these three are valid for every glibc
        // since 2.10 and may be set at any time, also while other threads allocate.
        unsafe {
            libc::mallopt(libc::M_ARENA_MAX, 2) == 1
                && libc::mallopt(libc::M_MMAP_THRESHOLD, 32 << 20) == 1
                && libc::mallopt(libc::M_TRIM_THRESHOLD, 512 << 20) == 1
        }
    }
    #[cfg(not(all(target_os = "linux", target_env = "gnu")))]
    {
        false
    }
}

#[cfg(test)]
mod tests {
    #[test]
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    fn glibc_accepts_the_settings() {
        assert!(super::tune_allocator());
        // Idempotent.
        assert!(super::tune_allocator());
    }
}
