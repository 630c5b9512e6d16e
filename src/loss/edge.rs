//! SCEA: surface-coupled edge alignment (paper §III-C.2, SPEC §4).
