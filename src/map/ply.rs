//! 3DGS binary PLY map files (SPEC §7).
