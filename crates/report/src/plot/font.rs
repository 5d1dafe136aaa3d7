//! The font every plot uses: DejaVu Sans 2.37 (Bitstream Vera licence with public-domain
//! DejaVu changes, `assets/DejaVuSans-LICENSE.txt`), embedded in the binary and registered
//! with plotters' `ab_glyph` text renderer as the family `sans-serif`.

use std::sync::OnceLock;

use plotters::style::{FontStyle, register_font};

use crate::error::ReportError;

/// The family name the plots ask for; the embedded font is registered under it.
pub const FAMILY: &str = "sans-serif";

/// The embedded font file's name.
pub const FONT_FILE: &str = "DejaVuSans.ttf";

/// The embedded font file (DejaVu Sans 2.37, as shipped in the `dejavu` 2.37.0 crate).
pub static FONT_TTF: &[u8] = include_bytes!("../../assets/DejaVuSans.ttf");

/// Registers the embedded font with plotters (once per process).
pub fn register() -> Result<(), ReportError> {
    static DONE: OnceLock<bool> = OnceLock::new();
    let ok = *DONE.get_or_init(|| register_font(FAMILY, FontStyle::Normal, FONT_TTF).is_ok());
    if ok {
        Ok(())
    } else {
        Err(ReportError::Font { name: FONT_FILE })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn embedded_font_is_a_truetype_file_and_registers() {
        // TrueType files start with the sfnt version 0x00010000.
        assert_eq!(&FONT_TTF[..4], &[0, 1, 0, 0]);
        register().unwrap();
        register().unwrap();
    }
}
