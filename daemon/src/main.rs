//! The `hapticd` binary; everything lives in [`hapticd::tools::cli::app`].

/// The system allocator, with the haptic loop's thread recycling the blocks iceoryx2
/// allocates and frees on every publish ([`hapticd::rt::heap`]).
#[global_allocator]
static HEAP: hapticd::rt::heap::Recycling = hapticd::rt::heap::Recycling(std::alloc::System);

fn main() -> std::process::ExitCode {
    hapticd::tools::cli::app::main()
}
