//! Our framed binary protocol, version 2 (filled in by the v2 codec work).
