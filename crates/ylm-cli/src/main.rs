//! `ylm`, the command-line tool. One subcommand per verb; each parses its arguments,
//! calls the core, and writes its output atomically (a temporary file, then a rename).

mod figures;
mod output;

use clap::{Parser, Subcommand};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser)]
#[command(name = "ylm", version, about = "Spherical harmonics for lighting, rendering and function approximation")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Render the lecture's figure of the real SH basis: one row per degree l, one sphere per
    /// order m, positive lobes warm and negative lobes cool.
    Basis {
        /// Largest degree shown (rows l = 0..=l_max).
        #[arg(long, default_value_t = 4)]
        l_max: usize,
        /// Output PNG file.
        #[arg(short, long, default_value = "basis.png")]
        output: PathBuf,
        /// Pixel size of each sphere.
        #[arg(long, default_value_t = 120)]
        cell: u32,
        /// Draw |y| as the radius of a polar plot instead of colour on the unit sphere.
        #[arg(long)]
        radius: bool,
        /// Leave out the Condon–Shortley phase (Ramamoorthi–Hanrahan / three.js convention).
        #[arg(long)]
        no_cs_phase: bool,
    },
    /// Run the demo on embedded defaults (no download) and write an HTML report.
    Demo {
        /// Output directory.
        #[arg(short, long, default_value = "ylm-demo")]
        output: PathBuf,
    },
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Basis { l_max, output, cell, radius, no_cs_phase } => {
            figures::basis_png(l_max, cell, radius, !no_cs_phase, &output).map(|()| {
                println!("wrote {}", output.display());
            })
        }
        Command::Demo { output } => figures::demo(&output),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("ylm: error: {e}");
            ExitCode::FAILURE
        }
    }
}
