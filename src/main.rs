fn main() {
    std::process::exit(lpt::cli::main());
}
