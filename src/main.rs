fn main() -> std::process::ExitCode {
    regimewatch::cli::main()
}
