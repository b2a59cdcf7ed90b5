//! The process's memory, as Linux reports it: resident and peak sizes, and returning free pages.

/// Peak resident set size of this process [bytes] (Linux: VmHWM), if known.
pub fn peak_rss_bytes() -> Option<u64> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = s.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024)
}

/// Restart the peak resident set size (VmHWM) from the current one (Linux ≥ 4.0: `5` into
/// `/proc/self/clear_refs`). Returns whether it worked.
pub fn reset_peak_rss() -> bool {
    std::fs::write("/proc/self/clear_refs", "5").is_ok()
}

/// Return the allocator's free pages to the system (glibc: `malloc_trim`, which also releases whole
/// free pages inside the heap, not only at its top). A no-op elsewhere.
pub fn release_free_memory() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    {
        extern "C" {
            fn malloc_trim(pad: usize) -> i32;
        }
        // SAFETY: malloc_trim only returns free memory of the allocator to the system; it takes the
        // allocator's locks and may be called from any thread at any time.
        unsafe {
            malloc_trim(0);
        }
    }
}

/// Current resident set size [bytes] (Linux: VmRSS), if known.
pub fn rss_bytes() -> Option<u64> {
    status_bytes("VmRSS:")
}

/// Current resident anonymous memory [bytes] (Linux: RssAnon: heap, stacks; not the binary's
/// code and other file-backed pages), if known.
pub fn rss_anon_bytes() -> Option<u64> {
    status_bytes("RssAnon:")
}

/// Current resident file-backed memory [bytes] (Linux: RssFile: mostly the pages of the binary's
/// code touched so far), if known.
pub fn rss_file_bytes() -> Option<u64> {
    status_bytes("RssFile:")
}

fn status_bytes(key: &str) -> Option<u64> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = s.lines().find(|l| l.starts_with(key))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024)
}
