//! Writes the tests' synthetic run folder (see `tests/common`) and draws it.
//!
//! `cargo run --example synthetic_run -- OUT_DIR [DIMENSIONS] [AGENTS] [TICKS] [DT]`

#[path = "../tests/common/mod.rs"]
mod common;

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let arg = |i: usize, default: &str| args.get(i).cloned().unwrap_or_else(|| default.to_string());
    let dir = std::path::PathBuf::from(arg(0, "/tmp/synthetic_run"));
    let synth = common::Synth {
        dimensions: arg(1, "3").parse()?,
        agents: arg(2, "5").parse()?,
        ticks: arg(3, "301").parse()?,
        dt: arg(4, "0.01").parse()?,
    };
    common::write_run(&dir, &synth);
    let start = std::time::Instant::now();
    for path in viz::plot_run(&dir)? {
        println!("{}", path.display());
    }
    let plot = start.elapsed().as_secs_f64();
    let start = std::time::Instant::now();
    let mcap = viz::write_mcap(&dir)?;
    println!(
        "{}: plot_run {plot:.3} s, write_mcap {:.3} s, {} kB",
        mcap.display(),
        start.elapsed().as_secs_f64(),
        std::fs::metadata(&mcap)?.len() / 1024
    );
    Ok(())
}
