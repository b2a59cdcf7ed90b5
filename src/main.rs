//! The `thermobed` command line (built-in heat models).

/// Counts live heap bytes for `thermobed bench` (a relaxed atomic add per allocation).
#[global_allocator]
static ALLOC: thermobed::run::CountingAlloc = thermobed::run::CountingAlloc;

#[cfg(all(target_os = "linux", target_env = "gnu"))]
extern "C" {
    fn mallopt(param: i32, value: i32) -> i32;
}

fn main() -> std::process::ExitCode {
    // glibc serves blocks above a threshold with mmap (returned to the system when freed) but raises
    // that threshold to the largest block freed so far, after which the big per-step buffers
    // (neighbour slots, contact chunks, rebuild scratch) come from the heap, where their frees
    // fragment it and the freed pages stay resident (measured: RSS 450 B/particle above the live
    // heap after a 40,000-step pour). A fixed threshold keeps them mmapped.
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: mallopt only sets allocator parameters (M_MMAP_THRESHOLD = -3, M_ARENA_MAX = -8); called before any
    // other thread exists.
    // One arena for all threads (M_ARENA_MAX = -8): the rayon workers otherwise get arenas of their
    // own, each holding freed pages of its own (measured: about 40 B/particle more at 2 threads).
    // The step allocates a few blocks, so the shared arena's lock costs nothing measurable.
    unsafe {
        mallopt(-3, 64 * 1024);
        mallopt(-8, 1);
    }
    thermobed::run::CountingAlloc::enable();
    thermobed::cli::main_with(thermobed::models::ModelRegistry::builtin())
}
