//! Prints the protocol as JSON (`messages::layout::protocol_json()`): the payload layouts as the
//! compiler laid them out and the services with their QoS, for foreign peers to be checked
//! against. `tests/python/test_layout.py` compares the Python `ctypes` structures and the
//! Python client's QoS with it; `client-example/python/dujd_protocol.json` is its output:
//!
//! ```sh
//! cargo run -q -p messages --example layout > client-example/python/dujd_protocol.json
//! ```

fn main() {
    print!("{}", messages::layout::protocol_json());
}
