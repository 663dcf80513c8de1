//! datcos-server: the coach-side server's command line. With no subcommand
//! it serves (embedded Zenoh router, recording, API) until SIGINT or
//! SIGTERM; `demo` adds simulated robots.

use std::fmt::Write as _;
use std::io::Write as _;
use std::process::ExitCode;

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use datcos_net::process;
#[cfg(feature = "demo")]
use datcos_server::demo::{self, DEFAULT_ROBOTS};
use datcos_server::serve;
use datcos_server::settings::{self, ServerArgs};
use tokio_util::sync::CancellationToken;

/// The coach-side DATCOS server: team traction health, MCAP recording, REST
/// thresholds and the live stream.
#[derive(Debug, Parser)]
#[command(version, about)]
struct Cli {
    #[command(flatten)]
    server: ServerArgs,
    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// A readable recording from one cut short by a crash, and what it kept.
    Recover {
        /// The damaged recording.
        file: std::path::PathBuf,
        /// Where the recovered file goes [default: FILE-recovered.mcap beside it].
        #[arg(long)]
        out: Option<std::path::PathBuf>,
    },
    /// The post-game report of one or more recordings: report.html and summary.json.
    Review {
        /// The recordings (a rotated set of one match, or several matches).
        #[arg(required = true)]
        files: Vec<std::path::PathBuf>,
        /// Where the report goes.
        #[arg(long, default_value = "review")]
        out: std::path::PathBuf,
        /// A proposed thresholds set (JSON, as `PUT /api/v1/thresholds` takes):
        /// the events it would have added or removed.
        #[arg(long)]
        thresholds: Option<std::path::PathBuf>,
    },
    /// The server plus a simulated team (goalkeeper, defenders, strikers), one command.
    #[cfg(feature = "demo")]
    Demo {
        /// Simulated robots, each with its own Zenoh session.
        #[arg(long, default_value_t = DEFAULT_ROBOTS)]
        robots: usize,
    },
}

fn recover(file: &std::path::Path, out: Option<&std::path::Path>) -> Result<()> {
    let out = out.map_or_else(
        || datcos_server::recover::default_output(file),
        ToOwned::to_owned,
    );
    let report = datcos_server::recover::recover(file, &out)?;
    let mut stdout = std::io::stdout().lock();
    writeln!(
        stdout,
        "recovered {} messages into {}",
        report.messages,
        out.display()
    )?;
    for (topic, n) in &report.messages_by_topic {
        writeln!(stdout, "  {n:>8}  {topic}")?;
    }
    writeln!(
        stdout,
        "metadata records {}, attachments {}",
        report.metadata, report.attachments
    )?;
    if let Some(t) = report.last_log_time_ns {
        let at = std::time::UNIX_EPOCH + std::time::Duration::from_nanos(t);
        writeln!(
            stdout,
            "last message kept: {}",
            humantime::format_rfc3339_millis(at)
        )?;
    }
    match &report.stopped_by {
        Some(why) => writeln!(stdout, "reading stopped at the damage: {why}")?,
        None => writeln!(stdout, "the file was whole")?,
    }
    Ok(())
}

fn review(
    files: &[std::path::PathBuf],
    out: &std::path::Path,
    thresholds: Option<&std::path::Path>,
) -> Result<()> {
    let outcome = datcos_server::review::review(&datcos_server::review::ReviewOptions {
        inputs: files.to_vec(),
        out_dir: out.to_owned(),
        thresholds: thresholds.map(ToOwned::to_owned),
        progress: std::io::IsTerminal::is_terminal(&std::io::stderr()),
    })?;
    let mut stdout = std::io::stdout().lock();
    for m in &outcome.summary.matches {
        writeln!(
            stdout,
            "{}: {} robots, {} messages",
            m.figures.name,
            m.figures.robots.len(),
            m.figures.messages.values().sum::<usize>()
        )?;
        for problem in &m.figures.problems {
            writeln!(stdout, "  note: {problem}")?;
        }
    }
    writeln!(
        stdout,
        "wrote {} and {}",
        outcome.report.display(),
        outcome.summary_path.display()
    )?;
    Ok(())
}

async fn run(cli: Cli) -> Result<()> {
    if let Some(Command::Recover { file, out }) = &cli.command {
        return recover(file, out.as_deref());
    }
    if let Some(Command::Review {
        files,
        out,
        thresholds,
    }) = &cli.command
    {
        return review(files, out, thresholds.as_deref());
    }
    let mut settings = settings::resolve(&cli.server)?;
    #[cfg(feature = "demo")]
    if matches!(cli.command, Some(Command::Demo { .. }))
        && settings.foxglove == settings::FoxgloveSetting::Unset
        && let Ok(address) = datcos_server::foxglove_live::DEMO_ADDRESS.parse()
    {
        settings.foxglove = settings::FoxgloveSetting::Preferred(address);
    }
    // A signal stops the robots first, then the server, so that nothing
    // arrives at a closing session.
    let stop = CancellationToken::new();
    let shutdown = CancellationToken::new();
    let finished = CancellationToken::new();
    process::cancel_on_signals(stop.clone());
    let started = serve::start(&settings, shutdown.clone(), finished.clone()).await?;
    // The banner is for whoever started the server; a closed stdout must
    // not stop it.
    let mut banner = format!(
        "datcos-server: dashboard and API at http://{}/\n",
        started.http
    );
    if let Some(address) = started.foxglove {
        let _ = writeln!(
            banner,
            "Foxglove live endpoint at ws://{address} (Foxglove app: Open connection, Foxglove WebSocket)"
        );
    }
    if started.token_is_new {
        let _ = writeln!(
            banner,
            "write token (saved in {}): {}",
            settings.token_file.display(),
            started.token
        );
    }
    let robots: Option<tokio::task::JoinSet<()>> = match cli.command {
        #[cfg(feature = "demo")]
        Some(Command::Demo { robots }) => {
            let listen = settings.zenoh.listen.first().cloned().unwrap_or_default();
            let endpoint = demo::loopback_endpoint(&listen);
            let _ = writeln!(
                banner,
                "demo: {robots} simulated robots of team {} at {endpoint}",
                settings.team
            );
            demo::prepare_book(&started.state, robots)?;
            if let Some(robot) = demo::optimal_slip_robot(robots) {
                let _ = writeln!(
                    banner,
                    "demo: {robot} runs the optimal-slip loop on a free measuring wheel"
                );
            }
            // The demo always shows the token; a new one is shown above.
            if !started.token_is_new {
                let _ = writeln!(banner, "write token: {}", started.token);
            }
            Some(demo::spawn_robots(
                &settings.team,
                robots,
                &endpoint,
                &settings.state_dir,
                &stop,
            ))
        }
        Some(Command::Recover { .. } | Command::Review { .. }) | None => None,
    };
    let _ = std::io::stdout().lock().write_all(banner.as_bytes());
    stop.cancelled().await;
    if let Some(mut robots) = robots {
        while robots.join_next().await.is_some() {}
    }
    shutdown.cancel();
    finished.cancelled().await;
    Ok(())
}

/// The live heap once a minute into dhat-heap-minutes.csv (seconds, bytes,
/// blocks): what the profile's peak alone cannot tell, whether it grows.
#[cfg(feature = "dhat-heap")]
fn log_heap_every_minute() {
    let started = std::time::Instant::now();
    std::thread::spawn(move || {
        let Ok(mut file) = std::fs::File::create("dhat-heap-minutes.csv") else {
            return;
        };
        loop {
            let heap = dhat::HeapStats::get();
            let _ = writeln!(
                file,
                "{},{},{}",
                started.elapsed().as_secs(),
                heap.curr_bytes,
                heap.curr_blocks
            );
            std::thread::sleep(std::time::Duration::from_secs(60));
        }
    });
}

/// Every allocation counted, for the memory benchmark's heap profile.
#[cfg(feature = "dhat-heap")]
#[global_allocator]
static HEAP: dhat::Alloc = dhat::Alloc;

/// Zenoh's runtimes as the server runs them unless `ZENOH_RUNTIME` says
/// otherwise: all on one thread. With Zenoh's own (two receiving threads,
/// the acceptor's, the sender's) a message at a few robots' rates wakes
/// two or three threads; on one the server took 28 % less CPU at 5
/// robots and 22 % less at 20, and kept 300k msg/s lossless at the same
/// CPU a message (BENCHMARKS.md).
const ZENOH_RUNTIME: &str = "(rx: (worker_threads: 1), app: (handover: rx), \
    acc: (handover: rx), tx: (handover: rx), net: (handover: rx))";

/// Runs this same command again with [`ZENOH_RUNTIME`] in its environment:
/// Zenoh reads it from there only, at its start, and a running process
/// cannot set its own environment safely. Returns only when `ZENOH_RUNTIME`
/// is set already or the command cannot be run again.
fn with_zenoh_on_one_thread() {
    if std::env::var_os("ZENOH_RUNTIME").is_some() {
        return;
    }
    #[cfg(unix)]
    {
        use std::os::unix::process::CommandExt as _;
        let mut args = std::env::args_os();
        let Ok(exe) = std::env::current_exe() else {
            return;
        };
        let mut command = std::process::Command::new(exe);
        if let Some(name) = args.next() {
            command.arg0(name);
        }
        let error = command
            .args(args)
            .env("ZENOH_RUNTIME", ZENOH_RUNTIME)
            .exec();
        eprintln!("datcos-server: Zenoh keeps its own threads: {error}");
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    // Reading files needs no Zenoh.
    if !matches!(
        cli.command,
        Some(Command::Recover { .. } | Command::Review { .. })
    ) {
        with_zenoh_on_one_thread();
    }
    // Dropped last, after everything else has been freed: writes dhat-heap.json.
    #[cfg(feature = "dhat-heap")]
    let _heap_profile = dhat::Profiler::new_heap();
    #[cfg(feature = "dhat-heap")]
    log_heap_every_minute();
    process::init_logging();
    let runtime = match tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
    {
        Ok(r) => r,
        Err(e) => {
            eprintln!("datcos-server: starting the async runtime: {e}");
            return ExitCode::FAILURE;
        }
    };
    match runtime.block_on(run(cli)).context("datcos-server") {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("{e:#}");
            ExitCode::FAILURE
        }
    }
}
