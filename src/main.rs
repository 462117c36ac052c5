//! The `regimewatch` command line. The library knows nothing of it: [`cli`] parses arguments
//! and wires library calls together, and is compiled only into this binary (feature `cli`).

mod cli;

fn main() -> std::process::ExitCode {
    cli::main()
}
