//! One module per subcommand that is more than a few lines (eval and plot live in main.rs).
pub mod airframe;
pub mod bench;
pub mod experiment;
pub mod export;
pub mod train;
