//! datcos-agent: the on-robot runtime's command line. For now it hosts the
//! simulator's evaluation (`eval`) and its paper-style plots (`plot`).

use std::io::Write as _;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use datcos_agent::{eval_cmd, plot};
use datcos_sim::closed_loop::run_scenario;

/// The on-robot DATCOS runtime.
#[derive(Debug, Parser)]
#[command(version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Detection quality and traction control on the simulator's scenarios.
    Eval(eval_cmd::EvalArgs),
    /// Paper-style plots of one scenario: signals with the observer state, and the dI/dt-dV/dt quadrants.
    Plot(PlotArgs),
}

#[derive(Debug, clap::Args)]
struct PlotArgs {
    /// Built-in scenario name or scenario TOML file.
    #[arg(long, default_value = "acceleration")]
    scenario: String,
    /// Noise seed.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Directory the SVG files go to.
    #[arg(long, default_value = ".")]
    out: PathBuf,
}

fn plot(args: &PlotArgs) -> Result<()> {
    let scenario = eval_cmd::load_scenario(&args.scenario)?;
    let thresholds = scenario.thresholds()?;
    let run = run_scenario(&scenario, &thresholds, args.seed)?;
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    let mut stdout = std::io::stdout().lock();
    for path in plot::write_plots(&run, &args.out)? {
        writeln!(stdout, "{}", path.display())?;
    }
    Ok(())
}

fn run(cli: &Cli) -> Result<()> {
    match &cli.command {
        Command::Eval(args) => {
            let report = eval_cmd::evaluate(args)?;
            let text = if args.json {
                serde_json::to_string_pretty(&report)?
            } else {
                eval_cmd::render_table(&report)
            };
            writeln!(std::io::stdout().lock(), "{text}")?;
            Ok(())
        }
        Command::Plot(args) => plot(args),
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match run(&cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("datcos-agent: {e:#}");
            ExitCode::FAILURE
        }
    }
}
