//! pymavlink, the reference MAVLink implementation, as an independent decoder for the tests.
//!
//! Included with `#[path = "support/pymavlink.rs"] mod pymavlink;`.

use std::process::Command;
use std::sync::Once;

static READY: Once = Once::new();

/// Make sure `python3 -c "import pymavlink"` works, installing it with pip if needed; panics if
/// neither works (the tests must not silently skip the reference check).
fn ensure_installed() {
    READY.call_once(|| {
        let import = || {
            Command::new("python3")
                .args(["-c", "import pymavlink"])
                .status()
                .is_ok_and(|s| s.success())
        };
        if import() {
            return;
        }
        let pip = Command::new("python3")
            .args(["-m", "pip", "install", "--quiet", "pymavlink"])
            .status();
        assert!(
            pip.is_ok_and(|s| s.success()) && import(),
            "pymavlink is not importable and `python3 -m pip install pymavlink` failed"
        );
    });
}

/// Run a Python script (with pymavlink importable) and return its standard output.
pub fn run(script: &str, args: &[&str]) -> String {
    ensure_installed();
    let out = Command::new("python3")
        .arg("-c")
        .arg(script)
        .args(args)
        .env("MAVLINK20", "1")
        .output()
        .unwrap_or_else(|e| panic!("cannot run python3: {e}"));
    assert!(
        out.status.success(),
        "python failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}
