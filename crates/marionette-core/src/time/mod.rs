//! Time: clocks, playback of clips on the global timeline, events, sync groups and
//! cross-fades.

mod clock;
pub mod crossfade;
pub mod events;
pub mod playback;
pub mod sync;

pub use clock::*;
