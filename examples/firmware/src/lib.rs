//! The ecompass pipeline as it runs on a Cortex-M4F, shared by the firmware (`src/main.rs`,
//! `thumbv7em-none-eabihf`, run in QEMU) and by the host reference (`tests/qemu.rs`, and
//! `src/main.rs` built for the host). The same code, the same embedded log: any difference between
//! the two runs is a difference between the two builds of `ecompass-core`.
//!
//! * [`log`]: the simulated sensor log embedded in the image, and its binary format;
//! * [`pipeline`]: the stages, run over the log, reporting every result to a [`pipeline::Sink`];
//! * [`report`]: the line protocol the firmware prints and the host test parses;
//! * [`fixed`]: decimal printing of `f32` without `core::fmt`'s float machinery (several KiB of
//!   flash that a firmware would not otherwise link).
#![no_std]
#![warn(missing_docs)]

pub mod fixed;
pub mod log;
pub mod pipeline;
pub mod report;
