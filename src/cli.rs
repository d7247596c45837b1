//! Command-line front end: clap subcommands mapped onto library calls.
/// Runs the CLI and returns the process exit code.
pub fn main() -> i32 {
    0
}
