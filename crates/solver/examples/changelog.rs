//! Prints the changed scene defaults as changelog text, from the table that the scene upgrade,
//! the store and its hints read ([`pfrac_solver::model::upgrade::CHANGED_DEFAULTS`]): the lines
//! that CHANGELOG.md gives for each version's defaults.
//!
//! `cargo run --release -p pfrac-solver --example changelog`

fn main() {
    print!("{}", pfrac_solver::model::upgrade::changelog());
}
