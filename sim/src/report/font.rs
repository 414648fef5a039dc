//! The TrueType font the figures are labelled with. plotters draws text with
//! ab_glyph (pure Rust, no fontconfig or freetype), from font bytes it is
//! given: DejaVu Sans from Debian's `fonts-dejavu-core`, or any TTF named by
//! `ADS_SIM_FONT`.

use std::sync::OnceLock;

use plotters::style::FontStyle;

use super::ReportError;

/// Environment variable naming a TTF file to use instead of DejaVu Sans.
pub const FONT_ENV: &str = "ADS_SIM_FONT";

/// Where Debian/Ubuntu (fonts-dejavu-core), Fedora and Arch put DejaVu Sans.
const SYSTEM_FONTS: [&str; 3] = [
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu-sans-fonts/DejaVuSans.ttf",
    "/usr/share/fonts/TTF/DejaVuSans.ttf",
];

static REGISTERED: OnceLock<Result<(), String>> = OnceLock::new();

/// Register the font as plotters' "sans-serif" family (once per process).
pub fn register_sans_serif() -> Result<(), ReportError> {
    REGISTERED
        .get_or_init(load_and_register)
        .clone()
        .map_err(ReportError::Font)
}

fn load_and_register() -> Result<(), String> {
    let candidates: Vec<String> = match std::env::var(FONT_ENV) {
        Ok(path) => vec![path],
        Err(_) => SYSTEM_FONTS.iter().map(|p| p.to_string()).collect(),
    };
    let Some((path, bytes)) = candidates
        .iter()
        .find_map(|p| std::fs::read(p).ok().map(|b| (p, b)))
    else {
        return Err(format!(
            "none of {} readable; install Debian's fonts-dejavu-core or set {FONT_ENV} to a .ttf file",
            candidates.join(", ")
        ));
    };
    // plotters keeps fonts for the whole process: leak the bytes once.
    let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
    plotters::style::register_font("sans-serif", FontStyle::Normal, bytes)
        .map_err(|_| format!("{path} is not a TrueType/OpenType font"))
}
