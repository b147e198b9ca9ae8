//! `pipeline verify` (being built).

use crate::Global;
use engine::Registry;

#[derive(clap::Args)]
pub struct Args {}

pub fn main(_g: &Global, _reg: &Registry, _a: Args) -> u8 {
    eprintln!("error: `verify` is not implemented yet");
    2
}
