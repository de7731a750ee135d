//! The `hapticd` binary; everything lives in [`hapticd::cli::app`].

fn main() -> std::process::ExitCode {
    hapticd::cli::app::main()
}
