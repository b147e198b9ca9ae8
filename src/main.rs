fn main() {
    println!("pipeline: under construction");
}
