//! Zenoh → iceoryx2: the copies the other side exports, published here as they arrive.
//!
//! Zenoh's callbacks run on its own threads and iceoryx2's ports are not `Send`, so each
//! callback hands the sample to one import thread over a bounded channel (the only hop), and
//! that thread owns the publishers. A copy's publisher is opened with the first sample of its
//! arm; a full channel (the thread stalled for [`DEPTH`] samples) drops the sample and counts it.

use std::collections::BTreeMap;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{self, TrySendError};
use std::sync::Arc;

use anyhow::Context;
use messages::ports::{BridgeNode, PortConfig};
use zenoh::bytes::Encoding;
use zenoh::sample::Sample;
use zenoh::Wait;

use crate::topics::{self, Refused, Scope, Sink};
use crate::Side;

/// Samples in flight between Zenoh's callbacks and the import thread (256 ms at 1 kHz).
const DEPTH: usize = 256;

/// What the import did so far.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct Counters {
    /// Samples published into this domain.
    pub moved: u64,
    /// Samples refused: wrong size or type name, a key of no admitted arm, or the channel full.
    pub refused: u64,
    /// iceoryx2 publishes that failed (or copies that could not be opened).
    pub failed: u64,
}

#[derive(Debug, Default)]
struct Shared {
    moved: AtomicU64,
    refused: AtomicU64,
    failed: AtomicU64,
}

/// The running import: its Zenoh subscribers (declared while this lives) and counters.
#[derive(Debug)]
pub(crate) struct Importer {
    _subscribers: Vec<zenoh::pubsub::Subscriber<()>>,
    shared: Arc<Shared>,
}

impl Importer {
    /// The counters now.
    pub fn counters(&self) -> Counters {
        let s = &self.shared;
        Counters {
            moved: s.moved.load(Ordering::Relaxed),
            refused: s.refused.load(Ordering::Relaxed),
            failed: s.failed.load(Ordering::Relaxed),
        }
    }
}

/// One imported copy of one arm.
struct Lane {
    sink: Box<dyn Sink>,
    encoding: Encoding,
    /// A refusal was logged (once per copy).
    warned: bool,
}

/// Subscribes to the copies `side` imports (of every arm under the prefix) and starts the
/// thread that publishes them.
pub(crate) fn start(
    session: zenoh::Session,
    side: Side,
    scope: Scope,
    iceoryx_prefix: Option<String>,
) -> anyhow::Result<Importer> {
    let shared = Arc::new(Shared::default());
    let (tx, rx) = mpsc::sync_channel::<Sample>(DEPTH);
    let mut subscribers = Vec::new();
    for service in topics::imported(side) {
        let key = format!("{}/*/{}", scope.service_prefix, service.topic);
        let (tx, shared) = (tx.clone(), Arc::clone(&shared));
        let subscriber = session
            .declare_subscriber(key.clone())
            .callback(move |sample| match tx.try_send(sample) {
                Ok(()) => {}
                Err(TrySendError::Full(_) | TrySendError::Disconnected(_)) => {
                    shared.refused.fetch_add(1, Ordering::Relaxed);
                }
            })
            .wait()
            .map_err(|e| anyhow::anyhow!("declaring the Zenoh subscriber {key}: {e}"))?;
        subscribers.push(subscriber);
    }
    let names = scope.names("bridge").context("service names")?;
    let mut cfg = PortConfig::new(names, "dujd_bridge_import");
    cfg.iceoryx_prefix = iceoryx_prefix;
    let thread_shared = Arc::clone(&shared);
    let (ready_tx, ready_rx) = mpsc::channel();
    std::thread::Builder::new()
        .name("import".into())
        .spawn(move || {
            let node = match BridgeNode::open(&cfg) {
                Ok(node) => {
                    let _ = ready_tx.send(Ok(()));
                    node
                }
                Err(e) => {
                    let _ = ready_tx.send(Err(e));
                    return;
                }
            };
            run(&node, &scope, &rx, &thread_shared);
        })
        .context("starting the import thread")?;
    ready_rx
        .recv()
        .context("the import thread ended at start-up")?
        .context("opening the import's iceoryx2 node")?;
    Ok(Importer { _subscribers: subscribers, shared })
}

/// Publishes every sample that arrives, until the channel closes.
fn run(node: &BridgeNode, scope: &Scope, rx: &mpsc::Receiver<Sample>, shared: &Shared) {
    let mut lanes: BTreeMap<String, Lane> = BTreeMap::new();
    while let Ok(sample) = rx.recv() {
        let key = sample.key_expr().as_str();
        let Some((arm, service)) = scope.parse(key) else {
            shared.refused.fetch_add(1, Ordering::Relaxed);
            continue;
        };
        if !lanes.contains_key(key) {
            let opened = scope
                .names(arm)
                .map_err(anyhow::Error::from)
                .and_then(|names| Ok(topics::sink(node, service, topics::service_name(&names, service))?));
            match opened {
                Ok(sink) => {
                    tracing::info!("importing {key}");
                    let encoding = Encoding::APPLICATION_OCTET_STREAM.with_schema(service.type_name);
                    lanes.insert(key.to_owned(), Lane { sink, encoding, warned: false });
                }
                Err(e) => {
                    // Counted, and tried again with the next sample.
                    shared.failed.fetch_add(1, Ordering::Relaxed);
                    tracing::warn!("{key}: cannot open the copy: {e:#}");
                    continue;
                }
            }
        }
        let Some(lane) = lanes.get_mut(key) else { continue };
        let result = if *sample.encoding() == lane.encoding {
            lane.sink.publish_bytes(&sample.payload().to_bytes())
        } else {
            Err(Refused::TypeName)
        };
        match result {
            Ok(()) => {
                shared.moved.fetch_add(1, Ordering::Relaxed);
            }
            Err(Refused::Publish(_)) => {
                shared.failed.fetch_add(1, Ordering::Relaxed);
            }
            Err(why) => {
                shared.refused.fetch_add(1, Ordering::Relaxed);
                if !std::mem::replace(&mut lane.warned, true) {
                    tracing::warn!(
                        "{key}: refused a sample ({why:?}: {} bytes, encoding {}; expected {} bytes of {}); a peer of another protocol version? (logged once per copy, all counted)",
                        sample.payload().len(),
                        sample.encoding(),
                        lane.sink.size(),
                        lane.encoding
                    );
                }
            }
        }
    }
}
