//! Closed-loop episodes. (Skeleton.)
