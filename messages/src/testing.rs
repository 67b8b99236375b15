//! Isolation for tests of programs built on these ports: a unique iceoryx2 prefix and service
//! prefix per test, and removal of the files the prefix leaves in `/dev/shm` and
//! `/tmp/iceoryx2`. Used by the tests of this workspace (`messages`, `dujd-rt`, `dujd`, the
//! end-to-end crate); public like iceoryx2's own `testing` module, for the same purpose.
//!
//! Two peers with the same iceoryx2 prefix and service names silently share the services, so
//! tests running side by side (or beside a developer's daemon on the defaults) must not use
//! the defaults. Each prefix leaves small files behind even after a clean shutdown.

use core::fmt::Debug;
use std::path::Path;
use std::sync::atomic::{AtomicU32, Ordering};

use iceoryx2::node::Node;
use iceoryx2::prelude::{SemanticString as _, ServiceName, ZeroCopySend};
use iceoryx2::service::builder::publish_subscribe;
use iceoryx2::service::ipc;

use crate::ports::PortConfig;
use crate::ServiceNames;

/// The folders iceoryx2 0.10 creates its files in (with the default config).
const ICEORYX_DIRS: [&str; 2] = ["/dev/shm", "/tmp/iceoryx2"];

static NEXT: AtomicU32 = AtomicU32::new(0);

/// One test's isolated names. Drop it after every port (declare it first): its `Drop` removes
/// the files of its iceoryx2 prefix.
#[derive(Debug)]
pub struct TestEnv {
    /// iceoryx2 `global.prefix` of this test.
    pub iox_prefix: String,
    /// Service prefix of this test (`ServiceNames::new(service_prefix, "arm")`).
    pub service_prefix: String,
    /// Service names of this test.
    pub names: ServiceNames,
}

impl TestEnv {
    /// Names unique to this process and call: `tag` shows in the file names, for debugging.
    pub fn new(tag: &str) -> Self {
        let n = NEXT.fetch_add(1, Ordering::SeqCst);
        let pid = std::process::id();
        Self::with_prefix(format!("dujdt_{tag}_{pid}_{n}_"), &format!("test_{pid}_{n}"))
    }

    /// An environment with given prefixes (a child process re-uses its parent's).
    ///
    /// # Panics
    /// If `service_prefix` is not a valid service prefix (a test's own mistake).
    pub fn with_prefix(iox_prefix: String, service_prefix: &str) -> Self {
        Self {
            names: ServiceNames::new(service_prefix, "arm").expect("a valid test service prefix"),
            service_prefix: service_prefix.to_owned(),
            iox_prefix,
        }
    }

    /// The port configuration of a peer named `node` in this environment.
    pub fn config(&self, node: &str) -> PortConfig {
        PortConfig {
            service_names: self.names.clone(),
            iceoryx_prefix: Some(self.iox_prefix.clone()),
            node_name: node.to_owned(),
            remote: false,
        }
    }

    /// An iceoryx2 config with this test's prefix, for tests that talk to iceoryx2 directly.
    ///
    /// # Panics
    /// If the prefix is not a valid file name (it is, by construction in [`TestEnv::new`]).
    pub fn iceoryx_config(&self) -> iceoryx2::config::Config {
        let mut cfg = iceoryx2::config::Config::global_config().clone();
        cfg.global.prefix =
            iceoryx2::prelude::FileName::new(self.iox_prefix.as_bytes()).expect("a valid iceoryx2 prefix");
        cfg
    }

    /// A bare iceoryx2 node in this test's domain, for a test that plays a foreign peer (a
    /// monitor, a naive peer with other QoS) beside the ports.
    ///
    /// # Panics
    /// If iceoryx2 cannot create the node (the test cannot run).
    pub fn node(&self) -> iceoryx2::node::Node<iceoryx2::service::ipc::Service> {
        iceoryx2::node::NodeBuilder::new()
            .config(&self.iceoryx_config())
            .create::<iceoryx2::service::ipc::Service>()
            .expect("an iceoryx2 node in the test's domain")
    }
}

/// The builder of the publish-subscribe service `name` with payload `T` on `node` (a bare node,
/// [`TestEnv::node`]): a test playing a foreign peer creates the service with its own QoS with
/// it, or opens one to read what its creator fixed.
///
/// # Panics
/// If `name` is not a valid iceoryx2 service name (a test's own mistake).
pub fn topic_builder<T: Debug + ZeroCopySend>(
    node: &Node<ipc::Service>,
    name: &str,
) -> publish_subscribe::Builder<T, (), ipc::Service> {
    let name = ServiceName::new(name).expect("a valid test service name");
    node.service_builder(&name).publish_subscribe::<T>()
}

impl Drop for TestEnv {
    fn drop(&mut self) {
        remove_iceoryx_files(&self.iox_prefix);
    }
}

/// Removes every file and folder below `/dev/shm` and `/tmp/iceoryx2` whose name starts with
/// the iceoryx2 prefix `prefix` (call it after every peer of the prefix is gone).
pub fn remove_iceoryx_files(prefix: &str) {
    for dir in ICEORYX_DIRS {
        remove_prefixed(Path::new(dir), prefix);
    }
}

/// Files of the iceoryx2 prefix `prefix` still present in `/dev/shm` and `/tmp/iceoryx2`.
pub fn leftover_iceoryx_files(prefix: &str) -> Vec<String> {
    let mut out = Vec::new();
    for dir in ICEORYX_DIRS {
        collect(Path::new(dir), prefix, &mut out);
    }
    out
}

fn remove_prefixed(dir: &Path, prefix: &str) {
    let Ok(entries) = std::fs::read_dir(dir) else { return };
    for entry in entries.flatten() {
        let path = entry.path();
        if entry.file_name().to_string_lossy().starts_with(prefix) {
            if path.is_dir() {
                let _ = std::fs::remove_dir_all(&path);
            } else {
                let _ = std::fs::remove_file(&path);
            }
        } else if path.is_dir() {
            remove_prefixed(&path, prefix);
        }
    }
}

fn collect(dir: &Path, prefix: &str, out: &mut Vec<String>) {
    let Ok(entries) = std::fs::read_dir(dir) else { return };
    for entry in entries.flatten() {
        let path = entry.path();
        if path.is_dir() {
            collect(&path, prefix, out);
        } else if entry.file_name().to_string_lossy().starts_with(prefix) {
            out.push(path.display().to_string());
        }
    }
}
