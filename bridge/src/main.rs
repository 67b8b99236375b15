//! `dujd-bridge`: carries the remote copies of dujd daemons between two hosts over Zenoh.
//!
//! One bridge runs on each host, each in its iceoryx2 domain, joined by one Zenoh session
//! (TCP, peers listed in its Zenoh config). It carries exactly the four remote copies
//! `{prefix}/{arm}/remote/{topic}` of every arm under `--service-prefix` (or of the `--arm`s
//! named), each on the Zenoh key of the same name, and nothing else: it never opens a
//! drive-facing service, so it can neither take the local command slot nor publish setpoints.
//!
//! | side         | iceoryx2 → Zenoh (export)                           | Zenoh → iceoryx2 (import)  |
//! |--------------|-----------------------------------------------------|----------------------------|
//! | `arm`        | `joint_setpoint`, `loop_status`, `joint_state`      | `pose_command`             |
//! | `supervisor` | `pose_command`                                      | the three others           |
//!
//! Event-driven both ways, so a sample crosses as soon as it is published:
//! - export: the thread sleeps on an iceoryx2 `WaitSet` until a publisher notifies the copy's
//!   wake event ([`messages::ports::RemoteWake`]: the daemon once per tick, a remote controller
//!   after every command), then drains the copies and puts each sample on Zenoh, `express` (not
//!   batched). `--poll-ms` wakes it anyway, for publishers that do not notify. Every
//!   `--discover-ms` it lists the domain's arms (iceoryx2's service list) and opens the new ones.
//! - import: Zenoh's callbacks hand each sample to a thread that publishes it on the copy
//!   (opened when the first sample of an arm arrives, which is how a supervisor's domain gets
//!   the services that `duj-client monitor --discover` lists).
//!
//! A sample is the payload's bytes (its `#[repr(C)]` layout, `bytemuck::Pod`), with its
//! iceoryx2 type name as the Zenoh encoding's schema; the importer refuses a sample whose size
//! or type name differs (a peer of another protocol version), counts it and says so once per
//! copy. Validating the content is the receiver's job, as for a local peer: the daemon rejects
//! a bad command with a counted reason.

mod export;
mod import;
mod topics;

use std::path::PathBuf;
use std::time::Duration;

use anyhow::Context;
use clap::{Parser, ValueEnum};
use zenoh::Wait;

/// Command line.
#[derive(Debug, Parser)]
#[command(
    name = "dujd-bridge",
    version,
    about = "Carries dujd's remote copies (PREFIX/ARM/remote/*) between two hosts over Zenoh, event-driven"
)]
struct Cli {
    /// Which host this is: `arm` (the daemons run here) or `supervisor` (remote controllers and
    /// monitors run here).
    #[arg(long, value_enum)]
    side: Side,
    /// Zenoh config (JSON5: mode, listen/connect endpoints, scouting); Zenoh's defaults when
    /// omitted (peer mode, multicast scouting).
    #[arg(short = 'z', long)]
    zenoh_config: Option<PathBuf>,
    /// The daemons' `io.service-prefix`.
    #[arg(long, default_value = "dujd")]
    service_prefix: String,
    /// Only these arms (manipulator names; repeatable). Default: every arm under the prefix.
    #[arg(long = "arm")]
    arms: Vec<String>,
    /// iceoryx2 global prefix of this host's domain (default: iceoryx2's configured one).
    #[arg(long)]
    iceoryx_prefix: Option<String>,
    /// Drain the exported copies at least this often, ms, even without a wake event (for
    /// publishers that do not notify).
    #[arg(long, default_value_t = 10, value_parser = clap::value_parser!(u64).range(1..=60_000))]
    poll_ms: u64,
    /// How often to look for new arms in this host's domain, ms.
    #[arg(long, default_value_t = 1000, value_parser = clap::value_parser!(u64).range(10..=600_000))]
    discover_ms: u64,
}

/// Which host a bridge runs on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub(crate) enum Side {
    /// The daemons' host: exports setpoints, status and joint state, imports commands.
    Arm,
    /// The other host: exports commands, imports the rest.
    Supervisor,
}

fn main() -> anyhow::Result<()> {
    // As every dujd process: iceoryx2's log plain and from warnings up, no colour off a terminal.
    dujd_rt::term::init_process_output();
    dujd_rt::term::init_stderr_tracing("info,zenoh=warn");
    let cli = Cli::parse();
    // Stop signals set a flag the export loop reads; others (SIGCONT after a SIGSTOP) only
    // interrupt its wait.
    dujd_rt::install_stop_flag().context("installing the stop signals' handler")?;
    messages::ServiceNames::new(&cli.service_prefix, "arm")
        .with_context(|| format!("--service-prefix {:?}", cli.service_prefix))?;
    for arm in &cli.arms {
        messages::ServiceNames::new(&cli.service_prefix, arm).with_context(|| format!("--arm {arm:?}"))?;
    }
    let config = match &cli.zenoh_config {
        Some(path) => zenoh::Config::from_file(path)
            .map_err(|e| anyhow::anyhow!("reading the Zenoh config {}: {e}", path.display()))?,
        None => zenoh::Config::default(),
    };
    let session =
        zenoh::open(config).wait().map_err(|e| anyhow::anyhow!("opening the Zenoh session: {e}"))?;
    let scope = topics::Scope { service_prefix: cli.service_prefix.clone(), arms: cli.arms.clone() };
    let importer = import::start(session.clone(), cli.side, scope.clone(), cli.iceoryx_prefix.clone())?;
    tracing::info!(
        "dujd-bridge {:?}: {}/{}/remote/* over Zenoh (session {}); exports {:?}, imports {:?}",
        cli.side,
        cli.service_prefix,
        if cli.arms.is_empty() { "*".to_owned() } else { cli.arms.join("|") },
        session.zid(),
        topics::exported(cli.side).iter().map(|t| t.topic).collect::<Vec<_>>(),
        topics::imported(cli.side).iter().map(|t| t.topic).collect::<Vec<_>>(),
    );
    let exported = export::run(
        &session,
        cli.side,
        &scope,
        cli.iceoryx_prefix.as_deref(),
        Duration::from_millis(cli.poll_ms),
        Duration::from_millis(cli.discover_ms),
    )?;
    let imported = importer.counters();
    tracing::info!(
        "dujd-bridge stopped: exported {} samples ({} put failures), imported {} ({} refused, {} publish failures)",
        exported.moved,
        exported.failed,
        imported.moved,
        imported.refused,
        imported.failed
    );
    Ok(())
}
