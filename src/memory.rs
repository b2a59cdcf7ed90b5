//! The process's memory: resident and peak sizes as Linux reports them, returning free pages, and a
//! counting allocator for the heap.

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

/// A global allocator that counts the live heap bytes (and their high-water mark) on top of the
/// system allocator. The `thermobed` binary installs it so that `bench` can report heap use next
/// to RSS (RSS also holds freed-but-kept allocator pages, touched code pages and thread stacks).
pub struct CountingAlloc;

static HEAP_LIVE: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
static HEAP_PEAK: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
static HEAP_COUNTING: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

impl CountingAlloc {
    #[inline]
    fn grew(by: usize) {
        use std::sync::atomic::Ordering::Relaxed;
        let now = HEAP_LIVE.fetch_add(by, Relaxed) + by;
        if now > HEAP_PEAK.load(Relaxed) {
            HEAP_PEAK.fetch_max(now, Relaxed);
        }
    }
}

/// Allocations from this size on ask for transparent huge pages.
const HUGE_FROM: usize = 4 << 20;

/// Ask the kernel to back the whole 2 MiB pages inside a large allocation with huge pages
/// (Linux `madvise(MADV_HUGEPAGE)`; where transparent huge pages are enabled for such requests,
/// the default). A bed of a million particles touches about a gigabyte for the first time: in 4 KiB
/// pages that is a quarter of a million page faults, a large part of an imported bed's steady ETC.
/// A no-op elsewhere and for smaller allocations.
#[inline]
fn advise_huge(p: *mut u8, size: usize) {
    #[cfg(target_os = "linux")]
    if size >= HUGE_FROM {
        const PAGE: usize = 2 << 20;
        let start = (p as usize).div_ceil(PAGE) * PAGE;
        let end = (p as usize + size) / PAGE * PAGE;
        if end > start {
            // SAFETY: the range lies inside the allocation just made; the advice changes how its
            // pages are backed, not their contents.
            unsafe {
                libc::madvise(start as *mut libc::c_void, end - start, libc::MADV_HUGEPAGE);
            }
        }
    }
    #[cfg(not(target_os = "linux"))]
    let _ = (p, size);
}

// SAFETY: every call is forwarded to the system allocator unchanged; only counters are updated
// (and large blocks advised to use huge pages, which does not change their contents).
unsafe impl std::alloc::GlobalAlloc for CountingAlloc {
    unsafe fn alloc(&self, l: std::alloc::Layout) -> *mut u8 {
        let p = unsafe { std::alloc::System.alloc(l) };
        if !p.is_null() {
            Self::grew(l.size());
            advise_huge(p, l.size());
        }
        p
    }
    unsafe fn alloc_zeroed(&self, l: std::alloc::Layout) -> *mut u8 {
        let p = unsafe { std::alloc::System.alloc_zeroed(l) };
        if !p.is_null() {
            Self::grew(l.size());
            advise_huge(p, l.size());
        }
        p
    }
    unsafe fn dealloc(&self, p: *mut u8, l: std::alloc::Layout) {
        unsafe { std::alloc::System.dealloc(p, l) };
        HEAP_LIVE.fetch_sub(l.size(), std::sync::atomic::Ordering::Relaxed);
    }
    unsafe fn realloc(&self, p: *mut u8, l: std::alloc::Layout, new: usize) -> *mut u8 {
        let q = unsafe { std::alloc::System.realloc(p, l, new) };
        if !q.is_null() {
            if new >= l.size() {
                Self::grew(new - l.size());
                advise_huge(q, new);
            } else {
                HEAP_LIVE.fetch_sub(l.size() - new, std::sync::atomic::Ordering::Relaxed);
            }
        }
        q
    }
}

impl CountingAlloc {
    /// Mark the counters as meaningful (call once from `main` of a binary that installs it).
    pub fn enable() {
        HEAP_COUNTING.store(true, std::sync::atomic::Ordering::Relaxed);
    }
}

/// Live heap bytes and their high-water mark since the last [`reset_heap_peak`], if the binary
/// installed [`CountingAlloc`].
pub fn heap_bytes() -> Option<(usize, usize)> {
    use std::sync::atomic::Ordering::Relaxed;
    HEAP_COUNTING.load(Relaxed).then(|| (HEAP_LIVE.load(Relaxed), HEAP_PEAK.load(Relaxed)))
}

/// Restart the heap high-water mark from the live bytes now.
pub fn reset_heap_peak() {
    use std::sync::atomic::Ordering::Relaxed;
    HEAP_PEAK.store(HEAP_LIVE.load(Relaxed), Relaxed);
}
