//! A child process of a benchmark binary, stopped with SIGINT and reaped when dropped (also
//! when the benchmark bails out early), so no daemon or simulator outlives its benchmark.

use std::process::{Child, Command};

pub struct StoppedChild(pub Option<Child>);

impl StoppedChild {
    /// The child's pid (0 once stopped).
    #[allow(dead_code)] // each benchmark binary compiles this module; not all ask for the pid
    pub fn pid(&self) -> u32 {
        self.0.as_ref().map_or(0, Child::id)
    }

    /// SIGINT, wait, and what it printed on stdout (a daemon's session summary).
    pub fn stop(&mut self) -> String {
        let Some(child) = self.0.take() else {
            return String::new();
        };
        let _ = Command::new("kill")
            .args(["-INT", &child.id().to_string()])
            .status();
        child
            .wait_with_output()
            .map(|o| String::from_utf8_lossy(&o.stdout).into_owned())
            .unwrap_or_default()
    }
}

impl Drop for StoppedChild {
    fn drop(&mut self) {
        self.stop();
    }
}
