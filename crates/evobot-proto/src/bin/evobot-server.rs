//! `evobot-server`: the central server of an EvoBot fleet.
//!
//! ```text
//! cargo run --release -p evobot-proto --bin evobot-server -- --listen 127.0.0.1:7070 --control 127.0.0.1:7071
//! ```
//!
//! Robots connect over TCP to `--listen` (virtual robots) or are opened on
//! `--serial PATH=ID` (real robots over Bluetooth SPP or USB, or a virtual
//! robot's pty). Controllers send JSON lines to `--control` (see
//! `evobot_proto::control`). Ctrl-C or a `{"op":"shutdown"}` request stops
//! it cleanly.

use std::net::SocketAddr;
use std::process::ExitCode;
use std::time::Duration;

use clap::Parser;
use evobot_proto::link::serial::EVOBOT_BAUD;
use evobot_proto::server::{SerialSpec, Server, ServerConfig};

#[derive(Debug, Parser)]
#[command(
    version,
    about = "Central server of an EvoBot fleet (legacy firmware and v2 robots)"
)]
struct Args {
    /// Where robots connect over TCP; "none" for no TCP robots.
    #[arg(long, default_value = "127.0.0.1:7070")]
    listen: String,
    /// Where controllers connect (JSON lines); "none" to disable.
    #[arg(long, default_value = "127.0.0.1:7071")]
    control: String,
    /// A serial robot, as PATH or PATH=ID (repeatable), at --baud.
    #[arg(long = "serial", value_name = "PATH[=ID]")]
    serial: Vec<String>,
    /// Baud rate of the serial robots.
    #[arg(long, default_value_t = EVOBOT_BAUD)]
    baud: u32,
    /// Print the fleet table to stderr every this many seconds (0: never).
    #[arg(long, default_value_t = 5.0)]
    status_every: f64,
    /// On exit, print the final fleet status as JSON to stdout.
    #[arg(long)]
    final_json: bool,
    /// Listen backlog of the robot and control ports.
    #[arg(long, default_value_t = 4096)]
    backlog: u32,
    /// Most robot TCP links open at once (more are closed and counted).
    /// Default: 4096, lowered to stay under the open-file limit with room
    /// for the controllers (so the control port keeps answering).
    #[arg(long)]
    max_robots: Option<usize>,
    /// Most controller connections open at once (more are closed and counted).
    #[arg(long, default_value_t = 64)]
    max_controllers: usize,
    /// Commands queued per robot link at most (more are refused).
    #[arg(long, default_value_t = 64)]
    command_queue: usize,
    /// Close a link that delivered nothing valid within this many seconds.
    #[arg(long, default_value_t = 10.0)]
    idle_timeout: f64,
    /// Close a link whose output made no progress for this many seconds.
    #[arg(long, default_value_t = 5.0)]
    write_timeout: f64,
    /// Records of departed robots kept at most (the oldest are forgotten).
    #[arg(long, default_value_t = 1024)]
    max_departed: usize,
    /// File holding the control token (its first line); every control
    /// request must then carry it as "token".
    #[arg(long, value_name = "PATH")]
    control_token_file: Option<std::path::PathBuf>,
    /// Allow a non-loopback control address without a token.
    #[arg(long)]
    insecure: bool,
}

/// File descriptors kept for everything but robot links: the runtime, the
/// listeners, serial ports, stdio.
const FD_RESERVE: u64 = 64;

/// The soft open-file limit, where the system tells it (Linux `/proc`).
fn open_file_limit() -> Option<u64> {
    let limits = std::fs::read_to_string("/proc/self/limits").ok()?;
    let line = limits.lines().find(|l| l.starts_with("Max open files"))?;
    line.split_whitespace().nth(3)?.parse().ok()
}

/// `--max-robots`, or its default under the open-file limit.
fn max_robots(args: &Args) -> usize {
    const DEFAULT: usize = 4096;
    if let Some(n) = args.max_robots {
        return n;
    }
    let Some(limit) = open_file_limit() else {
        return DEFAULT;
    };
    let budget = limit.saturating_sub(FD_RESERVE + args.max_controllers as u64);
    let n = (budget.max(1) as usize).min(DEFAULT);
    if n < DEFAULT {
        eprintln!(
            "evobot-server: at most {n} robot links (open-file limit {limit}; set --max-robots to override)"
        );
    }
    n
}

fn seconds(name: &str, s: f64) -> Result<Duration, String> {
    if s > 0.0 && s.is_finite() {
        Ok(Duration::from_secs_f64(s))
    } else {
        Err(format!("--{name} must be a finite number > 0"))
    }
}

fn token(path: &std::path::Path) -> Result<String, String> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| format!("cannot read the control token file {}: {e}", path.display()))?;
    let token = text.lines().next().unwrap_or("").trim().to_string();
    if token.is_empty() {
        return Err(format!(
            "the control token file {} is empty",
            path.display()
        ));
    }
    Ok(token)
}

fn addr(s: &str) -> Result<Option<SocketAddr>, String> {
    if s == "none" {
        return Ok(None);
    }
    s.parse()
        .map(Some)
        .map_err(|e| format!("bad address {s:?}: {e}"))
}

fn serial_specs(args: &Args) -> Result<Vec<SerialSpec>, String> {
    args.serial
        .iter()
        .enumerate()
        .map(|(i, s)| {
            let (path, id) = match s.rsplit_once('=') {
                Some((p, id)) => (
                    p,
                    id.parse()
                        .map_err(|e| format!("bad robot id in {s:?}: {e}"))?,
                ),
                None => (s.as_str(), i as u16 + 1),
            };
            Ok(SerialSpec {
                path: path.to_string(),
                baud: args.baud,
                robot_id: id,
            })
        })
        .collect()
}

fn main() -> ExitCode {
    let args = Args::parse();
    let config = match (|| -> Result<ServerConfig, String> {
        let defaults = ServerConfig::default();
        Ok(ServerConfig {
            robots_tcp: addr(&args.listen)?,
            control_tcp: addr(&args.control)?,
            serial: serial_specs(&args)?,
            listen_backlog: args.backlog,
            max_robot_links: max_robots(&args),
            max_controllers: args.max_controllers,
            command_queue: args.command_queue,
            write_timeout: seconds("write-timeout", args.write_timeout)?,
            max_departed_records: args.max_departed,
            control_token: args.control_token_file.as_deref().map(token).transpose()?,
            insecure_control: args.insecure,
            session: evobot_proto::session::SessionConfig {
                idle_timeout: seconds("idle-timeout", args.idle_timeout)?,
                ..defaults.session.clone()
            },
            ..defaults
        })
    })() {
        Ok(c) => c,
        Err(e) => {
            eprintln!("evobot-server: {e}");
            return ExitCode::from(2);
        }
    };
    if !(args.status_every >= 0.0 && args.status_every.is_finite()) {
        eprintln!("evobot-server: --status-every must be a finite number >= 0");
        return ExitCode::from(2);
    }
    let runtime = match tokio::runtime::Runtime::new() {
        Ok(rt) => rt,
        Err(e) => {
            eprintln!("evobot-server: cannot start the runtime: {e}");
            return ExitCode::FAILURE;
        }
    };
    runtime.block_on(async move {
        // Registered before any link can use up the file descriptors: a
        // handler installed later might find none left and leave Ctrl-C
        // killing the process without its final report.
        #[cfg(unix)]
        let mut interrupt =
            match tokio::signal::unix::signal(tokio::signal::unix::SignalKind::interrupt()) {
                Ok(s) => s,
                Err(e) => {
                    eprintln!("evobot-server: cannot handle Ctrl-C: {e}");
                    return ExitCode::FAILURE;
                }
            };
        let server = match Server::start(config).await {
            Ok(s) => s,
            Err(e) => {
                eprintln!("evobot-server: {e}");
                return ExitCode::FAILURE;
            }
        };
        let handle = server.handle();
        if let Some(a) = server.robots_addr() {
            eprintln!("evobot-server: robots on tcp {a}");
        }
        if let Some(a) = server.control_addr() {
            eprintln!("evobot-server: control on tcp {a} (JSON lines)");
        }
        let h = handle.clone();
        tokio::spawn(async move {
            #[cfg(unix)]
            let stopped = interrupt.recv().await.is_some();
            #[cfg(not(unix))]
            let stopped = tokio::signal::ctrl_c().await.is_ok();
            if stopped {
                h.request_shutdown();
            }
        });
        if args.status_every > 0.0 {
            let h = handle.clone();
            let every = Duration::from_secs_f64(args.status_every);
            tokio::spawn(async move {
                let mut t = tokio::time::interval(every);
                t.tick().await;
                loop {
                    tokio::select! {
                        _ = t.tick() => eprint!("{}", h.status().table()),
                        _ = h.shutdown_requested() => break,
                    }
                }
            });
        }
        server.run_until_shutdown().await;
        let status = handle.status();
        eprintln!("evobot-server: stopped");
        eprint!("{}", status.table());
        if args.final_json {
            match serde_json::to_string(&status) {
                Ok(s) => println!("{s}"),
                Err(e) => eprintln!("evobot-server: cannot encode status: {e}"),
            }
        }
        ExitCode::SUCCESS
    })
}
