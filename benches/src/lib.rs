//! criterion benchmarks of ramm live in `benches/benches/`; results and commands are recorded in
//! `docs/BENCHMARKS.md`.
