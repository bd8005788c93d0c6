//! The real EvoBot firmware's machine-mode protocol (filled in by the legacy codec work).
