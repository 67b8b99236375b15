//! iceoryx2 ports (filled in).
