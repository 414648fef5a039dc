//! The input options `decode` and `replay` share: which log format to read
//! (by extension unless `--input-format` says), and the interface name of
//! ASC/BLF frames (those formats number channels).

use std::path::Path;

use ads_gateway::can::logformat::{ChannelNames, InputFormat};

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum FormatChoice {
    Candump,
    Asc,
    Blf,
}

#[derive(Debug, Clone, clap::Args)]
pub struct InputArgs {
    /// Log format; default by extension: `.asc` Vector ASC, `.blf` Vector
    /// BLF, anything else candump.
    #[arg(long = "input-format", value_enum, value_name = "FORMAT")]
    pub input_format: Option<FormatChoice>,
    /// Interface name for the frames of an ASC or BLF log (which number
    /// channels); default `can<N-1>` for channel N.
    #[arg(long = "iface", value_name = "NAME")]
    pub iface: Option<String>,
}

impl InputArgs {
    pub fn format_of(&self, path: &Path) -> InputFormat {
        match self.input_format {
            Some(FormatChoice::Candump) => InputFormat::Candump,
            Some(FormatChoice::Asc) => InputFormat::Asc,
            Some(FormatChoice::Blf) => InputFormat::Blf,
            None => InputFormat::from_path(path),
        }
    }

    pub fn names(&self) -> ChannelNames {
        match &self.iface {
            Some(name) => ChannelNames::Fixed(name.clone()),
            None => ChannelNames::Numbered,
        }
    }
}
