//! `pipeline dag [--format text|dot|json]`.

use super::{load, print_json};
use crate::Global;
use engine::Registry;

#[derive(Clone, Copy, clap::ValueEnum)]
pub enum Format {
    Text,
    Dot,
    Json,
}

#[derive(clap::Args)]
pub struct Args {
    #[arg(long, value_enum, default_value = "text")]
    pub format: Format,
}

pub fn main(g: &Global, reg: &Registry, a: Args) -> u8 {
    let (_ws, plan) = match load(g, reg) {
        Ok(x) => x,
        Err(code) => return code,
    };
    match if g.json { Format::Json } else { a.format } {
        Format::Text => print!("{}", engine::ops::dag::text(&plan)),
        Format::Dot => print!("{}", engine::ops::dag::dot(&plan)),
        Format::Json => print_json(&engine::ops::dag::json(&plan)),
    }
    0
}
