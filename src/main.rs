fn main() {
    std::process::exit(talus::cli::main());
}
