//! Runs the uniform immersed models of §5 without the `lahar` binary:
//! `cargo run --release --example uniform -- --case low-loose --out /tmp/uniform`.
//! Same arguments as `lahar uniform`.

use clap::Parser;

/// `lahar uniform` as a stand-alone program.
#[derive(Parser)]
struct Cli {
    #[command(flatten)]
    args: lahar::uniform::UniformArgs,
}

fn main() -> anyhow::Result<()> {
    lahar::uniform::run(&Cli::parse().args)
}
