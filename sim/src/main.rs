//! The `ads-sim` command line.
fn main() -> anyhow::Result<()> {
    Ok(())
}
