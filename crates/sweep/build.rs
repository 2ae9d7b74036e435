// `sqlx::migrate!` reads ../../migrations when the crate compiles; rebuild when a migration is added.
fn main() {
    println!("cargo:rerun-if-changed=../../migrations");
}
