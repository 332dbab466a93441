//! The `nanotele` command line: parses and dispatches; everything else is in the library.

mod cli;

fn main() -> std::process::ExitCode {
    cli::main()
}
