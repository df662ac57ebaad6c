//! The typed Zenoh layer (feature `zenoh`) that every binary uses, so none hand-rolls its own.
//!
//! One set of flags ([`ZenohArgs`]: `--connect`, `--listen`, `--mode`, `--config FILE`,
//! multicast scouting off unless `--scouting`) opens a [`Node`]; the node publishes, subscribes
//! and queries protocol [`Message`]s through the envelope, and declares liveliness tokens.
//! Malformed payloads reach the caller as [`DecodeError`]s to be logged and counted, never
//! as panics.

use crate::envelope::{DecodeError, EncodeError, Message, decode, encode};
use serde::de::DeserializeOwned;
use std::marker::PhantomData;
use std::path::PathBuf;
use std::time::Duration;
use zenoh::Session;
use zenoh::handlers::{FifoChannelHandler, RingChannel, RingChannelHandler};
use zenoh::liveliness::LivelinessToken;
use zenoh::pubsub::{Publisher, Subscriber};
use zenoh::qos::CongestionControl;
use zenoh::query::{Query, Queryable};
use zenoh::sample::{Sample, SampleKind};

/// How this process joins the Zenoh network.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum Mode {
    /// Talk to other peers directly (one machine, or a LAN without a router).
    #[default]
    Peer,
    /// Go through a router given with --connect (a fleet site).
    Client,
    /// Be a router.
    Router,
}

impl Mode {
    fn as_json(&self) -> &'static str {
        match self {
            Mode::Peer => r#""peer""#,
            Mode::Client => r#""client""#,
            Mode::Router => r#""router""#,
        }
    }
}

/// The Zenoh flags shared by every binary.
#[derive(Debug, Clone, Default, clap::Args)]
pub struct ZenohArgs {
    /// Endpoint to connect to, e.g. tcp/192.168.1.10:7447 (repeatable).
    #[arg(long = "connect", value_name = "ENDPOINT")]
    pub connect: Vec<String>,
    /// Endpoint to listen on, e.g. tcp/0.0.0.0:7447 (repeatable).
    #[arg(long = "listen", value_name = "ENDPOINT")]
    pub listen: Vec<String>,
    /// peer, client (through a router) or router.
    #[arg(long, value_enum, default_value_t = Mode::Peer)]
    pub mode: Mode,
    /// A Zenoh JSON5 configuration file; the flags above override it.
    #[arg(long = "config", value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Enable multicast scouting (off by default: endpoints are explicit).
    #[arg(long)]
    pub scouting: bool,
}

#[derive(Debug, thiserror::Error)]
pub enum NodeError {
    #[error("zenoh configuration: {0}")]
    Config(String),
    #[error(
        "cannot open the zenoh session: {0}; check --connect/--listen endpoints (a client needs a reachable router)"
    )]
    Open(String),
    #[error("cannot declare {what} on `{key}`: {reason}")]
    Declare {
        what: &'static str,
        key: String,
        reason: String,
    },
    #[error(transparent)]
    Encode(#[from] EncodeError),
    #[error("cannot send on `{key}`: {reason}")]
    Send { key: String, reason: String },
    #[error("no valid reply on `{key}` within {timeout_ms} ms")]
    NoReply { key: String, timeout_ms: u64 },
    #[error("the subscription on `{key}` is closed")]
    Closed { key: String },
}

impl ZenohArgs {
    /// Loopback peer settings for tests and the local demo.
    pub fn loopback_peer(listen: Vec<String>, connect: Vec<String>) -> Self {
        ZenohArgs {
            connect,
            listen,
            mode: Mode::Peer,
            config: None,
            scouting: false,
        }
    }

    /// The Zenoh configuration these flags describe.
    pub fn to_config(&self) -> Result<zenoh::Config, NodeError> {
        let mut config = match &self.config {
            Some(path) => zenoh::Config::from_file(path)
                .map_err(|e| NodeError::Config(format!("{}: {e}", path.display())))?,
            None => zenoh::Config::default(),
        };
        let set = |config: &mut zenoh::Config, key: &str, value: String| {
            config
                .insert_json5(key, &value)
                .map_err(|e| NodeError::Config(format!("{key} = {value}: {e}")))
        };
        set(&mut config, "mode", self.mode.as_json().to_owned())?;
        if !self.connect.is_empty() {
            set(&mut config, "connect/endpoints", json_list(&self.connect))?;
        }
        if !self.listen.is_empty() {
            set(&mut config, "listen/endpoints", json_list(&self.listen))?;
        }
        if self.config.is_none() || self.scouting {
            let on = if self.scouting { "true" } else { "false" };
            set(&mut config, "scouting/multicast/enabled", on.to_owned())?;
        }
        Ok(config)
    }
}

fn json_list(items: &[String]) -> String {
    let quoted: Vec<String> = items.iter().map(|s| format!("{s:?}")).collect();
    format!("[{}]", quoted.join(","))
}

/// An open Zenoh session with typed helpers.
#[derive(Clone)]
pub struct Node {
    session: Session,
}

/// A TCP port on 127.0.0.1 that is free now, for a process started next to listen on (a local
/// stack, a test). Drawn from 20000-32767, below Linux's ephemeral range (32768-60999): the
/// kernel hands out ports for port 0 from the range it gives outgoing connections, so such a
/// port could be taken between being found and being listened on (seen once: a bench's
/// edge-controller could not listen, "Address already in use"). Spread by process id and a
/// per-process counter, so parallel tests and processes rarely try the same one.
pub fn free_loopback_port() -> std::io::Result<u16> {
    use std::sync::atomic::{AtomicU32, Ordering};
    static NEXT: AtomicU32 = AtomicU32::new(0);
    const LOW: u32 = 20_000;
    const SPAN: u32 = 12_768;
    let start = std::process::id().wrapping_mul(2_654_435_761) % SPAN;
    for _ in 0..256 {
        let port = (LOW + (start + NEXT.fetch_add(97, Ordering::Relaxed)) % SPAN) as u16;
        if std::net::TcpListener::bind(("127.0.0.1", port)).is_ok() {
            return Ok(port);
        }
    }
    Ok(std::net::TcpListener::bind("127.0.0.1:0")?.local_addr()?.port())
}

/// Opens a session from the shared flags.
pub async fn open(args: &ZenohArgs) -> Result<Node, NodeError> {
    let config = args.to_config()?;
    let session = zenoh::open(config)
        .await
        .map_err(|e| NodeError::Open(e.to_string()))?;
    Ok(Node { session })
}

impl Node {
    pub fn session(&self) -> &Session {
        &self.session
    }

    /// A publisher for one message type. `drop_when_congested` suits latest-only streams
    /// (frames, joints); control messages block instead of being dropped.
    pub async fn publisher<M: Message>(
        &self,
        key: &str,
        drop_when_congested: bool,
    ) -> Result<TypedPublisher<M>, NodeError> {
        let cc = if drop_when_congested {
            CongestionControl::Drop
        } else {
            CongestionControl::Block
        };
        let publisher = self
            .session
            .declare_publisher(key.to_owned())
            .congestion_control(cc)
            .await
            .map_err(|e| declare_error("a publisher", key, e))?;
        Ok(TypedPublisher {
            key: key.to_owned(),
            publisher,
            _message: PhantomData,
        })
    }

    /// Encodes and puts one message without declaring a publisher.
    pub async fn put<M: Message>(&self, key: &str, message: &M) -> Result<(), NodeError> {
        let bytes = encode(message)?;
        self.session.put(key, bytes).await.map_err(|e| NodeError::Send {
            key: key.to_owned(),
            reason: e.to_string(),
        })
    }

    /// Every sample, in order.
    pub async fn subscribe<M: Message + DeserializeOwned>(
        &self,
        key: &str,
    ) -> Result<TypedSubscriber<M, FifoChannelHandler<Sample>>, NodeError> {
        let subscriber = self
            .session
            .declare_subscriber(key.to_owned())
            .await
            .map_err(|e| declare_error("a subscriber", key, e))?;
        Ok(TypedSubscriber {
            key: key.to_owned(),
            subscriber,
            _message: PhantomData,
        })
    }

    /// Only the newest sample is kept (frames, joint state).
    pub async fn subscribe_latest<M: Message + DeserializeOwned>(
        &self,
        key: &str,
    ) -> Result<TypedSubscriber<M, RingChannelHandler<Sample>>, NodeError> {
        let subscriber = self
            .session
            .declare_subscriber(key.to_owned())
            .with(RingChannel::new(1))
            .await
            .map_err(|e| declare_error("a subscriber", key, e))?;
        Ok(TypedSubscriber {
            key: key.to_owned(),
            subscriber,
            _message: PhantomData,
        })
    }

    /// Sends a query and returns every reply's payload bytes (undecoded, for borrowed
    /// decoding of large replies) that arrived within `timeout`.
    pub async fn query_bytes<Q: Message>(
        &self,
        key: &str,
        request: &Q,
        timeout: Duration,
    ) -> Result<Vec<Vec<u8>>, NodeError> {
        let bytes = encode(request)?;
        let replies = self
            .session
            .get(key)
            .payload(bytes)
            .timeout(timeout)
            .await
            .map_err(|e| NodeError::Send {
                key: key.to_owned(),
                reason: e.to_string(),
            })?;
        let mut out = Vec::new();
        while let Ok(reply) = replies.recv_async().await {
            if let Ok(sample) = reply.result() {
                out.push(sample.payload().to_bytes().into_owned());
            }
        }
        Ok(out)
    }

    /// Sends a query and returns the first reply that decodes as `R`.
    pub async fn query<Q: Message, R: Message + DeserializeOwned>(
        &self,
        key: &str,
        request: &Q,
        timeout: Duration,
    ) -> Result<R, NodeError> {
        let bytes = encode(request)?;
        let replies = self
            .session
            .get(key)
            .payload(bytes)
            .timeout(timeout)
            .await
            .map_err(|e| NodeError::Send {
                key: key.to_owned(),
                reason: e.to_string(),
            })?;
        while let Ok(reply) = replies.recv_async().await {
            if let Ok(sample) = reply.result()
                && let Ok(r) = decode::<R>(&sample.payload().to_bytes())
            {
                return Ok(r);
            }
        }
        Err(NodeError::NoReply {
            key: key.to_owned(),
            timeout_ms: timeout.as_millis() as u64,
        })
    }

    /// Serves queries whose payload is a `Q`.
    pub async fn queryable<Q: Message + DeserializeOwned>(
        &self,
        key: &str,
    ) -> Result<TypedQueryable<Q>, NodeError> {
        let queryable = self
            .session
            .declare_queryable(key.to_owned())
            .await
            .map_err(|e| declare_error("a queryable", key, e))?;
        Ok(TypedQueryable {
            key: key.to_owned(),
            queryable,
            _message: PhantomData,
        })
    }

    /// A liveliness token: alive while this session is (or until dropped).
    pub async fn liveliness_token(&self, key: &str) -> Result<LivelinessToken, NodeError> {
        self.session
            .liveliness()
            .declare_token(key.to_owned())
            .await
            .map_err(|e| declare_error("a liveliness token", key, e))
    }

    /// Watches tokens matching `pattern`, starting with those already alive.
    pub async fn watch_liveliness(&self, pattern: &str) -> Result<LivelinessWatcher, NodeError> {
        let subscriber = self
            .session
            .liveliness()
            .declare_subscriber(pattern.to_owned())
            .history(true)
            .await
            .map_err(|e| declare_error("a liveliness subscriber", pattern, e))?;
        Ok(LivelinessWatcher {
            key: pattern.to_owned(),
            subscriber,
        })
    }

    /// The keys of the tokens matching `pattern` alive now.
    pub async fn alive_now(&self, pattern: &str, timeout: Duration) -> Result<Vec<String>, NodeError> {
        let replies = self
            .session
            .liveliness()
            .get(pattern)
            .timeout(timeout)
            .await
            .map_err(|e| NodeError::Send {
                key: pattern.to_owned(),
                reason: e.to_string(),
            })?;
        let mut keys = Vec::new();
        while let Ok(reply) = replies.recv_async().await {
            if let Ok(sample) = reply.result() {
                keys.push(sample.key_expr().as_str().to_owned());
            }
        }
        Ok(keys)
    }

    pub async fn close(self) {
        // Closing only fails when already closed; nothing to do then.
        let _ = self.session.close().await;
    }
}

fn declare_error(what: &'static str, key: &str, e: zenoh::Error) -> NodeError {
    NodeError::Declare {
        what,
        key: key.to_owned(),
        reason: e.to_string(),
    }
}

pub struct TypedPublisher<M> {
    key: String,
    publisher: Publisher<'static>,
    _message: PhantomData<fn(M)>,
}

impl<M: Message> TypedPublisher<M> {
    pub async fn put(&self, message: &M) -> Result<(), NodeError> {
        let bytes = encode(message)?;
        self.put_encoded(bytes).await
    }

    /// Puts bytes that are already an encoded `M` (e.g. a frame encoded once, sent twice).
    pub async fn put_encoded(&self, bytes: Vec<u8>) -> Result<(), NodeError> {
        self.publisher.put(bytes).await.map_err(|e| NodeError::Send {
            key: self.key.clone(),
            reason: e.to_string(),
        })
    }

    pub fn key(&self) -> &str {
        &self.key
    }
}

pub struct TypedSubscriber<M, H> {
    key: String,
    subscriber: Subscriber<H>,
    _message: PhantomData<fn() -> M>,
}

/// What a subscriber yields: a decoded message, or why the payload was refused.
pub type Received<M> = Result<M, DecodeError>;

impl<M: Message + DeserializeOwned> TypedSubscriber<M, FifoChannelHandler<Sample>> {
    /// The next sample, decoded. `Err(NodeError::Closed)` when the session is gone.
    pub async fn recv(&self) -> Result<Received<M>, NodeError> {
        let sample = self
            .subscriber
            .recv_async()
            .await
            .map_err(|_| NodeError::Closed {
                key: self.key.clone(),
            })?;
        Ok(decode::<M>(&sample.payload().to_bytes()))
    }

    /// A sample that is already waiting, if any.
    pub fn try_recv(&self) -> Option<Received<M>> {
        match self.subscriber.try_recv() {
            Ok(Some(sample)) => Some(decode::<M>(&sample.payload().to_bytes())),
            _ => None,
        }
    }
}

impl<M: Message + DeserializeOwned> TypedSubscriber<M, RingChannelHandler<Sample>> {
    pub async fn recv(&self) -> Result<Received<M>, NodeError> {
        let sample = self
            .subscriber
            .recv_async()
            .await
            .map_err(|_| NodeError::Closed {
                key: self.key.clone(),
            })?;
        Ok(decode::<M>(&sample.payload().to_bytes()))
    }

    /// The newest sample's raw bytes (for borrowed decoding of frames).
    pub async fn recv_bytes(&self) -> Result<Vec<u8>, NodeError> {
        let sample = self
            .subscriber
            .recv_async()
            .await
            .map_err(|_| NodeError::Closed {
                key: self.key.clone(),
            })?;
        Ok(sample.payload().to_bytes().into_owned())
    }
}

pub struct TypedQueryable<Q> {
    key: String,
    queryable: Queryable<FifoChannelHandler<Query>>,
    _message: PhantomData<fn() -> Q>,
}

/// One query to answer.
pub struct IncomingQuery<Q> {
    pub request: Result<Q, DecodeError>,
    query: Query,
}

impl<Q: Message + DeserializeOwned> TypedQueryable<Q> {
    pub async fn recv(&self) -> Result<IncomingQuery<Q>, NodeError> {
        let query = self.queryable.recv_async().await.map_err(|_| NodeError::Closed {
            key: self.key.clone(),
        })?;
        let request = match query.payload() {
            Some(p) => decode::<Q>(&p.to_bytes()),
            None => Err(DecodeError::TooShort { len: 0 }),
        };
        Ok(IncomingQuery { request, query })
    }
}

impl<Q> IncomingQuery<Q> {
    pub async fn reply<R: Message>(&self, reply: &R) -> Result<(), NodeError> {
        let bytes = encode(reply)?;
        self.reply_encoded(bytes).await
    }

    pub async fn reply_encoded(&self, bytes: Vec<u8>) -> Result<(), NodeError> {
        let key = self.query.key_expr().clone();
        self.query.reply(key, bytes).await.map_err(|e| NodeError::Send {
            key: self.query.key_expr().as_str().to_owned(),
            reason: e.to_string(),
        })
    }
}

/// A liveliness change.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Liveliness {
    Alive(String),
    Gone(String),
}

pub struct LivelinessWatcher {
    key: String,
    subscriber: Subscriber<FifoChannelHandler<Sample>>,
}

impl LivelinessWatcher {
    pub async fn recv(&self) -> Result<Liveliness, NodeError> {
        let sample = self
            .subscriber
            .recv_async()
            .await
            .map_err(|_| NodeError::Closed {
                key: self.key.clone(),
            })?;
        let key = sample.key_expr().as_str().to_owned();
        Ok(match sample.kind() {
            SampleKind::Put => Liveliness::Alive(key),
            SampleKind::Delete => Liveliness::Gone(key),
        })
    }
}
