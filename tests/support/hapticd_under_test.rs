//! `hapticd` as the end-to-end tests run it: the same entry point and the same global
//! allocator as the shipped binary.

#[global_allocator]
static HEAP: hapticd::rt::heap::Recycling = hapticd::rt::heap::Recycling(std::alloc::System);

fn main() -> std::process::ExitCode {
    hapticd::tools::cli::app::main()
}
