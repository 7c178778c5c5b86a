//! The built-in simulator's binary, `mavins-sitl`, for tests that fly it as a stand-in autopilot,
//! and the free ports and temp directories they run it in.
//!
//! Included with `#[path = "support/sitl_bin.rs"] mod sitl_bin;`.

use std::path::PathBuf;
use std::process::Command;

pub fn mavins() -> PathBuf {
    PathBuf::from(env!("CARGO_BIN_EXE_mavins"))
}

/// `mavins-sitl` next to `mavins` (same target dir and profile); built once if missing.
pub fn mavins_sitl() -> PathBuf {
    let path = mavins().with_file_name("mavins-sitl");
    if !path.exists() {
        let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
        let release = mavins().parent().is_some_and(|d| d.ends_with("release"));
        let mut cmd = Command::new(cargo);
        cmd.args(["build", "-p", "mavins-sitl", "--bin", "mavins-sitl"]);
        if release {
            cmd.arg("--release");
        }
        let ok = cmd.status().is_ok_and(|s| s.success());
        assert!(ok && path.exists(), "cannot build {}", path.display());
    }
    path
}

/// A UDP port free on 127.0.0.1 now.
pub fn free_udp_port() -> u16 {
    let s = std::net::UdpSocket::bind("127.0.0.1:0").expect("bind a free port");
    s.local_addr().expect("local address").port()
}

/// A fresh, empty temp directory `mavins-{test}-{tag}-{pid}`.
pub fn temp_dir(test: &str, tag: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("mavins-{test}-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("temp dir");
    dir
}
