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
        Ok(ServerConfig {
            robots_tcp: addr(&args.listen)?,
            control_tcp: addr(&args.control)?,
            serial: serial_specs(&args)?,
            ..ServerConfig::default()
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
            if tokio::signal::ctrl_c().await.is_ok() {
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
