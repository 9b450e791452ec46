//! The `lahar` command line.
use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};

/// lahar: finite-volume debris-flow and flood solver on unstructured triangle meshes.
#[derive(Parser)]
#[command(version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run a scene file.
    Run {
        /// scene file (TOML)
        scene: PathBuf,
        /// output folder (overrides `[output] dir`)
        #[arg(long)]
        out: Option<PathBuf>,
        /// no progress bar, no log on stderr
        #[arg(long)]
        quiet: bool,
    },
    /// Print counts, area and angle statistics and the boundary tags of a gmsh mesh.
    MeshInfo {
        /// gmsh file (MSH 2.2 or 4.1, ASCII or binary)
        file: PathBuf,
    },
    /// Measure cell-updates per second of the solver kernels.
    Bench(lahar::bench::BenchArgs),
    /// Spatially uniform immersed flows of the paper's §5 (no mesh): proposed,
    /// Pailha–Pouliquen and Iverson–George models.
    Uniform(lahar::uniform::UniformArgs),
    /// Mesh-convergence study of a scene: observed order, Richardson extrapolate and GCI.
    Convergence(lahar::convergence::ConvergenceArgs),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Run { scene, out, quiet } => lahar::run::run_scene(
            &scene,
            &lahar::run::RunOptions {
                out_dir: out,
                quiet,
            },
        )
        .map(|s| {
            if !quiet {
                eprintln!(
                    "finished: {} steps to t = {} s in {:.2} s on {} cells; outputs in {}",
                    s.steps,
                    s.time,
                    s.wall_seconds,
                    s.n_cells,
                    s.out_dir.display()
                );
            }
        }),
        Command::MeshInfo { file } => lahar::gmsh::load_mesh(&file)
            .map(|(m, r)| print!("{}", lahar::gmsh::mesh_info(&m, &r)))
            .map_err(Into::into),
        Command::Bench(args) => lahar::bench::run(&args),
        Command::Uniform(args) => lahar::uniform::run(&args),
        Command::Convergence(args) => lahar::convergence::run(&args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
