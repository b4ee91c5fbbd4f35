fn main() {
    println!("quayplan");
}
