fn main() {
    // Output piped into a reader that stops early (`talus check spec | head`) ends the process
    // quietly, as for other command-line tools, instead of a panic in `println!`.
    #[cfg(unix)]
    // SAFETY: restoring the default action of a signal before any thread exists.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    talus::cli::exit_cleanly_on_output_errors();
    std::process::exit(talus::cli::main());
}
