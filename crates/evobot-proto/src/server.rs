//! The central server: a star of links, one per robot (thesis A.2.2), on a
//! tokio runtime.
//!
//! Each link runs its own task around a sans-IO [`Session`]; the sessions'
//! events update one shared [`Fleet`]. Controllers read the fleet (the latest
//! packet of every robot, A.3.3) and send commands through a
//! [`ServerHandle`], in process, or over the JSON-lines control port (see
//! [`crate::control`]).
//!
//! Robots that disconnect and come back are picked up without a restart: a
//! v2 robot by the id in its hello, a serial robot by its port (the server
//! reopens the port until it answers again). Legacy robots on TCP have no
//! identity on the wire, so each connection gets a fresh id from
//! [`ServerConfig::legacy_tcp_ids`].

use std::collections::{BTreeMap, HashMap};
use std::net::SocketAddr;
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{Duration, Instant};

use tokio::io::{AsyncBufReadExt, AsyncReadExt, AsyncWriteExt, BufReader};
use tokio::net::{TcpListener, TcpStream};
use tokio::sync::{mpsc, watch};
use tokio::task::JoinSet;

use crate::control::{FleetStatus, Request, Response};
use crate::fleet::{Fleet, FleetEvent, Latest, RobotId};
use crate::link::{ByteStream, open_serial};
use crate::message::Command;
use crate::session::{Session, SessionConfig, SessionEvent};

/// A serial robot the server keeps a link to.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SerialSpec {
    /// Device path, e.g. `/dev/rfcomm0`.
    pub path: String,
    /// Baud rate (the EvoBot's is 115200).
    pub baud: u32,
    /// The id the robot gets if it speaks legacy (a v2 robot's hello wins).
    pub robot_id: RobotId,
}

/// What the server listens on and how its sessions behave.
#[derive(Debug, Clone)]
pub struct ServerConfig {
    /// Where robots connect over TCP (`None`: no TCP robots).
    pub robots_tcp: Option<SocketAddr>,
    /// Serial robots.
    pub serial: Vec<SerialSpec>,
    /// Where controllers connect (`None`: in-process control only).
    pub control_tcp: Option<SocketAddr>,
    /// Session behaviour: negotiation, heartbeats, answer timeouts.
    pub session: SessionConfig,
    /// First id given to legacy robots on TCP; later ones count up.
    pub legacy_tcp_ids: RobotId,
    /// Pause before a failed serial port is opened again.
    pub serial_retry: Duration,
}

impl Default for ServerConfig {
    fn default() -> Self {
        Self {
            robots_tcp: Some(SocketAddr::from(([127, 0, 0, 1], 7070))),
            serial: Vec::new(),
            control_tcp: Some(SocketAddr::from(([127, 0, 0, 1], 7071))),
            session: SessionConfig::default(),
            legacy_tcp_ids: 0x8000,
            serial_retry: Duration::from_secs(1),
        }
    }
}

/// Errors of the server.
#[derive(Debug, thiserror::Error)]
pub enum ServerError {
    /// A listening socket could not be bound.
    #[error("cannot listen on {addr}: {source}")]
    Bind {
        /// The address.
        addr: SocketAddr,
        /// Cause.
        #[source]
        source: std::io::Error,
    },
    /// A command named a robot without a link.
    #[error("robot {0} is not connected")]
    NotConnected(RobotId),
}

/// How the outside reaches one link task.
#[derive(Debug)]
struct LinkEntry {
    /// Which link task owns it (a reconnecting robot's new link replaces the
    /// old entry, and the old task must not remove the new one).
    link: u64,
    commands: mpsc::UnboundedSender<Command>,
}

#[derive(Debug)]
struct Shared {
    start: Instant,
    fleet: Mutex<Fleet>,
    links: Mutex<HashMap<RobotId, LinkEntry>>,
    link_errors: Mutex<BTreeMap<String, String>>,
    shutdown: watch::Sender<bool>,
}

impl Shared {
    fn now(&self) -> Duration {
        self.start.elapsed()
    }

    fn fleet(&self) -> MutexGuard<'_, Fleet> {
        // A panicking link task must not take the whole server down with a
        // poisoned lock: the fleet is plain counters, still consistent.
        self.fleet.lock().unwrap_or_else(|e| e.into_inner())
    }

    fn links(&self) -> MutexGuard<'_, HashMap<RobotId, LinkEntry>> {
        self.links.lock().unwrap_or_else(|e| e.into_inner())
    }

    fn link_errors(&self) -> MutexGuard<'_, BTreeMap<String, String>> {
        self.link_errors.lock().unwrap_or_else(|e| e.into_inner())
    }
}

/// The in-process controller API of a running server. Cheap to clone.
///
/// ```no_run
/// # async fn f() -> Result<(), Box<dyn std::error::Error>> {
/// use evobot_proto::message::Command;
/// use evobot_proto::server::{Server, ServerConfig};
/// let server = Server::start(ServerConfig::default()).await?;
/// let h = server.handle();
/// if let Some(latest) = h.latest(1) {
///     println!("robot 1 centre IR: {} mm", latest.packet.ir_mm[1]);
/// }
/// h.send_all(Command::Stop);
/// server.shutdown().await;
/// # Ok(()) }
/// ```
#[derive(Debug, Clone)]
pub struct ServerHandle {
    shared: Arc<Shared>,
}

impl ServerHandle {
    /// Server time since start.
    pub fn now(&self) -> Duration {
        self.shared.now()
    }

    /// The latest sensor packet of robot `id`.
    pub fn latest(&self, id: RobotId) -> Option<Latest> {
        self.shared.fleet().robot(id).and_then(|r| r.latest)
    }

    /// A copy of the whole fleet's bookkeeping.
    pub fn fleet(&self) -> Fleet {
        self.shared.fleet().clone()
    }

    /// The status view.
    pub fn status(&self) -> FleetStatus {
        let now = self.now();
        let mut s = FleetStatus::of(&self.shared.fleet(), now);
        s.link_errors = self.shared.link_errors().clone();
        s
    }

    /// Ids of the robots with a link up.
    pub fn connected(&self) -> Vec<RobotId> {
        let mut ids: Vec<RobotId> = self.shared.links().keys().copied().collect();
        ids.sort_unstable();
        ids
    }

    /// Queue `command` for robot `id`.
    pub fn send(&self, id: RobotId, command: Command) -> Result<(), ServerError> {
        let links = self.shared.links();
        let entry = links.get(&id).ok_or(ServerError::NotConnected(id))?;
        entry
            .commands
            .send(command)
            .map_err(|_| ServerError::NotConnected(id))
    }

    /// Queue `command` for every connected robot; returns how many.
    pub fn send_all(&self, command: Command) -> usize {
        self.shared
            .links()
            .values()
            .filter(|e| e.commands.send(command).is_ok())
            .count()
    }

    /// Ask every task to stop.
    pub fn request_shutdown(&self) {
        let _ = self.shared.shutdown.send(true);
    }

    /// Whether a shutdown was requested.
    pub fn is_shutting_down(&self) -> bool {
        *self.shared.shutdown.borrow()
    }

    /// Wait until a shutdown is requested.
    pub async fn shutdown_requested(&self) {
        let mut rx = self.shared.shutdown.subscribe();
        while !*rx.borrow_and_update() {
            if rx.changed().await.is_err() {
                return;
            }
        }
    }

    /// Answer one control request.
    pub fn handle_request(&self, request: Request) -> Response {
        match request {
            Request::Status => Response::Status(self.status()),
            Request::Latest { robot } => {
                let fleet = self.shared.fleet();
                let r = fleet.robot(robot);
                Response::Latest {
                    robot,
                    latest: r.and_then(|r| r.latest),
                    last_reply: r.and_then(|r| r.last_reply.clone()),
                }
            }
            Request::Send {
                robot: Some(id),
                command,
            } => match self.send(id, command) {
                Ok(()) => Response::Sent { robots: 1 },
                Err(e) => Response::Error {
                    message: e.to_string(),
                },
            },
            Request::Send {
                robot: None,
                command,
            } => Response::Sent {
                robots: self.send_all(command),
            },
            Request::Shutdown => {
                self.request_shutdown();
                Response::ShuttingDown
            }
        }
    }
}

/// A running server.
#[derive(Debug)]
pub struct Server {
    handle: ServerHandle,
    robots_addr: Option<SocketAddr>,
    control_addr: Option<SocketAddr>,
    tasks: JoinSet<()>,
}

impl Server {
    /// Bind the listeners, open the serial ports, and start serving.
    pub async fn start(config: ServerConfig) -> Result<Self, ServerError> {
        let (shutdown, _) = watch::channel(false);
        let shared = Arc::new(Shared {
            start: Instant::now(),
            fleet: Mutex::new(Fleet::default()),
            links: Mutex::new(HashMap::new()),
            link_errors: Mutex::new(BTreeMap::new()),
            shutdown,
        });
        let handle = ServerHandle { shared };
        let mut tasks = JoinSet::new();
        let link_ids = Arc::new(std::sync::atomic::AtomicU64::new(0));

        let mut robots_addr = None;
        if let Some(addr) = config.robots_tcp {
            let listener = TcpListener::bind(addr)
                .await
                .map_err(|source| ServerError::Bind { addr, source })?;
            robots_addr = listener.local_addr().ok();
            tasks.spawn(accept_robots(
                listener,
                handle.clone(),
                config.session.clone(),
                config.legacy_tcp_ids,
                Arc::clone(&link_ids),
            ));
        }
        let mut control_addr = None;
        if let Some(addr) = config.control_tcp {
            let listener = TcpListener::bind(addr)
                .await
                .map_err(|source| ServerError::Bind { addr, source })?;
            control_addr = listener.local_addr().ok();
            tasks.spawn(accept_controllers(listener, handle.clone()));
        }
        for spec in config.serial {
            tasks.spawn(serve_serial(
                spec,
                handle.clone(),
                config.session.clone(),
                config.serial_retry,
                Arc::clone(&link_ids),
            ));
        }
        Ok(Self {
            handle,
            robots_addr,
            control_addr,
            tasks,
        })
    }

    /// The controller API.
    pub fn handle(&self) -> ServerHandle {
        self.handle.clone()
    }

    /// Where robots connect over TCP (with the port the OS chose for `:0`).
    pub fn robots_addr(&self) -> Option<SocketAddr> {
        self.robots_addr
    }

    /// Where controllers connect.
    pub fn control_addr(&self) -> Option<SocketAddr> {
        self.control_addr
    }

    /// Stop every task and wait for them: links are closed after their
    /// pending output is written, so no queued command is half sent.
    pub async fn shutdown(mut self) {
        self.handle.request_shutdown();
        while self.tasks.join_next().await.is_some() {}
    }

    /// Run until a shutdown is requested (by a controller, or by the
    /// caller's signal handler through [`ServerHandle::request_shutdown`]),
    /// then stop cleanly.
    pub async fn run_until_shutdown(self) {
        self.handle.shutdown_requested().await;
        self.shutdown().await;
    }
}

async fn accept_robots(
    listener: TcpListener,
    handle: ServerHandle,
    session: SessionConfig,
    first_legacy_id: RobotId,
    link_ids: Arc<std::sync::atomic::AtomicU64>,
) {
    let mut next_legacy = first_legacy_id;
    let mut links = JoinSet::new();
    loop {
        tokio::select! {
            accepted = listener.accept() => {
                let Ok((stream, peer)) = accepted else { continue };
                let _ = stream.set_nodelay(true);
                let legacy_id = next_legacy;
                next_legacy = next_legacy.wrapping_add(1);
                let link = link_ids.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                links.spawn(run_link(
                    stream,
                    handle.clone(),
                    Session::new(session.clone(), legacy_id, format!("tcp {peer}"), handle.now()),
                    link,
                ));
            }
            _ = handle.shutdown_requested() => break,
            Some(_) = links.join_next(), if !links.is_empty() => {}
        }
    }
    while links.join_next().await.is_some() {}
}

async fn serve_serial(
    spec: SerialSpec,
    handle: ServerHandle,
    session: SessionConfig,
    retry: Duration,
    link_ids: Arc<std::sync::atomic::AtomicU64>,
) {
    while !handle.is_shutting_down() {
        match open_serial(&spec.path, spec.baud) {
            Ok(link) => {
                handle.shared.link_errors().remove(&spec.path);
                let id = link_ids.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                let s = Session::new(
                    session.clone(),
                    spec.robot_id,
                    spec.path.clone(),
                    handle.now(),
                );
                run_link(link.into_stream(), handle.clone(), s, id).await;
            }
            // Not silent: the status view shows why the port is not up.
            Err(e) => {
                handle
                    .shared
                    .link_errors()
                    .insert(spec.path.clone(), e.to_string());
            }
        }
        tokio::select! {
            _ = tokio::time::sleep(retry) => {}
            _ = handle.shutdown_requested() => break,
        }
    }
}

/// Drive one link: bytes in, events to the fleet, commands out.
async fn run_link<S: ByteStream>(
    mut stream: S,
    handle: ServerHandle,
    mut session: Session,
    link: u64,
) {
    let shared = &handle.shared;
    let (commands, mut command_rx) = mpsc::unbounded_channel();
    let mut robot: Option<RobotId> = None;
    let mut buf = vec![0u8; 4096];
    let mut tick = tokio::time::interval(session.tick_interval());
    tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    let mut shutdown = shared.shutdown.subscribe();
    let mut out = Vec::new();
    loop {
        let mut open = true;
        tokio::select! {
            read = stream.read(&mut buf) => match read {
                Ok(0) | Err(_) => open = false,
                Ok(n) => session.receive(&buf[..n], shared.now()),
            },
            Some(cmd) = command_rx.recv() => {
                // Only identified links are reachable, so this cannot fail;
                // if it did, the command is dropped with the link's state.
                let _ = session.send_command(cmd, shared.now());
            }
            _ = tick.tick() => session.tick(shared.now()),
            _ = shutdown.changed() => open = false,
        }
        // Apply everything the session learned under one lock.
        let now = shared.now();
        let mut identified = None;
        let mut withdrawn = None;
        {
            let mut fleet = None;
            while let Some(ev) = session.poll_event() {
                match ev {
                    SessionEvent::Identified {
                        robot_id,
                        protocol,
                        name,
                    } => {
                        let f = fleet.get_or_insert_with(|| shared.fleet());
                        // A link first taken for legacy that turned out v2:
                        // the provisional identity goes away.
                        if let Some(old) = robot.filter(|old| *old != robot_id) {
                            f.apply(old, FleetEvent::Disconnected, now);
                            f.forget_if_empty(old);
                            withdrawn = Some(old);
                        }
                        identified = Some(robot_id);
                        robot = Some(robot_id);
                        f.apply(robot_id, FleetEvent::Connected { protocol, name }, now);
                    }
                    SessionEvent::Fleet(e) => {
                        if let Some(id) = robot {
                            fleet
                                .get_or_insert_with(|| shared.fleet())
                                .apply(id, e, now);
                        }
                    }
                    // Section 10: a silent v2 link is lost; closing it lets
                    // the robot (or its reconnect loop) start over.
                    SessionEvent::TimedOut | SessionEvent::Closed => open = false,
                }
            }
        }
        if let Some(old) = withdrawn {
            let mut links = shared.links();
            if links.get(&old).is_some_and(|e| e.link == link) {
                links.remove(&old);
            }
        }
        if let Some(id) = identified {
            shared.links().insert(
                id,
                LinkEntry {
                    link,
                    commands: commands.clone(),
                },
            );
        }
        out.clear();
        while session.poll_transmit(&mut out) {}
        if !out.is_empty() && stream.write_all(&out).await.is_err() {
            open = false;
        }
        if !open {
            break;
        }
    }
    // Pending commands are counted, and a v2 robot is told goodbye (if the
    // link can still carry it).
    let now = shared.now();
    session.close(now);
    if let Some(id) = robot {
        let mut fleet = shared.fleet();
        while let Some(ev) = session.poll_event() {
            if let SessionEvent::Fleet(e) = ev {
                fleet.apply(id, e, now);
            }
        }
    }
    out.clear();
    while session.poll_transmit(&mut out) {}
    if !out.is_empty() {
        let _ = tokio::time::timeout(Duration::from_millis(200), stream.write_all(&out)).await;
    }
    let _ = stream.flush().await;
    let _ = stream.shutdown().await;
    if let Some(id) = robot {
        let mut links = shared.links();
        if links.get(&id).is_some_and(|e| e.link == link) {
            links.remove(&id);
            drop(links);
            shared
                .fleet()
                .apply(id, FleetEvent::Disconnected, shared.now());
        }
    }
}

async fn accept_controllers(listener: TcpListener, handle: ServerHandle) {
    let mut clients = JoinSet::new();
    loop {
        tokio::select! {
            accepted = listener.accept() => {
                if let Ok((stream, _)) = accepted {
                    clients.spawn(serve_controller(stream, handle.clone()));
                }
            }
            _ = handle.shutdown_requested() => break,
            Some(_) = clients.join_next(), if !clients.is_empty() => {}
        }
    }
    clients.abort_all();
    while clients.join_next().await.is_some() {}
}

/// Longest control request line accepted; a status request is a few bytes.
const MAX_CONTROL_LINE: usize = 64 * 1024;

async fn serve_controller(stream: TcpStream, handle: ServerHandle) {
    let (r, mut w) = stream.into_split();
    let mut lines = BufReader::new(r);
    let mut line = String::new();
    loop {
        line.clear();
        let mut limited = (&mut lines).take(MAX_CONTROL_LINE as u64);
        let read = tokio::select! {
            read = limited.read_line(&mut line) => read,
            _ = handle.shutdown_requested() => break,
        };
        match read {
            Ok(0) | Err(_) => break,
            Ok(_) => {}
        }
        let overlong = !line.ends_with('\n') && line.len() >= MAX_CONTROL_LINE;
        let response = if overlong {
            Response::Error {
                message: format!("request longer than {MAX_CONTROL_LINE} bytes"),
            }
        } else {
            match serde_json::from_str::<Request>(line.trim()) {
                Ok(req) => handle.handle_request(req),
                Err(e) => Response::Error {
                    message: format!("bad request: {e}"),
                },
            }
        };
        let mut text = serde_json::to_string(&response).unwrap_or_else(|e| {
            format!(r#"{{"reply":"error","message":"cannot encode response: {e}"}}"#)
        });
        text.push('\n');
        // After an overlong line the rest of it would be read as requests:
        // close instead.
        if w.write_all(text.as_bytes()).await.is_err() || overlong {
            break;
        }
    }
}
