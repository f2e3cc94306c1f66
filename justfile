# The everyday commands; each is the cargo command the README shows.
# Install just with `cargo install just` (or run the cargo commands directly).

# Run every test of the workspace.
test:
    cargo test --workspace

# Formatting, lints (warnings are errors) and docs, as CI runs them.
lint:
    cargo fmt --all --check
    cargo clippy --workspace --all-targets -- -D warnings
    RUSTDOCFLAGS="-D warnings" cargo doc --workspace --no-deps

# Criterion benchmarks of every crate.
bench:
    cargo bench --workspace

# The main job: reproduce the dissertation's figures (every experiment, one summary table).
reproduce:
    cargo run --release --bin reproduce

# What CI runs.
ci:
    bash .ci/run
