//! The tasks and the vectorised env API (being written).
