//! `ads-gateway check-config FILE`: validates a configuration against its
//! DBC files as `run` would, without opening a socket. Exit 0 when it can be
//! used, 2 (as `run` and `replay` exit on it) with a message naming the key
//! when it cannot.

use std::path::PathBuf;
use std::process::ExitCode;

use ads_gateway::gateway::config::GatewayConfig;
use ads_gateway::gateway::pipeline::Pipeline;

#[derive(Debug, clap::Args)]
pub struct CheckConfigArgs {
    /// Gateway configuration (TOML, see examples/gateway.toml).
    pub file: PathBuf,
}

pub fn run(args: &CheckConfigArgs) -> ExitCode {
    let resolved = match GatewayConfig::load(&args.file).and_then(GatewayConfig::resolve) {
        Ok(r) => r,
        Err(e) => return crate::bad_config(&e),
    };
    // What passed validation must also build (as `run` checks at start).
    if let Err(e) = Pipeline::new(
        resolved.inputs.clone(),
        resolved.outputs.clone(),
        &resolved.config.estimator,
        None,
    ) {
        return crate::bad_config(&e);
    }
    let bus = &resolved.config.bus;
    println!(
        "{}: ok (DBC: {}; input interface: {}; output interface: {})",
        args.file.display(),
        resolved.dbc_name,
        bus.iface.as_deref().unwrap_or("not set, give --iface"),
        bus.output_iface.as_deref().unwrap_or("the input interface"),
    );
    ExitCode::SUCCESS
}
