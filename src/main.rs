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
        /// continue a stopped run from the newest valid checkpoint in the output folder
        /// (outputs are truncated to the checkpoint and appended to)
        #[arg(long)]
        resume: bool,
    },
    /// Print counts, area and angle statistics and the boundary tags of a gmsh mesh.
    MeshInfo {
        /// gmsh file (MSH 2.2 or 4.1, ASCII or binary)
        file: PathBuf,
    },
    /// The scene's dimensionless numbers (drag number, t_rel, t_crit, t_visc) and the simplest
    /// member of the model hierarchy valid for it, with the reasons.
    Advise {
        /// scene file (TOML)
        scene: PathBuf,
    },
    /// Measure cell-updates per second of the solver kernels.
    Bench(lahar::bench::BenchArgs),
    /// Spatially uniform immersed flows of the paper's §5 (no mesh): proposed,
    /// Pailha–Pouliquen and Iverson–George models.
    Uniform(lahar::uniform::UniformArgs),
    /// Run the adversarial scene suite for every scheme option and print the survival table.
    Stress(lahar::stress::StressArgs),
    /// Mesh-convergence study of a scene: observed order, Richardson extrapolate and GCI.
    Convergence(lahar::convergence::ConvergenceArgs),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Run {
            scene,
            out,
            quiet,
            resume,
        } => {
            // a file-size limit makes the write fail with an error instead of killing us
            // SAFETY: setting a signal's disposition to "ignore" has no preconditions.
            unsafe {
                libc::signal(libc::SIGXFSZ, libc::SIG_IGN);
            }
            let stop = match lahar::guard::StopFlag::install() {
                Ok(f) => Some(f),
                Err(e) => {
                    eprintln!("warning: cannot install the SIGINT/SIGTERM handler: {e}");
                    None
                }
            };
            run_command(scene, out, quiet, resume, stop)
        }
        Command::MeshInfo { file } => lahar::gmsh::load_mesh(&file)
            .map(|(m, r)| print!("{}", lahar::gmsh::mesh_info(&m, &r)))
            .map_err(Into::into),
        Command::Advise { scene } => {
            lahar::run::advise_scene::advise_scene(&scene).map(|text| print!("{text}"))
        }
        Command::Bench(args) => lahar::bench::run(&args),
        Command::Uniform(args) => lahar::uniform::run(&args),
        Command::Stress(args) => lahar::stress::run(&args),
        Command::Convergence(args) => lahar::convergence::run(&args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {}", error_chain(&e));
            match e.downcast_ref::<lahar::guard::RunStopped>() {
                Some(stopped) => ExitCode::from(stopped.exit_code()),
                None => ExitCode::FAILURE,
            }
        }
    }
}

fn run_command(
    scene: PathBuf,
    out: Option<PathBuf>,
    quiet: bool,
    resume: bool,
    stop: Option<lahar::guard::StopFlag>,
) -> anyhow::Result<()> {
    lahar::run::run_scene(
        &scene,
        &lahar::run::RunOptions {
            out_dir: out,
            quiet,
            resume,
            stop,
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
    })
}

/// The error and its causes, `: `-separated, leaving out a cause whose text the message
/// already contains (many errors here quote their cause).
fn error_chain(e: &anyhow::Error) -> String {
    let mut msg = String::new();
    for cause in e.chain() {
        let c = cause.to_string();
        if msg.is_empty() {
            msg = c;
        } else if !msg.contains(&c) {
            msg.push_str(": ");
            msg.push_str(&c);
        }
    }
    msg
}
