//! The `thermobed` command line (built-in heat models).

/// Counts live heap bytes for `thermobed bench` (a relaxed atomic add per allocation).
#[global_allocator]
static ALLOC: thermobed::run::CountingAlloc = thermobed::run::CountingAlloc;

fn main() -> std::process::ExitCode {
    thermobed::run::CountingAlloc::enable();
    thermobed::cli::main_with(thermobed::models::ModelRegistry::builtin())
}
