//! The online SLAM system: tracking, mapping, densification, semantic fusion.
