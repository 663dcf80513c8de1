//! datcos-agent: the on-robot runtime's command line. With no subcommand it
//! runs the robot (`--robot NAME`, from the simulator, a CAN interface or a
//! candump log) until SIGINT or SIGTERM; `eval` and `plot` study the
//! simulator; `load` generates many robots' traffic for sizing a coach.

use std::io::Write as _;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use datcos_agent::net::runtime::{self, RunSummary};
use datcos_agent::realtime::controller_computer::ControllerComputer;
use datcos_agent::settings::{self, ControllerSettings, RunArgs, Settings, Source};
use datcos_agent::sources::can_robot::CanRobot;
use datcos_agent::sources::controller_can_robot::ControllerCanRobot;
use datcos_agent::sources::replay_robot::ReplayRobot;
use datcos_agent::sources::sim_controller_robot::SimControllerRobot;
use datcos_agent::sources::sim_robot::SimRobot;
use datcos_core::config::RobotConfig;
use datcos_core::thresholds::Thresholds;
use datcos_lab::{eval, plot};
use datcos_net::clock::unix_now_us;
use datcos_net::process;
use datcos_sim::closed_loop::run_scenario;
use tokio_util::sync::CancellationToken;
use tracing::info;

/// The on-robot DATCOS runtime: runs a robot's traction telemetry and
/// publishes it over Zenoh (`datcos-agent --robot r1`).
#[derive(Debug, Parser)]
#[command(version, about, args_conflicts_with_subcommands = true)]
struct Cli {
    #[command(flatten)]
    run: RunArgs,
    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Detection quality and traction control on the simulator's scenarios.
    Eval(eval::EvalArgs),
    /// Paper-style plots of one scenario: signals with the observer state, and the dI/dt-dV/dt quadrants.
    Plot(PlotArgs),
    /// Many virtual robots' realistic traffic, for sizing a coach's machine.
    Load(datcos_agent::load::LoadArgs),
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
    let scenario = datcos_sim::scenario::load(&args.scenario)?;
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

async fn run_robot(settings: Settings) -> Result<RunSummary> {
    let shutdown = CancellationToken::new();
    process::cancel_on_signals(shutdown.clone());
    let config = settings.runtime.clone();
    let summary = match (settings.source, settings.controllers) {
        (Source::Sim { name, mut scenario }, controllers) => {
            info!("simulated robot, scenario {name}");
            // The simulator's tracker runs when its fixes are published.
            scenario.robot.sensors.pose_enabled |= config.tracker_pose;
            let seed = settings.seed;
            match controllers {
                None => {
                    runtime::run(
                        config,
                        |t| SimRobot::new(&scenario, t, seed, unix_now_us()),
                        shutdown,
                    )
                    .await?
                }
                Some(c) => {
                    info!(
                        "wheels on simulated {} controllers at {} Hz",
                        c.controller.name(),
                        c.status_rate_hz
                    );
                    runtime::run(
                        config,
                        |t| {
                            SimControllerRobot::new(
                                &scenario,
                                c.simulated(),
                                t,
                                seed,
                                unix_now_us(),
                            )
                        },
                        shutdown,
                    )
                    .await?
                }
            }
        }
        (Source::Can { interface }, None) => {
            let (nodes, track) = (settings.nodes, settings.track_width_m);
            // Open now, so a wrong interface is said before anything else.
            drop(datcos_agent::sources::socketcan_io::SocketCanPort::open(
                &interface,
                std::time::Duration::ZERO,
            )?);
            runtime::run(
                config,
                |t| CanRobot::open(&interface, nodes, track, t, unix_now_us()),
                shutdown,
            )
            .await?
        }
        (Source::Can { interface }, Some(c)) => {
            let track = settings.track_width_m;
            drop(datcos_agent::sources::socketcan_io::SocketCanPort::open(
                &interface,
                std::time::Duration::ZERO,
            )?);
            info!(
                "wheels on {} controllers on {interface}",
                c.controller.name()
            );
            runtime::run(
                config,
                |t| {
                    let main = controller_computer(&c, track, t)?;
                    ControllerCanRobot::open(&interface, main, unix_now_us())
                },
                shutdown,
            )
            .await?
        }
        (Source::Candump { path }, controllers) => {
            let file = std::fs::File::open(&path)
                .with_context(|| format!("opening {}", path.display()))?;
            let (nodes, track) = (settings.nodes, settings.track_width_m);
            runtime::run(
                config,
                |t| {
                    let log = std::io::BufReader::new(file);
                    Ok::<_, std::io::Error>(match controllers {
                        None => ReplayRobot::new(log, nodes, t),
                        Some(c) => {
                            ReplayRobot::with_controllers(log, controller_computer(&c, track, t)?)
                        }
                    })
                },
                shutdown,
            )
            .await?
        }
    };
    Ok(summary)
}

/// The main computer of a real robot's (or a log's) controllers.
fn controller_computer(
    c: &ControllerSettings,
    track_width_m: f64,
    thresholds: &Thresholds,
) -> std::io::Result<ControllerComputer> {
    ControllerComputer::new(
        c.setup(),
        &c.wheel,
        RobotConfig::default(),
        track_width_m,
        thresholds,
        (c.status_rate_hz as f32, c.timeout_ms),
    )
    .map_err(|e| std::io::Error::new(std::io::ErrorKind::InvalidInput, e.to_string()))
}

fn run(cli: &Cli) -> Result<()> {
    let Some(command) = &cli.command else {
        let settings = settings::resolve(&cli.run)?;
        let runtime = tokio::runtime::Builder::new_multi_thread()
            .enable_all()
            .build()
            .context("starting the async runtime")?;
        let summary = runtime.block_on(run_robot(settings))?;
        info!(
            ticks = summary.ticks,
            events = summary.events_sent,
            bytes = summary.bytes_sent,
            loop_hz = summary.timing.loop_hz,
            jitter_p99_us = summary.timing.jitter_p99_us,
            publishers_declared_again = summary.publishers_declared_again,
            "stopped"
        );
        return Ok(());
    };
    match command {
        Command::Eval(args) => {
            let report = eval::evaluate(args)?;
            let text = if args.json {
                serde_json::to_string_pretty(&report)?
            } else {
                eval::render_table(&report)
            };
            writeln!(std::io::stdout().lock(), "{text}")?;
            Ok(())
        }
        Command::Plot(args) => plot(args),
        Command::Load(args) => {
            let runtime = tokio::runtime::Builder::new_multi_thread()
                .enable_all()
                .build()
                .context("starting the async runtime")?;
            let report = runtime.block_on(async {
                let stop = CancellationToken::new();
                process::cancel_on_signals(stop.clone());
                datcos_agent::load::run(args, stop).await
            })?;
            let text = if args.json {
                serde_json::to_string_pretty(&report)?
            } else {
                datcos_agent::load::render(&report)
            };
            writeln!(std::io::stdout().lock(), "{text}")?;
            Ok(())
        }
    }
}

/// Every allocation counted, for the memory benchmark's heap profile.
#[cfg(feature = "dhat-heap")]
#[global_allocator]
static HEAP: dhat::Alloc = dhat::Alloc;

fn main() -> ExitCode {
    // Dropped last, after everything else has been freed: writes dhat-heap.json.
    #[cfg(feature = "dhat-heap")]
    let _heap_profile = dhat::Profiler::new_heap();
    let cli = Cli::parse();
    process::init_logging();
    match run(&cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("datcos-agent: {e:#}");
            ExitCode::FAILURE
        }
    }
}
