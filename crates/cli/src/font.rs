//! The one font plotters draws text with: DejaVu Sans, embedded from `assets/` (Bitstream Vera
//! licence, `assets/DejaVuSans-LICENSE.txt`), registered once as "sans-serif".

use plotters::style::{register_font, FontStyle};
use std::sync::Once;

static DEJAVU_SANS: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");

/// Registers the embedded font; call before drawing any text. Idempotent.
pub fn ensure_font() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        if register_font("sans-serif", FontStyle::Normal, DEJAVU_SANS).is_err() {
            tracing::warn!("the embedded font did not load: text in pictures will be missing");
        }
    });
}
