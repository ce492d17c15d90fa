//! The bundled DejaVu fonts (`assets/fonts`, their licence beside them): what the plots
//! and the renderer's text draw with, so that nothing depends on system fonts.

/// DejaVu Sans.
pub const REGULAR_TTF: &[u8] = include_bytes!("../../../assets/fonts/DejaVuSans.ttf");
/// DejaVu Sans Bold.
pub const BOLD_TTF: &[u8] = include_bytes!("../../../assets/fonts/DejaVuSans-Bold.ttf");
