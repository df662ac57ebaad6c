//! `pillowctl`: the operator's tool over the network — submit a task and follow it, watch
//! progress, list the robots seen, stop an arm — and the local `demo` and `bench`, which start
//! the twin, the edge controller and the vision host as processes and run the paper's
//! experiment on them. The binary (`main.rs`) is glue over these modules.
//!
//! Pure: [`goals`] (goal files, which it reads), [`task`], [`score`], [`report`] and the table
//! half of [`fleet`]. On the network: [`net`], [`fleet::gather`], [`local`]. Processes:
//! [`stack`].

#![cfg_attr(test, allow(clippy::unwrap_used, clippy::expect_used))]

pub mod fleet;
pub mod goals;
pub mod local;
pub mod net;
pub mod report;
pub mod score;
pub mod stack;
pub mod task;
