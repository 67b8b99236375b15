//! Prints the payload layouts as the compiler laid them out, as one line of JSON
//! (`messages::layout::to_json(&describe())`), for foreign mirrors to be checked against:
//! `tests/python/test_layout.py` compares the Python `ctypes` structures with it.
//!
//! ```sh
//! cargo run -q -p messages --example layout
//! ```

fn main() {
    println!("{}", messages::layout::to_json(&messages::layout::describe()));
}
