//! Procedural indoor RGB-D + semantics generator (the project's benchmark).
