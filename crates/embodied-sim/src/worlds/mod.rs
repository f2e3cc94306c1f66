//! Chapter worlds behind the `hal` traits.

pub mod jump;
