//! Parses a demonstrations file (YAML, CSV or MCAP) and prints its steps or the error:
//! `cargo run -p archive --example parse_demo_text -- FILE`.

fn main() {
    let Some(path) = std::env::args().nth(1) else {
        eprintln!("usage: parse_demo_text FILE");
        std::process::exit(2);
    };
    let bytes = match std::fs::read(&path) {
        Ok(b) => b,
        Err(e) => {
            eprintln!("{path}: {e}");
            std::process::exit(2);
        }
    };
    match archive::load_demonstrations(&bytes, &path) {
        Ok(d) => {
            println!("{} steps; info {:?}", d.steps.len(), d.info);
            for s in &d.steps {
                println!(
                    "  episode {} step {}: {} -> {}",
                    s.episode, s.step, s.state, s.action
                );
            }
        }
        Err(e) => {
            eprintln!("{e}");
            std::process::exit(1);
        }
    }
}
