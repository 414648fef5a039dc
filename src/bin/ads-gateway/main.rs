//! The `ads-gateway` command line.
fn main() -> anyhow::Result<()> {
    Ok(())
}
