//! Shared set-up for the `io_*` tests: a unique service prefix and iceoryx2 prefix per test,
//! and removal of the files a prefix leaves in `/dev/shm` (and `/tmp/iceoryx2`) at teardown.

#![allow(dead_code)]

use std::sync::atomic::{AtomicU32, Ordering};

use dujd::io::IoConfig;
use iceoryx2::prelude::SemanticString as _;
use messages::ServiceNames;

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
    pub fn new(tag: &str) -> Self {
        let n = NEXT.fetch_add(1, Ordering::SeqCst);
        let pid = std::process::id();
        Self::with_prefix(format!("dujdt_{tag}_{pid}_{n}_"), &format!("test_{pid}_{n}"))
    }

    /// An environment with given prefixes (a child process re-uses its parent's).
    pub fn with_prefix(iox_prefix: String, service_prefix: &str) -> Self {
        Self {
            names: ServiceNames::new(service_prefix, "arm").unwrap(),
            service_prefix: service_prefix.to_owned(),
            iox_prefix,
        }
    }

    pub fn config(&self, node: &str) -> IoConfig {
        IoConfig {
            service_names: self.names.clone(),
            iceoryx_prefix: Some(self.iox_prefix.clone()),
            node_name: node.to_owned(),
        }
    }

    /// An iceoryx2 config with this test's prefix, for tests that talk to iceoryx2 directly.
    pub fn iceoryx_config(&self) -> iceoryx2::config::Config {
        let mut cfg = iceoryx2::config::Config::global_config().clone();
        cfg.global.prefix = iceoryx2::prelude::FileName::new(self.iox_prefix.as_bytes()).unwrap();
        cfg
    }
}

impl Drop for TestEnv {
    fn drop(&mut self) {
        remove_prefixed(std::path::Path::new("/dev/shm"), &self.iox_prefix);
        remove_prefixed_tree(std::path::Path::new("/tmp/iceoryx2"), &self.iox_prefix);
    }
}

fn remove_prefixed(dir: &std::path::Path, prefix: &str) {
    if let Ok(entries) = std::fs::read_dir(dir) {
        for e in entries.flatten() {
            if e.file_name().to_string_lossy().starts_with(prefix) {
                let _ = std::fs::remove_file(e.path());
            }
        }
    }
}

fn remove_prefixed_tree(dir: &std::path::Path, prefix: &str) {
    if let Ok(entries) = std::fs::read_dir(dir) {
        for e in entries.flatten() {
            let path = e.path();
            if path.is_dir() {
                remove_prefixed_tree(&path, prefix);
            } else if e.file_name().to_string_lossy().starts_with(prefix) {
                let _ = std::fs::remove_file(path);
            }
        }
    }
}

/// Files of `prefix` still present in `/dev/shm` and `/tmp/iceoryx2`.
pub fn leftover_files(prefix: &str) -> Vec<String> {
    let mut out = Vec::new();
    collect(std::path::Path::new("/dev/shm"), prefix, &mut out);
    collect(std::path::Path::new("/tmp/iceoryx2"), prefix, &mut out);
    out
}

fn collect(dir: &std::path::Path, prefix: &str, out: &mut Vec<String>) {
    if let Ok(entries) = std::fs::read_dir(dir) {
        for e in entries.flatten() {
            let path = e.path();
            if path.is_dir() {
                collect(&path, prefix, out);
            } else if e.file_name().to_string_lossy().starts_with(prefix) {
                out.push(path.display().to_string());
            }
        }
    }
}
