//! iceoryx2 → Zenoh: the copies this side publishes locally, put on Zenoh as soon as the local
//! publisher notifies their wake event (or at the fallback poll), on the main thread.

use std::collections::BTreeMap;
use std::time::{Duration, Instant};

use anyhow::Context;
use iceoryx2::port::listener::Listener;
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::event::PortFactory as EventService;
use iceoryx2::waitset::WaitSetRunResult;
use messages::ports::{list_arms, BridgeNode, PortConfig};
use zenoh::bytes::Encoding;
use zenoh::pubsub::Publisher;
use zenoh::Wait;

use crate::topics::{self, Scope, Source};
use crate::Side;

/// What the export moved.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct Counters {
    /// Samples put on Zenoh.
    pub moved: u64,
    /// Receives or puts that failed.
    pub failed: u64,
}

/// One exported copy of one arm.
struct Lane {
    source: Box<dyn Source>,
    publisher: Publisher<'static>,
}

/// The exported copies of one arm and the wake event its publisher notifies.
struct Arm {
    lanes: Vec<Lane>,
    wake: Listener<ipc::Service>,
    _event: EventService<ipc::Service>,
}

impl std::fmt::Debug for Arm {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Arm").field("lanes", &self.lanes.len()).finish_non_exhaustive()
    }
}

/// Runs the export until SIGINT/SIGTERM.
pub(crate) fn run(
    session: &zenoh::Session,
    side: Side,
    scope: &Scope,
    iceoryx_prefix: Option<&str>,
    poll: Duration,
    discover: Duration,
) -> anyhow::Result<Counters> {
    let names = scope.names("bridge").context("service names")?;
    let mut cfg = PortConfig::new(names, "dujd_bridge_export");
    cfg.iceoryx_prefix = iceoryx_prefix.map(str::to_owned);
    let node = BridgeNode::open(&cfg).context("opening the export's iceoryx2 node")?;
    let mut arms: BTreeMap<String, Arm> = BTreeMap::new();
    let mut counters = Counters::default();
    loop {
        // Discovery, off the data path: the arms whose copies exist in this domain now.
        for arm in list_arms(iceoryx_prefix, &scope.service_prefix, true).context("listing the arms")? {
            if scope.admits(&arm) && !arms.contains_key(&arm) {
                match open_arm(&node, session, side, scope, &arm) {
                    Ok(a) => {
                        tracing::info!("exporting arm {arm}: {} copies", a.lanes.len());
                        arms.insert(arm, a);
                    }
                    Err(e) => tracing::warn!("arm {arm}: not exported: {e:#}"),
                }
            }
        }
        if serve(&arms, poll, Instant::now() + discover, &mut counters)? {
            return Ok(counters);
        }
    }
}

/// Moves samples as their wake events (or the poll) come, until `until`; `true` when a stop
/// signal (SIGINT, SIGTERM, …: [`dujd_rt::install_stop_flag`]) asked to stop.
fn serve(
    arms: &BTreeMap<String, Arm>,
    poll: Duration,
    until: Instant,
    counters: &mut Counters,
) -> anyhow::Result<bool> {
    let waitset = WaitSetBuilder::new().create::<ipc::Service>().context("creating the WaitSet")?;
    let mut _guards = Vec::with_capacity(arms.len());
    for arm in arms.values() {
        _guards.push(waitset.attach_notification(&arm.wake).context("attaching a wake event")?);
    }
    let _poll = waitset.attach_interval(poll).context("attaching the poll interval")?;
    loop {
        let left = until.saturating_duration_since(Instant::now());
        if left.is_zero() {
            return Ok(false);
        }
        let result = waitset
            .wait_and_process_once_with_timeout(
                |_| {
                    for arm in arms.values() {
                        // Consume the notifications first: a publish after this wakes us again.
                        let _ = arm.wake.try_wait(|_| {});
                        for lane in &arm.lanes {
                            drain(lane, counters);
                        }
                    }
                    CallbackProgression::Continue
                },
                left,
            )
            .context("waiting on the WaitSet")?;
        // iceoryx2 names any signal that interrupts the wait `Interrupt`: a SIGSTOP/SIGCONT
        // pair (or SIGWINCH, SIGCHLD) is no request to stop. Only the stop flag says so (the
        // bridge exited 0 after a SIGSTOP of 0.2 s, as if asked to stop).
        if matches!(result, WaitSetRunResult::TerminationRequest | WaitSetRunResult::Interrupt)
            && dujd_rt::stop_requested()
        {
            return Ok(true);
        }
    }
}

/// Puts every pending sample of `lane` on Zenoh.
fn drain(lane: &Lane, counters: &mut Counters) {
    let received = lane.source.drain(&mut |bytes| match lane.publisher.put(bytes.to_vec()).wait() {
        Ok(()) => counters.moved += 1,
        Err(_) => counters.failed += 1,
    });
    if received.is_err() {
        counters.failed += 1;
    }
}

/// Opens the exported copies of `arm`, their Zenoh publishers and the wake event's listener.
fn open_arm(
    node: &BridgeNode,
    session: &zenoh::Session,
    side: Side,
    scope: &Scope,
    arm: &str,
) -> anyhow::Result<Arm> {
    let names = scope.names(arm)?;
    let mut lanes = Vec::new();
    for service in topics::exported(side) {
        let name = topics::service_name(&names, service);
        let source = topics::source(node, service, name)?;
        let publisher = session
            .declare_publisher(name.to_owned())
            .encoding(Encoding::APPLICATION_OCTET_STREAM.with_schema(service.type_name))
            // Not batched: each sample leaves at once.
            .express(true)
            // A full transmit queue makes the put wait, not drop: the samples back up in the
            // copy's iceoryx2 buffer (256, the oldest dropped beyond), never on the daemon. With
            // `Drop` a loaded host lost 2 % of the setpoints.
            .congestion_control(zenoh::qos::CongestionControl::Block)
            .wait()
            .map_err(|e| anyhow::anyhow!("declaring the Zenoh publisher {name}: {e}"))?;
        lanes.push(Lane { source, publisher });
    }
    let (wake, event) = node.listener(topics::service_name(&names, topics::wake(side)))?;
    Ok(Arm { lanes, wake, _event: event })
}
