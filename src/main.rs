//! The `thermobed` command line (built-in heat models).

fn main() -> std::process::ExitCode {
    thermobed::cli::main_with(thermobed::models::ModelRegistry::builtin())
}
