//! pillowctl's tests, one binary: goal files, task options, the paper's scoring (Table 3,
//! s_mean and its minimum), the fleet table and the printed reports. No network, no processes.

#![allow(clippy::unwrap_used, clippy::expect_used)]

mod fleet;
mod goals;
mod report;
mod score;
mod task;
