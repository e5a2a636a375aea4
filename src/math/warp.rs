//! The spherical warp (ASG-REFERENCE 6.2).
