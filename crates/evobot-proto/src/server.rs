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
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{Duration, Instant};

use tokio::io::{AsyncBufReadExt, AsyncReadExt, AsyncWriteExt, BufReader};
use tokio::net::{TcpListener, TcpSocket, TcpStream};
use tokio::sync::{Notify, watch};
use tokio::task::JoinSet;

use crate::control::{
    Addressed, FleetStatus, LatestRow, MAX_BATCH, Refusal, Request, Response, ServerCounters,
};
use crate::fleet::{Fleet, FleetEvent, Latest, LegacyIds, RobotId};
use crate::link::{ByteStream, open_serial};
use crate::message::Command;
use crate::session::{CommandQueue, Session, SessionConfig, SessionEvent};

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
    /// First id given to legacy robots on TCP; later ones count up to
    /// 65535 and never wrap below this (see [`LegacyIds`]).
    pub legacy_tcp_ids: RobotId,
    /// Pause before a failed serial port is opened again.
    pub serial_retry: Duration,
    /// Listen backlog of both TCP listeners (capped by the system's
    /// `somaxconn`).
    pub listen_backlog: u32,
    /// Most robot TCP links open at once; more are accepted and closed at
    /// once, counted `robot_links_refused`.
    pub max_robot_links: usize,
    /// Most controller connections open at once; more are accepted and
    /// closed at once, counted `controllers_refused`.
    pub max_controllers: usize,
    /// Commands queued per link at most (see [`CommandQueue`] for the
    /// policy when full).
    pub command_queue: usize,
    /// A link whose pending output makes no progress for this long (the
    /// peer stopped reading) is closed, counted `write_timeouts`.
    pub write_timeout: Duration,
    /// Records of robots whose link is down kept at most; the ones heard
    /// from longest ago are forgotten first, counted `records_expired`.
    pub max_departed_records: usize,
    /// Shared secret every control request must carry as `"token"` (`None`:
    /// no token; then the control address must be loopback unless
    /// `insecure_control`).
    pub control_token: Option<String>,
    /// Allow a control port on a non-loopback address without a token.
    pub insecure_control: bool,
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
            listen_backlog: 4096,
            max_robot_links: 4096,
            max_controllers: 64,
            command_queue: 64,
            write_timeout: Duration::from_secs(5),
            max_departed_records: 1024,
            control_token: None,
            insecure_control: false,
        }
    }
}

impl ServerConfig {
    /// The control port's exposure policy (docs/protocol.md section 3.6):
    /// a control address that is not loopback needs a token, unless
    /// `insecure_control` says otherwise. [`Server::start`] checks this
    /// before it binds anything.
    ///
    /// ```
    /// use evobot_proto::server::ServerConfig;
    /// let mut c = ServerConfig { control_tcp: Some("10.0.0.5:7071".parse().unwrap()), ..ServerConfig::default() };
    /// assert!(c.check_control().is_err());
    /// c.control_token = Some("s3cret".into());
    /// assert!(c.check_control().is_ok());
    /// ```
    pub fn check_control(&self) -> Result<(), ServerError> {
        match self.control_tcp {
            Some(addr)
                if !addr.ip().is_loopback()
                    && self.control_token.is_none()
                    && !self.insecure_control =>
            {
                Err(ServerError::InsecureControl(addr))
            }
            _ => Ok(()),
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
    /// A control port on a non-loopback address without a token.
    #[error(
        "control address {0} is not loopback: give a control token (--control-token-file) or allow it with --insecure"
    )]
    InsecureControl(SocketAddr),
    /// A command named a robot without a link.
    #[error("robot {0} is not connected")]
    NotConnected(RobotId),
    /// The robot's command queue is full (section 3.1 of docs/protocol.md).
    #[error("robot {robot}: command queue full ({capacity} commands), command refused")]
    QueueFull {
        /// The robot.
        robot: RobotId,
        /// The queue's capacity.
        capacity: usize,
    },
}

/// What a link task shares with the controllers.
#[derive(Debug)]
struct LinkPort {
    queue: Mutex<CommandQueue>,
    /// Wakes the link task: a command was queued, or it was evicted.
    wake: Notify,
    /// Server time (ms) the link last delivered a valid frame.
    last_heard_ms: AtomicU64,
    /// Set when a newer link took the robot over (the old one was dead).
    evicted: AtomicBool,
}

impl LinkPort {
    fn queue(&self) -> MutexGuard<'_, CommandQueue> {
        self.queue.lock().unwrap_or_else(|e| e.into_inner())
    }
}

/// How the outside reaches one link task.
#[derive(Debug)]
struct LinkEntry {
    /// Which link task owns it (a reconnecting robot's new link replaces the
    /// old entry, and the old task must not remove the new one).
    link: u64,
    port: Arc<LinkPort>,
}

#[derive(Debug)]
struct Shared {
    start: Instant,
    fleet: Mutex<Fleet>,
    links: Mutex<HashMap<RobotId, LinkEntry>>,
    link_errors: Mutex<BTreeMap<String, String>>,
    counters: Mutex<ServerCounters>,
    legacy_ids: Mutex<LegacyIds>,
    shutdown: watch::Sender<bool>,
    write_timeout: Duration,
    link_timeout: Duration,
    command_queue: usize,
    max_departed: usize,
    control_token: Option<String>,
}

impl Shared {
    fn new(config: &ServerConfig) -> Arc<Self> {
        let (shutdown, _) = watch::channel(false);
        Arc::new(Shared {
            start: Instant::now(),
            fleet: Mutex::new(Fleet::default()),
            links: Mutex::new(HashMap::new()),
            link_errors: Mutex::new(BTreeMap::new()),
            counters: Mutex::new(ServerCounters::default()),
            legacy_ids: Mutex::new(LegacyIds::new(config.legacy_tcp_ids)),
            shutdown,
            write_timeout: config.write_timeout,
            link_timeout: config.session.link_timeout,
            command_queue: config.command_queue,
            max_departed: config.max_departed_records,
            control_token: config.control_token.clone(),
        })
    }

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

    fn counters(&self) -> MutexGuard<'_, ServerCounters> {
        self.counters.lock().unwrap_or_else(|e| e.into_inner())
    }

    fn legacy_ids(&self) -> MutexGuard<'_, LegacyIds> {
        self.legacy_ids.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Reserve a legacy id no known robot and no open link has.
    fn allocate_legacy_id(&self) -> Option<RobotId> {
        let mut ids = self.legacy_ids();
        let fleet = self.fleet();
        let links = self.links();
        ids.allocate(|id| fleet.robot(id).is_some() || links.contains_key(&id))
            .ok()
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

    /// The status view (the first [`crate::control::MAX_STATUS_ROWS`]
    /// robots; see [`Request::Robots`] for the others).
    pub fn status(&self) -> FleetStatus {
        let now = self.now();
        let mut s = FleetStatus::of(&self.shared.fleet(), now);
        s.link_errors = self.shared.link_errors().clone();
        s.server = *self.shared.counters();
        s
    }

    /// The server's own counters.
    pub fn server_counters(&self) -> ServerCounters {
        *self.shared.counters()
    }

    /// Ids of the robots with a link up.
    pub fn connected(&self) -> Vec<RobotId> {
        let mut ids: Vec<RobotId> = self.shared.links().keys().copied().collect();
        ids.sort_unstable();
        ids
    }

    /// Queue `command` for robot `id`. A full queue refuses it
    /// ([`ServerError::QueueFull`], counted `commands_queue_full`).
    pub fn send(&self, id: RobotId, command: Command) -> Result<(), ServerError> {
        let port = {
            let links = self.shared.links();
            let entry = links.get(&id).ok_or(ServerError::NotConnected(id))?;
            Arc::clone(&entry.port)
        };
        self.queue_on(id, &port, command)
    }

    fn queue_on(&self, id: RobotId, port: &LinkPort, command: Command) -> Result<(), ServerError> {
        let pushed = port.queue().push(command);
        let now = self.now();
        match pushed {
            Ok(superseded) => {
                port.wake.notify_one();
                if superseded > 0 {
                    let mut fleet = self.shared.fleet();
                    for _ in 0..superseded {
                        fleet.apply(id, FleetEvent::CommandCoalesced, now);
                    }
                }
                Ok(())
            }
            Err(full) => {
                self.shared
                    .fleet()
                    .apply(id, FleetEvent::CommandQueueFull, now);
                Err(ServerError::QueueFull {
                    robot: id,
                    capacity: full.capacity,
                })
            }
        }
    }

    /// Queue `command` for every connected robot; returns how many took it
    /// (a robot whose queue is full is skipped and counted).
    pub fn send_all(&self, command: Command) -> usize {
        let ports: Vec<(RobotId, Arc<LinkPort>)> = self
            .shared
            .links()
            .iter()
            .map(|(id, e)| (*id, Arc::clone(&e.port)))
            .collect();
        ports
            .iter()
            .filter(|(id, port)| self.queue_on(*id, port, command).is_ok())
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
            Request::Robots { after, limit } => {
                let fleet = self.shared.fleet();
                let robots = FleetStatus::rows(&fleet, self.now(), after, limit);
                let next = robots
                    .last()
                    .map(|r| r.id)
                    .filter(|last| fleet.robots().any(|(id, _)| id > *last));
                Response::Robots { robots, next }
            }
            Request::Latest { robot } => {
                let fleet = self.shared.fleet();
                let r = fleet.robot(robot);
                Response::Latest {
                    robot,
                    latest: r.and_then(|r| r.latest),
                    last_reply: r.and_then(|r| r.last_reply.clone()),
                }
            }
            Request::LatestMany { robots } if robots.len() > MAX_BATCH => Response::Error {
                message: format!(
                    "latest_many for {} robots, at most {MAX_BATCH}",
                    robots.len()
                ),
            },
            Request::LatestMany { robots } => {
                let fleet = self.shared.fleet();
                let rows = robots
                    .into_iter()
                    .map(|robot| {
                        let r = fleet.robot(robot);
                        LatestRow {
                            robot,
                            latest: r.and_then(|r| r.latest),
                            last_reply: r.and_then(|r| r.last_reply.clone()),
                        }
                    })
                    .collect();
                Response::LatestMany { rows }
            }
            Request::SendMany { commands } if commands.len() > MAX_BATCH => Response::Error {
                message: format!(
                    "send_many with {} commands, at most {MAX_BATCH}",
                    commands.len()
                ),
            },
            Request::SendMany { commands } => {
                let mut refused = Vec::new();
                let total = commands.len();
                for Addressed { robot, command } in commands {
                    if let Err(e) = self.send(robot, command) {
                        refused.push(Refusal {
                            robot,
                            message: e.to_string(),
                        });
                    }
                }
                Response::SentMany {
                    queued: total - refused.len(),
                    refused,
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

/// Longest a shutdown waits for the tasks before it aborts them: links get
/// their last bytes out within [`CLOSE_GRACE`], so this only bounds peers
/// and devices that block even that.
const SHUTDOWN_GRACE: Duration = Duration::from_secs(5);

/// Longest a closing link spends writing its last bytes (the `Bye`),
/// flushing and shutting the stream down, each.
const CLOSE_GRACE: Duration = Duration::from_millis(200);

/// Output a link holds unwritten before it stops taking commands from its
/// queue (which then fills and refuses): a peer that stops reading costs at
/// most this much memory plus its heartbeats until the write timeout.
const OUT_HIGH_WATER: usize = 16 * 1024;

/// Back-off after a failed `accept` (out of file descriptors...): doubles
/// from the first to the last, and starts over after a success.
const ACCEPT_BACKOFF: (Duration, Duration) = (Duration::from_millis(5), Duration::from_secs(1));

/// Bind a TCP listener with an explicit backlog.
fn listen(addr: SocketAddr, backlog: u32) -> std::io::Result<TcpListener> {
    let socket = if addr.is_ipv4() {
        TcpSocket::new_v4()?
    } else {
        TcpSocket::new_v6()?
    };
    #[cfg(unix)]
    socket.set_reuseaddr(true)?;
    socket.bind(addr)?;
    socket.listen(backlog)
}

impl Server {
    /// Bind the listeners, open the serial ports, and start serving.
    pub async fn start(config: ServerConfig) -> Result<Self, ServerError> {
        config.check_control()?;
        let shared = Shared::new(&config);
        let handle = ServerHandle { shared };
        let mut tasks = JoinSet::new();
        let link_ids = Arc::new(AtomicU64::new(0));

        let mut robots_addr = None;
        if let Some(addr) = config.robots_tcp {
            let listener = listen(addr, config.listen_backlog)
                .map_err(|source| ServerError::Bind { addr, source })?;
            robots_addr = listener.local_addr().ok();
            tasks.spawn(accept_robots(
                listener,
                handle.clone(),
                config.session.clone(),
                config.max_robot_links,
                Arc::clone(&link_ids),
            ));
        }
        let mut control_addr = None;
        if let Some(addr) = config.control_tcp {
            let listener = listen(addr, config.listen_backlog)
                .map_err(|source| ServerError::Bind { addr, source })?;
            control_addr = listener.local_addr().ok();
            tasks.spawn(accept_controllers(
                listener,
                handle.clone(),
                config.max_controllers,
            ));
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
    /// pending output is written (each within a bounded time), so no queued
    /// command is half sent. Whatever the peers do, this returns within
    /// about 5 s: tasks still running then are aborted.
    pub async fn shutdown(mut self) {
        self.handle.request_shutdown();
        let joined = tokio::time::timeout(SHUTDOWN_GRACE, async {
            while self.tasks.join_next().await.is_some() {}
        })
        .await;
        if joined.is_err() {
            self.tasks.abort_all();
            while self.tasks.join_next().await.is_some() {}
        }
    }

    /// Run until a shutdown is requested (by a controller, or by the
    /// caller's signal handler through [`ServerHandle::request_shutdown`]),
    /// then stop cleanly.
    pub async fn run_until_shutdown(self) {
        self.handle.shutdown_requested().await;
        self.shutdown().await;
    }
}

/// Doubling pause after failed accepts.
#[derive(Debug)]
struct Backoff {
    next: Duration,
}

impl Backoff {
    fn new() -> Self {
        Self {
            next: ACCEPT_BACKOFF.0,
        }
    }

    fn reset(&mut self) {
        self.next = ACCEPT_BACKOFF.0;
    }

    fn step(&mut self) -> Duration {
        let d = self.next;
        self.next = (self.next * 2).min(ACCEPT_BACKOFF.1);
        d
    }
}

/// After a failed accept: count it and pause (a failing accept is usually
/// the file-descriptor limit, which retrying at once only spins on). Returns
/// false when a shutdown came during the pause.
async fn accept_failed(handle: &ServerHandle, backoff: &mut Backoff) -> bool {
    handle.shared.counters().accept_errors += 1;
    tokio::select! {
        _ = tokio::time::sleep(backoff.step()) => true,
        _ = handle.shutdown_requested() => false,
    }
}

async fn accept_robots(
    listener: TcpListener,
    handle: ServerHandle,
    session: SessionConfig,
    max_links: usize,
    link_ids: Arc<AtomicU64>,
) {
    let mut links = JoinSet::new();
    let mut backoff = Backoff::new();
    loop {
        tokio::select! {
            accepted = listener.accept() => {
                let (stream, peer) = match accepted {
                    Ok(a) => a,
                    Err(_) => {
                        if accept_failed(&handle, &mut backoff).await {
                            continue;
                        }
                        break;
                    }
                };
                backoff.reset();
                if links.len() >= max_links {
                    handle.shared.counters().robot_links_refused += 1;
                    drop(stream);
                    continue;
                }
                let Some(legacy_id) = handle.shared.allocate_legacy_id() else {
                    handle.shared.counters().legacy_ids_exhausted += 1;
                    drop(stream);
                    continue;
                };
                let _ = stream.set_nodelay(true);
                let link = link_ids.fetch_add(1, Ordering::Relaxed);
                let h = handle.clone();
                let s = Session::new(session.clone(), legacy_id, format!("tcp {peer}"), handle.now());
                links.spawn(async move {
                    run_link(stream, h.clone(), s, link).await;
                    h.shared.legacy_ids().release(legacy_id);
                });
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
    link_ids: Arc<AtomicU64>,
) {
    while !handle.is_shutting_down() {
        match open_serial(&spec.path, spec.baud) {
            Ok(link) => {
                handle.shared.link_errors().remove(&spec.path);
                let id = link_ids.fetch_add(1, Ordering::Relaxed);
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

fn as_ms(d: Duration) -> u64 {
    d.as_millis().min(u128::from(u64::MAX)) as u64
}

/// Drive one link: bytes in, events to the fleet, commands out.
///
/// Every wait is in one `select!`: reading, writing (only what the socket
/// takes, so a peer that stops reading never blocks the timers), the
/// link's tick, commands and shutdown. Output beyond [`OUT_HIGH_WATER`]
/// stops the intake of commands, and output that makes no progress for the
/// write timeout ends the link.
async fn run_link<S: ByteStream>(stream: S, handle: ServerHandle, mut session: Session, link: u64) {
    let shared = &handle.shared;
    let (mut reader, mut stream) = tokio::io::split(stream);
    let port = Arc::new(LinkPort {
        queue: Mutex::new(CommandQueue::new(shared.command_queue)),
        wake: Notify::new(),
        last_heard_ms: AtomicU64::new(as_ms(shared.now())),
        evicted: AtomicBool::new(false),
    });
    let mut robot: Option<RobotId> = None;
    // Whether this link's identity was entered in the fleet (a refused
    // link never touches the record of the robot it claimed).
    let mut owns_record = false;
    let mut buf = vec![0u8; 4096];
    let mut tick = tokio::time::interval(session.tick_interval());
    tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    let mut shutdown = shared.shutdown.subscribe();
    let mut out: Vec<u8> = Vec::new();
    let mut written = 0usize;
    let mut last_progress = shared.now();
    loop {
        let mut open = true;
        let unwritten = out.len() - written;
        tokio::select! {
            read = reader.read(&mut buf) => match read {
                Ok(0) | Err(_) => open = false,
                Ok(n) => {
                    session.receive(&buf[..n], shared.now());
                    port.last_heard_ms.store(as_ms(session.last_heard()), Ordering::Relaxed);
                }
            },
            w = stream.write(&out[written..]), if unwritten > 0 => match w {
                Ok(0) | Err(_) => open = false,
                Ok(n) => {
                    written += n;
                    last_progress = shared.now();
                }
            },
            // Commands are taken below; this only wakes the task.
            _ = port.wake.notified() => {}
            _ = tick.tick() => {
                let now = shared.now();
                session.tick(now);
                if unwritten > 0 && now.saturating_sub(last_progress) >= shared.write_timeout {
                    shared.counters().write_timeouts += 1;
                    open = false;
                }
            }
            _ = shutdown.changed() => open = false,
        }
        if port.evicted.load(Ordering::Relaxed) {
            open = false;
        }
        // Take queued commands while the session has room in flight and the
        // output is not backed up; the rest wait in the bounded queue.
        if open && robot.is_some() {
            let now = shared.now();
            while session.can_send_command() && out.len() - written < OUT_HIGH_WATER {
                let Some(cmd) = port.queue().pop() else { break };
                // Only identified links are reachable, so this cannot fail.
                let _ = session.send_command(cmd, now);
                let mut more = Vec::new();
                while session.poll_transmit(&mut more) {}
                if out.len() == written {
                    last_progress = now;
                }
                out.extend_from_slice(&more);
            }
        }
        // Apply everything the session learned under one lock.
        let now = shared.now();
        let mut withdrawn = None;
        let mut refused = None;
        {
            let mut fleet = None;
            while let Some(ev) = session.poll_event() {
                match ev {
                    SessionEvent::Identified {
                        robot_id,
                        protocol,
                        name,
                    } => {
                        // Section 3.2: a live robot's id is not taken over.
                        if robot != Some(robot_id) && !claim(shared, robot_id, link, &port, now) {
                            let f = fleet.get_or_insert_with(|| shared.fleet());
                            f.apply(robot_id, FleetEvent::IdConflict, now);
                            refused = Some(robot_id);
                            session.refuse_identity(now);
                            continue;
                        }
                        let f = fleet.get_or_insert_with(|| shared.fleet());
                        // A link first taken for legacy that turned out v2:
                        // the provisional identity goes away.
                        if let Some(old) = robot.filter(|old| *old != robot_id) {
                            f.apply(old, FleetEvent::Disconnected, now);
                            f.forget_if_empty(old);
                            withdrawn = Some(old);
                        }
                        robot = Some(robot_id);
                        owns_record = true;
                        f.apply(robot_id, FleetEvent::Connected { protocol, name }, now);
                    }
                    SessionEvent::Fleet(e) => {
                        if let Some(id) = robot.filter(|_| refused.is_none()) {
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
        if refused.is_some() {
            shared.counters().id_conflicts += 1;
            // The provisional legacy identity, if any, is given up too.
            if let Some(old) = robot.take() {
                withdraw(shared, old, link);
            }
            owns_record = false;
        }
        if let Some(old) = withdrawn {
            let mut links = shared.links();
            if links.get(&old).is_some_and(|e| e.link == link) {
                links.remove(&old);
            }
        }
        if out.len() == written {
            out.clear();
            written = 0;
        }
        let before = out.len();
        while session.poll_transmit(&mut out) {}
        if before == written && out.len() > before {
            last_progress = now;
        }
        if !open {
            break;
        }
    }
    // Pending commands are counted, and a v2 robot is told goodbye (if the
    // link can still carry it).
    let now = shared.now();
    session.close(now);
    let dropped = port.queue().clear() as u64;
    if let Some(id) = robot.filter(|_| owns_record) {
        let mut fleet = shared.fleet();
        while let Some(ev) = session.poll_event() {
            if let SessionEvent::Fleet(e) = ev {
                fleet.apply(id, e, now);
            }
        }
        if dropped > 0 {
            fleet.apply(id, FleetEvent::CommandsDropped(dropped), now);
        }
    }
    while session.poll_transmit(&mut out) {}
    if out.len() > written {
        let _ = tokio::time::timeout(CLOSE_GRACE, stream.write_all(&out[written..])).await;
    }
    let _ = tokio::time::timeout(CLOSE_GRACE, stream.flush()).await;
    let _ = tokio::time::timeout(CLOSE_GRACE, stream.shutdown()).await;
    if let Some(id) = robot.filter(|_| owns_record) {
        withdraw(shared, id, link);
        if session.idle() {
            // A link that never said anything leaves no record behind.
            shared.fleet().forget_if_empty(id);
        }
    }
    if session.idle() {
        shared.counters().idle_links_closed += 1;
    }
}

/// Register `link` as robot `id`'s, unless a live link has it: the policy
/// of section 3.2 of docs/protocol.md. A link is live if it delivered a
/// valid frame within the link timeout; a dead one is evicted.
fn claim(shared: &Shared, id: RobotId, link: u64, port: &Arc<LinkPort>, now: Duration) -> bool {
    let mut links = shared.links();
    if let Some(old) = links.get(&id)
        && old.link != link
    {
        let heard = Duration::from_millis(old.port.last_heard_ms.load(Ordering::Relaxed));
        if now.saturating_sub(heard) < shared.link_timeout {
            return false;
        }
        old.port.evicted.store(true, Ordering::Relaxed);
        old.port.wake.notify_one();
    }
    links.insert(
        id,
        LinkEntry {
            link,
            port: Arc::clone(port),
        },
    );
    true
}

/// Link `link` no longer serves robot `id`: if it still owns the entry, the
/// robot is marked disconnected, and old departed records are pruned.
fn withdraw(shared: &Shared, id: RobotId, link: u64) {
    let mut links = shared.links();
    if links.get(&id).is_some_and(|e| e.link == link) {
        links.remove(&id);
        drop(links);
        let mut fleet = shared.fleet();
        fleet.apply(id, FleetEvent::Disconnected, shared.now());
        let expired = fleet.prune_departed(shared.max_departed);
        drop(fleet);
        if expired > 0 {
            shared.counters().records_expired += expired as u64;
        }
    }
}

async fn accept_controllers(listener: TcpListener, handle: ServerHandle, max_clients: usize) {
    let mut clients = JoinSet::new();
    let mut backoff = Backoff::new();
    loop {
        tokio::select! {
            accepted = listener.accept() => {
                match accepted {
                    Ok((stream, _)) => {
                        backoff.reset();
                        if clients.len() >= max_clients {
                            handle.shared.counters().controllers_refused += 1;
                            drop(stream);
                        } else {
                            clients.spawn(serve_controller(stream, handle.clone()));
                        }
                    }
                    Err(_) => {
                        if !accept_failed(&handle, &mut backoff).await {
                            break;
                        }
                    }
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

/// A controller that does not read its responses for this long is dropped.
const CONTROL_WRITE_TIMEOUT: Duration = Duration::from_secs(5);

/// Compare two secrets in time independent of where they differ.
fn same_secret(a: &[u8], b: &[u8]) -> bool {
    a.len() == b.len() && a.iter().zip(b).fold(0u8, |acc, (x, y)| acc | (x ^ y)) == 0
}

/// The response to one request line (without its LF), and whether the
/// connection must be closed after it.
fn answer_line(handle: &ServerHandle, line: &[u8]) -> (Response, bool) {
    let bad = |message: String| (Response::Error { message }, false);
    // Section 3.6: invalid UTF-8 is a bad request like malformed JSON.
    let text = match std::str::from_utf8(line) {
        Ok(t) => t,
        Err(e) => return bad(format!("bad request: invalid UTF-8: {e}")),
    };
    let value: serde_json::Value = match serde_json::from_str(text.trim()) {
        Ok(v) => v,
        Err(e) => return bad(format!("bad request: {e}")),
    };
    if let Some(want) = &handle.shared.control_token {
        let given = value.get("token").and_then(|t| t.as_str());
        if !given.is_some_and(|g| same_secret(g.as_bytes(), want.as_bytes())) {
            handle.shared.counters().control_unauthorized += 1;
            // Closing makes guessing cost a connection per try.
            return (
                Response::Error {
                    message: "unauthorized: missing or wrong token".to_string(),
                },
                true,
            );
        }
    }
    match serde_json::from_value::<Request>(value) {
        Ok(req) => (handle.handle_request(req), false),
        Err(e) => bad(format!("bad request: {e}")),
    }
}

async fn serve_controller(stream: TcpStream, handle: ServerHandle) {
    let (r, mut w) = stream.into_split();
    let mut lines = BufReader::new(r);
    let mut line = Vec::new();
    loop {
        line.clear();
        let mut limited = (&mut lines).take(MAX_CONTROL_LINE as u64);
        let read = tokio::select! {
            read = limited.read_until(b'\n', &mut line) => read,
            _ = handle.shutdown_requested() => break,
        };
        match read {
            Ok(0) | Err(_) => break,
            Ok(_) => {}
        }
        let overlong = !line.ends_with(b"\n") && line.len() >= MAX_CONTROL_LINE;
        let (response, close) = if overlong {
            (
                Response::Error {
                    message: format!("request longer than {MAX_CONTROL_LINE} bytes"),
                },
                true,
            )
        } else {
            answer_line(&handle, &line)
        };
        let mut text = serde_json::to_string(&response).unwrap_or_else(|e| {
            format!(r#"{{"reply":"error","message":"cannot encode response: {e}"}}"#)
        });
        text.push('\n');
        // After an overlong line the rest of it would be read as requests:
        // close instead.
        let wrote = tokio::time::timeout(CONTROL_WRITE_TIMEOUT, w.write_all(text.as_bytes())).await;
        if !matches!(wrote, Ok(Ok(()))) || close {
            break;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::v2;

    /// A link over an in-memory pipe whose robot end says Hello, then
    /// heartbeats every 100 ms (so its link never times out), and never
    /// reads: the server's output backs up in the pipe's 256 bytes.
    struct Stuck {
        handle: ServerHandle,
        link: tokio::task::JoinHandle<()>,
        _robot: tokio::task::JoinHandle<()>,
    }

    fn stuck_link(config: ServerConfig) -> Stuck {
        let handle = ServerHandle {
            shared: Shared::new(&config),
        };
        let (server_end, mut robot_end) = tokio::io::duplex(256);
        let session = Session::new(config.session.clone(), 0x8000, "pipe", handle.now());
        let link = tokio::spawn(run_link(server_end, handle.clone(), session, 0));
        let robot = tokio::spawn(async move {
            for seq in 0u32.. {
                let message = if seq == 0 {
                    v2::Message::Hello(v2::Hello {
                        versions: v2::VersionSet::V2,
                        ..v2::Hello::default()
                    })
                } else {
                    v2::Message::Heartbeat
                };
                let frame = v2::Frame {
                    robot_id: 9,
                    seq,
                    robot_time_ms: seq * 100,
                    message,
                };
                if robot_end
                    .write_all(&frame.to_bytes().unwrap())
                    .await
                    .is_err()
                {
                    return;
                }
                tokio::time::sleep(Duration::from_millis(100)).await;
            }
        });
        Stuck {
            handle,
            link,
            _robot: robot,
        }
    }

    /// Queue commands until the link's queue refuses one (bounded: the
    /// in-flight window and the queue).
    async fn fill(h: &ServerHandle) -> usize {
        let deadline = tokio::time::Instant::now() + Duration::from_secs(10);
        while h.connected() != [9] {
            assert!(tokio::time::Instant::now() < deadline, "not identified");
            tokio::time::sleep(Duration::from_millis(10)).await;
        }
        let mut queued = 0;
        loop {
            match h.send(9, Command::ReadIr) {
                Ok(()) => queued += 1,
                Err(ServerError::QueueFull { .. }) => return queued,
                Err(e) => panic!("{e}"),
            }
            assert!(queued < 10_000, "the queue is not bounded");
            tokio::task::yield_now().await;
        }
    }

    #[tokio::test]
    async fn a_peer_that_stops_reading_is_ended_by_the_write_timeout() {
        let config = ServerConfig {
            write_timeout: Duration::from_millis(500),
            ..ServerConfig::default()
        };
        let stuck = stuck_link(config);
        let h = stuck.handle.clone();
        let queued = fill(&h).await;
        assert!(queued <= 64 + 32, "{queued}");
        // The link task is not blocked in a write: its timers run, and the
        // write timeout ends it (bound generous: 10 s for 0.5 s).
        tokio::time::timeout(Duration::from_secs(10), stuck.link)
            .await
            .expect("the stuck link never ended")
            .unwrap();
        assert_eq!(h.server_counters().write_timeouts, 1);
        let r = h.fleet().robot(9).cloned().unwrap();
        assert!(!r.connected);
        assert_eq!(r.counters.commands_queue_full, 1);
        // Every command handed to the link is accounted for.
        let c = r.counters;
        assert_eq!(c.commands_sent + c.commands_dropped, queued as u64);
        assert_eq!(c.commands_sent, c.commands_unanswered);
    }

    #[tokio::test]
    async fn shutdown_ends_a_link_whose_peer_stops_reading() {
        let config = ServerConfig {
            write_timeout: Duration::from_secs(3600),
            ..ServerConfig::default()
        };
        let stuck = stuck_link(config);
        let h = stuck.handle.clone();
        fill(&h).await;
        tokio::time::sleep(Duration::from_millis(200)).await;
        assert!(!stuck.link.is_finished());
        h.request_shutdown();
        // The last bytes get 200 ms each to go out; 10 s is generous.
        tokio::time::timeout(Duration::from_secs(10), stuck.link)
            .await
            .expect("shutdown waited for a peer that does not read")
            .unwrap();
        assert!(!h.fleet().robot(9).unwrap().connected);
    }

    #[test]
    fn accept_back_off_doubles_to_its_cap_and_resets() {
        let mut b = Backoff::new();
        let steps: Vec<Duration> = (0..12).map(|_| b.step()).collect();
        assert_eq!(steps[0], ACCEPT_BACKOFF.0);
        assert_eq!(steps[1], ACCEPT_BACKOFF.0 * 2);
        assert_eq!(*steps.last().unwrap(), ACCEPT_BACKOFF.1);
        b.reset();
        assert_eq!(b.step(), ACCEPT_BACKOFF.0);
    }
}
