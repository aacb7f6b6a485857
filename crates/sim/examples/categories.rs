fn main() {
    for c in navmem_sim::builtin_categories() {
        println!("{c}");
    }
}
