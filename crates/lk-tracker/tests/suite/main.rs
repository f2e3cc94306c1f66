//! lk-tracker's integration tests, one module per topic, in one test binary: one link
//! and one set of the solver's optimized monomorphizations instead of ten (the crate is
//! built at opt-level 3 in tests). Run one topic with
//! `cargo test -p lk-tracker --test suite recover::`. `tests/no_alloc.rs` stays its own
//! binary: its counting allocator measures allocations of the whole process.

mod acceleration;
mod basin;
mod errors;
mod line_search;
mod recover;
mod rolling;
mod small_steps;
mod template_data;
mod tracker_rebase;
mod warp_properties;
