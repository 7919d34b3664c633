//! (Skeleton: work package in progress.)
