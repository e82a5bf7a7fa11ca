//! `cargo run --example audit -- tasks/*.toml`: prints each spec's static checks.
fn main() {
    let mut failed = false;
    for path in std::env::args().skip(1) {
        let t = std::time::Instant::now();
        match verify::static_audit(&path) {
            Err(e) => {
                failed = true;
                println!("{e}");
            }
            Ok(r) => {
                println!(
                    "{path}: {} ({:.1} ms)",
                    if r.passed() { "passed" } else { "FAILED" },
                    t.elapsed().as_secs_f64() * 1e3
                );
                let width = r.checks.iter().map(|c| c.name.len()).max().unwrap_or(0);
                for c in &r.checks {
                    println!(
                        "  {:width$} {:5} residual {:.3e} tol {:.3e}  {}",
                        c.name,
                        if c.passed { "ok" } else { "FAIL" },
                        c.residual,
                        c.tolerance,
                        c.detail
                    );
                }
                for w in &r.warnings {
                    println!("  warning: {w}");
                }
                failed |= !r.passed();
            }
        }
    }
    std::process::exit(i32::from(failed));
}
