//! A ROS 1 node: registration with the master, the slave XML-RPC API, TCPROS publishers and
//! subscribers, and a watch on the master.
//!
//! Threads, all of them blocking `std::net` and none on the control thread: one serves the
//! slave API, one accepts TCPROS subscribers of this node's topics, one per publisher this
//! node subscribes to reads its messages, one pings the master. The control thread only
//! touches mutex-guarded latest values and writes published messages to sockets with a short
//! write timeout (a subscriber that cannot keep up is dropped and counted, never waited for).

use super::msg::Message;
use super::xmlrpc::{self, RpcError, Value};
use std::boxed::Box;
use std::collections::BTreeMap;
use std::io::{Read, Write};
use std::net::{Shutdown, TcpListener, TcpStream};
use std::string::{String, ToString};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex, PoisonError};
use std::thread::{self, JoinHandle};
use std::time::{Duration, Instant as StdInstant};
use std::vec::Vec;
use std::{format, vec};

/// How a node finds and reaches the ROS graph.
#[derive(Clone, Debug, PartialEq)]
pub struct NodeConfig {
    /// The master (`ROS_MASTER_URI`, e.g. `http://hsrb.local:11311`).
    pub master_uri: String,
    /// The node's name (`/ramm_deploy`).
    pub name: String,
    /// The host name or address other nodes reach this one at (`ROS_IP` / `ROS_HOSTNAME`;
    /// set it when the master runs on another machine).
    pub host: String,
    /// Bound of every XML-RPC exchange and TCPROS handshake.
    pub rpc_timeout: Duration,
    /// How often the master is pinged.
    pub master_ping: Duration,
    /// Write timeout of a published message to one subscriber; one that blocks longer is
    /// dropped.
    pub write_timeout: Duration,
}

impl NodeConfig {
    /// `name` on the master and host of the environment (`ROS_MASTER_URI`, default
    /// `http://localhost:11311`; `ROS_IP`, then `ROS_HOSTNAME`, default `localhost`).
    pub fn from_env(name: &str) -> Self {
        let var = |k: &str| std::env::var(k).ok().filter(|v| !v.is_empty());
        Self {
            master_uri: var("ROS_MASTER_URI").unwrap_or_else(|| "http://localhost:11311".into()),
            name: if name.starts_with('/') { name.into() } else { format!("/{name}") },
            host: var("ROS_IP")
                .or_else(|| var("ROS_HOSTNAME"))
                .unwrap_or_else(|| "localhost".into()),
            rpc_timeout: Duration::from_millis(500),
            master_ping: Duration::from_millis(200),
            write_timeout: Duration::from_millis(20),
        }
    }
}

/// Why the node failed.
#[derive(Clone, Debug, PartialEq)]
pub enum NodeError {
    /// A socket could not be opened.
    Io(String),
    /// The master or a peer refused or failed a call.
    Rpc(RpcError),
    /// A TCPROS handshake was refused (type or MD5 mismatch, unknown topic).
    Handshake(String),
}

impl core::fmt::Display for NodeError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            NodeError::Io(e) => write!(f, "ROS node socket: {e}"),
            NodeError::Rpc(e) => write!(f, "{e}"),
            NodeError::Handshake(e) => write!(f, "TCPROS handshake: {e}"),
        }
    }
}

impl std::error::Error for NodeError {}

impl From<RpcError> for NodeError {
    fn from(e: RpcError) -> Self {
        NodeError::Rpc(e)
    }
}

fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(PoisonError::into_inner)
}

/// A TCPROS connection header: `u32` length, then `u32`-prefixed `key=value` fields.
pub fn encode_header(fields: &[(&str, &str)]) -> Vec<u8> {
    let mut body = Vec::new();
    for (k, v) in fields {
        let f = format!("{k}={v}");
        body.extend_from_slice(&(f.len() as u32).to_le_bytes());
        body.extend_from_slice(f.as_bytes());
    }
    let mut out = (body.len() as u32).to_le_bytes().to_vec();
    out.extend_from_slice(&body);
    out
}

fn read_exact_n(s: &mut TcpStream, n: usize) -> std::io::Result<Vec<u8>> {
    let mut v = vec![0u8; n];
    s.read_exact(&mut v)?;
    Ok(v)
}

fn read_u32(s: &mut TcpStream) -> std::io::Result<u32> {
    let mut b = [0u8; 4];
    s.read_exact(&mut b)?;
    Ok(u32::from_le_bytes(b))
}

/// Reads a connection header (at most 1 MiB).
///
/// # Errors
/// [`NodeError::Io`] / [`NodeError::Handshake`].
pub fn read_header(s: &mut TcpStream) -> Result<BTreeMap<String, String>, NodeError> {
    let io = |e: std::io::Error| NodeError::Io(e.to_string());
    let n = read_u32(s).map_err(io)? as usize;
    if n > 1 << 20 {
        return Err(NodeError::Handshake(format!("a header of {n} bytes")));
    }
    let body = read_exact_n(s, n).map_err(io)?;
    let mut fields = BTreeMap::new();
    let mut rest = body.as_slice();
    while rest.len() >= 4 {
        let (len, tail) = rest.split_at(4);
        let len = u32::from_le_bytes(<[u8; 4]>::try_from(len).unwrap_or_default()) as usize;
        let Some(field) = tail.get(..len) else {
            return Err(NodeError::Handshake("a header field overruns the header".into()));
        };
        let field = String::from_utf8_lossy(field);
        if let Some((k, v)) = field.split_once('=') {
            fields.insert(k.to_string(), v.to_string());
        }
        rest = tail.get(len..).unwrap_or_default();
    }
    Ok(fields)
}

/// Counters of a subscription.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct SubStats {
    /// Messages received.
    pub received: u64,
    /// Messages that did not decode as the topic's type.
    pub malformed: u64,
    /// Connections to publishers made.
    pub connections: u64,
    /// Connections that failed or ended.
    pub disconnects: u64,
}

type Sink = Box<dyn FnMut(&[u8]) -> bool + Send>;

struct Sub {
    topic: String,
    kind: &'static str,
    md5: &'static str,
    sink: Mutex<Sink>,
    /// Publishers the master named, and whether a reader is connected to each.
    publishers: Mutex<BTreeMap<String, bool>>,
    stats: Mutex<SubStats>,
}

struct Pub {
    topic: String,
    kind: &'static str,
    md5: &'static str,
    definition: &'static str,
    latch: bool,
    conns: Mutex<Vec<TcpStream>>,
    last: Mutex<Option<Vec<u8>>>,
    dropped: AtomicU64,
    /// Subscribers the master named when the topic was advertised.
    registered: AtomicU64,
}

struct Inner {
    cfg: NodeConfig,
    slave_uri: String,
    tcpros_port: u16,
    epoch: StdInstant,
    subs: Mutex<Vec<Arc<Sub>>>,
    pubs: Mutex<Vec<Arc<Pub>>>,
    stop: AtomicBool,
    /// Microseconds after `epoch` of the last answered master ping.
    master_seen_us: AtomicU64,
    threads: Mutex<Vec<JoinHandle<()>>>,
}

/// A ROS 1 node. Dropping it unregisters its topics and stops its threads.
pub struct Node {
    inner: Arc<Inner>,
}

impl core::fmt::Debug for Node {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Node")
            .field("name", &self.inner.cfg.name)
            .field("slave_uri", &self.inner.slave_uri)
            .finish_non_exhaustive()
    }
}

impl Inner {
    /// A master call about one of this node's topics: `(caller_id, topic, [type,] caller_api)`.
    fn master(
        &self,
        method: &str,
        topic: &str,
        kind: Option<&str>,
        timeout: Duration,
    ) -> Result<Value, RpcError> {
        let c = &self.cfg;
        let mut params: Vec<Value> = vec![c.name.as_str().into(), topic.into()];
        params.extend(kind.map(Value::from));
        params.push(self.slave_uri.as_str().into());
        xmlrpc::call_ros(&c.master_uri, method, &params, timeout)
    }
}

/// Polls a non-blocking listener until the node stops.
fn accept_loop(inner: &Arc<Inner>, l: &TcpListener, mut on: impl FnMut(TcpStream)) {
    while !inner.stop.load(Ordering::Relaxed) {
        match l.accept() {
            Ok((s, _)) => {
                if s.set_nonblocking(false).is_ok() {
                    on(s);
                }
            }
            Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => {
                thread::sleep(Duration::from_millis(5));
            }
            Err(_) => thread::sleep(Duration::from_millis(5)),
        }
    }
}

impl Node {
    /// Opens the node's sockets and starts its threads; checks that the master answers.
    ///
    /// # Errors
    /// [`NodeError`] when a socket cannot be bound or the master does not answer.
    pub fn start(cfg: NodeConfig) -> Result<Node, NodeError> {
        let io = |e: std::io::Error| NodeError::Io(e.to_string());
        let rpc = TcpListener::bind(("0.0.0.0", 0)).map_err(io)?;
        let tcpros = TcpListener::bind(("0.0.0.0", 0)).map_err(io)?;
        rpc.set_nonblocking(true).map_err(io)?;
        tcpros.set_nonblocking(true).map_err(io)?;
        let slave_uri = format!("http://{}:{}/", cfg.host, rpc.local_addr().map_err(io)?.port());
        let tcpros_port = tcpros.local_addr().map_err(io)?.port();
        xmlrpc::call_ros(&cfg.master_uri, "getPid", &[cfg.name.as_str().into()], cfg.rpc_timeout)?;
        let inner = Arc::new(Inner {
            cfg,
            slave_uri,
            tcpros_port,
            epoch: StdInstant::now(),
            subs: Mutex::new(Vec::new()),
            pubs: Mutex::new(Vec::new()),
            stop: AtomicBool::new(false),
            master_seen_us: AtomicU64::new(0),
            threads: Mutex::new(Vec::new()),
        });
        let mut threads = Vec::new();
        let i = Arc::clone(&inner);
        threads.push(thread::spawn(move || {
            accept_loop(&i, &rpc, |mut s| {
                let _ = s.set_read_timeout(Some(i.cfg.rpc_timeout));
                let _ = s.set_write_timeout(Some(i.cfg.rpc_timeout));
                let _ = xmlrpc::serve_one(&mut s, &mut |m, p| slave_api(&i, m, p));
            });
        }));
        let i = Arc::clone(&inner);
        threads.push(thread::spawn(move || {
            let i2 = Arc::clone(&i);
            accept_loop(&i, &tcpros, move |s| accept_subscriber(&i2, s));
        }));
        let i = Arc::clone(&inner);
        threads.push(thread::spawn(move || watch_master(&i)));
        *lock(&inner.threads) = threads;
        Ok(Node { inner })
    }

    /// This node's slave API URI.
    pub fn uri(&self) -> &str {
        &self.inner.slave_uri
    }

    /// The configuration.
    pub fn config(&self) -> &NodeConfig {
        &self.inner.cfg
    }

    /// How long the master has not answered a ping (zero while it answers).
    pub fn master_silence(&self) -> Duration {
        let seen = Duration::from_micros(self.inner.master_seen_us.load(Ordering::Relaxed));
        self.inner.epoch.elapsed().saturating_sub(seen + self.inner.cfg.master_ping)
    }

    /// Subscribes to `topic`; `sink` gets every message that decodes as `M` (on a reader
    /// thread, under the subscription's lock), and counts the ones that do not.
    ///
    /// # Errors
    /// [`NodeError::Rpc`] when the master refuses the registration.
    pub fn subscribe<M: Message>(
        &self,
        topic: &str,
        mut sink: impl FnMut(M) + Send + 'static,
    ) -> Result<Subscription, NodeError> {
        let sub = Arc::new(Sub {
            topic: topic.into(),
            kind: M::TYPE,
            md5: M::MD5,
            sink: Mutex::new(Box::new(move |b: &[u8]| match M::from_bytes(b) {
                Ok(m) => {
                    sink(m);
                    true
                }
                Err(_) => false,
            })),
            publishers: Mutex::new(BTreeMap::new()),
            stats: Mutex::new(SubStats::default()),
        });
        lock(&self.inner.subs).push(Arc::clone(&sub));
        let t = self.inner.cfg.rpc_timeout;
        let pubs = self.inner.master("registerSubscriber", topic, Some(M::TYPE), t)?;
        update_publishers(&self.inner, &sub, &pubs);
        Ok(Subscription { sub })
    }

    /// Advertises `topic` of type `M`; with `latch`, each new subscriber first gets the last
    /// message published.
    ///
    /// # Errors
    /// [`NodeError::Rpc`] when the master refuses the registration.
    pub fn advertise<M: Message>(
        &self,
        topic: &str,
        latch: bool,
    ) -> Result<Publisher<M>, NodeError> {
        let p = Arc::new(Pub {
            topic: topic.into(),
            kind: M::TYPE,
            md5: M::MD5,
            definition: M::DEFINITION,
            latch,
            conns: Mutex::new(Vec::new()),
            last: Mutex::new(None),
            dropped: AtomicU64::new(0),
            registered: AtomicU64::new(0),
        });
        lock(&self.inner.pubs).push(Arc::clone(&p));
        let t = self.inner.cfg.rpc_timeout;
        let subs = self.inner.master("registerPublisher", topic, Some(M::TYPE), t)?;
        let n = subs.as_array().map_or(0, <[Value]>::len);
        p.registered.store(n as u64, Ordering::Relaxed);
        Ok(Publisher { p, _m: core::marker::PhantomData })
    }
}

impl Drop for Node {
    fn drop(&mut self) {
        let i = &self.inner;
        let t = Duration::from_millis(200);
        for s in lock(&i.subs).iter() {
            let _ = i.master("unregisterSubscriber", &s.topic, None, t);
        }
        for p in lock(&i.pubs).iter() {
            let _ = i.master("unregisterPublisher", &p.topic, None, t);
            for s in lock(&p.conns).drain(..) {
                let _ = s.shutdown(Shutdown::Both);
            }
        }
        i.stop.store(true, Ordering::Relaxed);
        // Taken out of the lock first: a thread that is ending may still push a handle.
        loop {
            let hs: Vec<_> = lock(&i.threads).drain(..).collect();
            if hs.is_empty() {
                break;
            }
            for h in hs {
                let _ = h.join();
            }
        }
    }
}

/// A subscription's handle: its counters.
#[derive(Clone)]
pub struct Subscription {
    sub: Arc<Sub>,
}

impl core::fmt::Debug for Subscription {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Subscription").field("topic", &self.sub.topic).finish_non_exhaustive()
    }
}

impl Subscription {
    /// Counters.
    pub fn stats(&self) -> SubStats {
        *lock(&self.sub.stats)
    }
    /// Publishers currently connected.
    pub fn connected(&self) -> usize {
        lock(&self.sub.publishers).values().filter(|&&c| c).count()
    }
}

/// A publisher of `M` on one topic.
pub struct Publisher<M> {
    p: Arc<Pub>,
    _m: core::marker::PhantomData<fn(M)>,
}

impl<M> core::fmt::Debug for Publisher<M> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Publisher").field("topic", &self.p.topic).finish_non_exhaustive()
    }
}

impl<M: Message> Publisher<M> {
    /// Sends `msg` to every connected subscriber; returns how many got it. A subscriber whose
    /// socket does not take it within the write timeout is dropped and counted.
    pub fn publish(&self, msg: &M) -> usize {
        let body = msg.to_bytes();
        let mut framed = (body.len() as u32).to_le_bytes().to_vec();
        framed.extend_from_slice(&body);
        let mut conns = lock(&self.p.conns);
        let before = conns.len();
        conns.retain_mut(|s| s.write_all(&framed).is_ok());
        let dropped = before - conns.len();
        self.p.dropped.fetch_add(dropped as u64, Ordering::Relaxed);
        if self.p.latch {
            *lock(&self.p.last) = Some(framed);
        }
        conns.len()
    }
    /// Waits up to `timeout` until the subscribers the master named when the topic was
    /// advertised have connected (a recorder started before this node gets the first message);
    /// returns whether they did.
    pub fn wait_for_registered(&self, timeout: Duration) -> bool {
        let want = self.p.registered.load(Ordering::Relaxed) as usize;
        let t0 = StdInstant::now();
        while self.subscribers() < want {
            if t0.elapsed() >= timeout {
                return false;
            }
            thread::sleep(Duration::from_millis(5));
        }
        true
    }
    /// Subscribers connected now.
    pub fn subscribers(&self) -> usize {
        lock(&self.p.conns).len()
    }
    /// Subscribers dropped for a failed or slow write.
    pub fn dropped(&self) -> u64 {
        self.p.dropped.load(Ordering::Relaxed)
    }
}

fn slave_api(inner: &Arc<Inner>, method: &str, params: &[Value]) -> Value {
    let topic = params.get(1).and_then(Value::as_str).unwrap_or_default();
    match method {
        "getPid" => xmlrpc::ok("", Value::Int(std::process::id() as i32)),
        "getMasterUri" => xmlrpc::ok("", inner.cfg.master_uri.as_str().into()),
        "getBusStats" => xmlrpc::ok("", Value::Array(vec![Value::Array(vec![]); 3])),
        "getBusInfo" => xmlrpc::ok("", Value::Array(vec![])),
        "paramUpdate" | "shutdown" => xmlrpc::ok("", Value::Int(0)),
        "getSubscriptions" => {
            let v = lock(&inner.subs)
                .iter()
                .map(|s| Value::Array(vec![s.topic.as_str().into(), s.kind.into()]))
                .collect();
            xmlrpc::ok("", Value::Array(v))
        }
        "getPublications" => {
            let v = lock(&inner.pubs)
                .iter()
                .map(|p| Value::Array(vec![p.topic.as_str().into(), p.kind.into()]))
                .collect();
            xmlrpc::ok("", Value::Array(v))
        }
        "requestTopic" => {
            let known = lock(&inner.pubs).iter().any(|p| p.topic == topic);
            let tcpros =
                params.get(2).and_then(Value::as_array).unwrap_or_default().iter().any(|p| {
                    p.as_array().and_then(|a| a.first()).and_then(Value::as_str) == Some("TCPROS")
                });
            if !known {
                xmlrpc::err(&format!("{} does not publish {topic}", inner.cfg.name))
            } else if !tcpros {
                xmlrpc::err("only TCPROS is supported")
            } else {
                xmlrpc::ok(
                    "",
                    Value::Array(vec![
                        "TCPROS".into(),
                        inner.cfg.host.as_str().into(),
                        Value::Int(i32::from(inner.tcpros_port)),
                    ]),
                )
            }
        }
        "publisherUpdate" => {
            let sub = lock(&inner.subs).iter().find(|s| s.topic == topic).cloned();
            if let (Some(sub), Some(pubs)) = (sub, params.get(2)) {
                update_publishers(inner, &sub, pubs);
            }
            xmlrpc::ok("", Value::Int(0))
        }
        m => xmlrpc::err(&format!("unknown method {m}")),
    }
}

/// Records the master's list of publishers of `sub`'s topic and connects to the new ones.
fn update_publishers(inner: &Arc<Inner>, sub: &Arc<Sub>, pubs: &Value) {
    let uris: Vec<String> = pubs
        .as_array()
        .unwrap_or_default()
        .iter()
        .filter_map(|v| v.as_str().map(Into::into))
        .collect();
    let mut known = lock(&sub.publishers);
    known.retain(|u, _| uris.contains(u));
    for u in uris {
        known.entry(u).or_insert(false);
    }
    drop(known);
    connect_missing(inner, sub);
}

fn connect_missing(inner: &Arc<Inner>, sub: &Arc<Sub>) {
    let mut known = lock(&sub.publishers);
    for (uri, connected) in known.iter_mut().filter(|(_, c)| !**c) {
        *connected = true;
        let (i, s, uri) = (Arc::clone(inner), Arc::clone(sub), uri.clone());
        let h = thread::spawn(move || {
            if read_publisher(&i, &s, &uri).is_err() {
                lock(&s.stats).disconnects += 1;
            }
            if let Some(c) = lock(&s.publishers).get_mut(&uri) {
                *c = false;
            }
        });
        let mut threads = lock(&inner.threads);
        threads.retain(|t| !t.is_finished());
        threads.push(h);
    }
}

/// Connects to the publisher at `uri` and feeds its messages to `sub` until either side stops.
fn read_publisher(inner: &Inner, sub: &Sub, uri: &str) -> Result<(), NodeError> {
    let c = &inner.cfg;
    let protocols = Value::Array(vec![Value::Array(vec!["TCPROS".into()])]);
    let reply = xmlrpc::call_ros(
        uri,
        "requestTopic",
        &[c.name.as_str().into(), sub.topic.as_str().into(), protocols],
        c.rpc_timeout,
    )?;
    let (host, port) = match reply.as_array().unwrap_or_default() {
        [proto, host, port] if proto.as_str() == Some("TCPROS") => {
            (host.as_str().unwrap_or_default().to_string(), port.as_int().unwrap_or(0))
        }
        _ => return Err(NodeError::Handshake(format!("{uri} offers no TCPROS for {}", sub.topic))),
    };
    let io = |e: std::io::Error| NodeError::Io(e.to_string());
    let addr = xmlrpc::resolve(&format!("http://{host}:{port}/"))?;
    let mut s = TcpStream::connect_timeout(&addr, c.rpc_timeout).map_err(io)?;
    s.set_read_timeout(Some(c.rpc_timeout)).map_err(io)?;
    s.set_nodelay(true).map_err(io)?;
    s.write_all(&encode_header(&[
        ("callerid", &c.name),
        ("topic", &sub.topic),
        ("md5sum", sub.md5),
        ("type", sub.kind),
        ("tcp_nodelay", "1"),
    ]))
    .map_err(io)?;
    let h = read_header(&mut s)?;
    if let Some(e) = h.get("error") {
        return Err(NodeError::Handshake(e.clone()));
    }
    if h.get("md5sum").is_some_and(|m| m != sub.md5 && m != "*") {
        return Err(NodeError::Handshake(format!(
            "{}: MD5 {:?} is not {}",
            sub.topic,
            h.get("md5sum"),
            sub.md5
        )));
    }
    lock(&sub.stats).connections += 1;
    // A short read timeout so that the thread notices the node stopping.
    s.set_read_timeout(Some(Duration::from_millis(100))).map_err(io)?;
    let mut len = [0u8; 4];
    while !inner.stop.load(Ordering::Relaxed) {
        match s.read_exact(&mut len) {
            Ok(()) => {}
            Err(e)
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                ) =>
            {
                continue;
            }
            Err(e) => return Err(io(e)),
        }
        let n = u32::from_le_bytes(len) as usize;
        if n > 64 << 20 {
            return Err(NodeError::Handshake(format!("a message of {n} bytes on {}", sub.topic)));
        }
        s.set_read_timeout(Some(c.rpc_timeout)).map_err(io)?;
        let body = read_exact_n(&mut s, n).map_err(io)?;
        s.set_read_timeout(Some(Duration::from_millis(100))).map_err(io)?;
        let ok = (lock(&sub.sink))(&body);
        let mut st = lock(&sub.stats);
        st.received += 1;
        st.malformed += u64::from(!ok);
    }
    Ok(())
}

/// The publisher side of a TCPROS handshake.
fn accept_subscriber(inner: &Arc<Inner>, mut s: TcpStream) {
    let c = &inner.cfg;
    let _ = s.set_read_timeout(Some(c.rpc_timeout));
    let _ = s.set_write_timeout(Some(c.rpc_timeout));
    let Ok(h) = read_header(&mut s) else { return };
    let topic = h.get("topic").cloned().unwrap_or_default();
    let Some(p) = lock(&inner.pubs).iter().find(|p| p.topic == topic).cloned() else {
        let _ = s.write_all(&encode_header(&[("error", &format!("no publisher of {topic:?}"))]));
        return;
    };
    let md5 = h.get("md5sum").map(String::as_str).unwrap_or_default();
    if md5 != p.md5 && md5 != "*" {
        let e = format!("{topic}: subscriber MD5 {md5} is not {} ({})", p.md5, p.kind);
        let _ = s.write_all(&encode_header(&[("error", &e)]));
        return;
    }
    let reply = encode_header(&[
        ("callerid", &c.name),
        ("topic", &topic),
        ("md5sum", p.md5),
        ("type", p.kind),
        ("latching", if p.latch { "1" } else { "0" }),
        ("message_definition", p.definition),
    ]);
    if s.write_all(&reply).is_err() {
        return;
    }
    let _ = s.set_nodelay(true);
    let _ = s.set_write_timeout(Some(c.write_timeout));
    if let Some(last) = lock(&p.last).as_ref()
        && s.write_all(last).is_err()
    {
        return;
    }
    lock(&p.conns).push(s);
}

fn watch_master(inner: &Arc<Inner>) {
    let c = &inner.cfg;
    let mut last_retry = StdInstant::now();
    while !inner.stop.load(Ordering::Relaxed) {
        let t0 = StdInstant::now();
        if xmlrpc::call_ros(&c.master_uri, "getPid", &[c.name.as_str().into()], c.master_ping)
            .is_ok()
        {
            let us = inner.epoch.elapsed().as_micros() as u64;
            inner.master_seen_us.store(us, Ordering::Relaxed);
        }
        // Publishers whose connection ended are tried again once a second.
        if last_retry.elapsed() >= Duration::from_secs(1) {
            last_retry = StdInstant::now();
            let subs: Vec<_> = lock(&inner.subs).clone();
            for s in &subs {
                connect_missing(inner, s);
            }
        }
        thread::sleep(c.master_ping.saturating_sub(t0.elapsed()));
    }
}
