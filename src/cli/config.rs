//! `mavins config`: print the documented default configuration, or check a file.

use anyhow::Context;
use mavins::config::{Config, DEFAULT_TOML};
use std::path::PathBuf;

#[derive(clap::Args)]
#[group(required = true, multiple = false)]
pub struct Args {
    /// Print every setting with its default and its documentation (a valid config file).
    #[arg(long)]
    pub print_default: bool,
    /// Check that FILE is a valid configuration (unknown keys and wrong types are errors).
    #[arg(long, value_name = "FILE")]
    pub check: Option<PathBuf>,
    /// Print the MAVLink parameter names of the settings (as `mavins run` answers
    /// PARAM_REQUEST_LIST) as a Markdown table.
    #[arg(long)]
    pub params: bool,
}

pub fn run(a: Args) -> anyhow::Result<()> {
    if a.print_default {
        print!("{DEFAULT_TOML}");
        return Ok(());
    }
    if a.params {
        let table = mavins::daemon::params::ParamTable::new(&Config::default());
        print!("{}", table.markdown());
        return Ok(());
    }
    if let Some(path) = a.check {
        let cfg = Config::load(&path).with_context(|| format!("checking {}", path.display()))?;
        let changed = changed_tables(&cfg);
        println!(
            "{}: valid{}",
            path.display(),
            if changed.is_empty() {
                " (all defaults)".to_string()
            } else {
                format!("; differs from the defaults in [{}]", changed.join("], ["))
            }
        );
    }
    Ok(())
}

fn changed_tables(cfg: &Config) -> Vec<&'static str> {
    let d = Config::default();
    let mut out = Vec::new();
    if cfg.filter != d.filter {
        out.push("filter");
    }
    if cfg.decode != d.decode {
        out.push("decode");
    }
    if cfg.output != d.output {
        out.push("output");
    }
    if cfg.daemon != d.daemon {
        out.push("daemon");
    }
    out
}
