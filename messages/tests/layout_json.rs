//! The protocol JSON (`messages::layout::protocol_json`) that foreign peers are checked
//! against: well-formed JSON that lists every payload type with every field, in memory order,
//! and every service with its QoS; and the copy shipped beside the Python client is current.
//!
//! The documented field tables (offset, size and kind of every field) are written once here
//! and checked against both `describe()` and the JSON.
//!
//! Parsed with a small JSON reader written here rather than a dependency, so the `messages`
//! crate's dev-dependencies stay inside the workspace; it accepts exactly the JSON grammar
//! (RFC 8259) and fails on anything else, trailing bytes included.

use std::collections::BTreeMap;

use messages::layout::{describe, protocol_json, to_json, TypeLayout};
use messages::qos::{Service, WakeQos, REMOTE_SERVICES, SERVICES};
use messages::{JointJogCommand, JointSetpoint, JointState, LoopStatus, PoseCommand, TwistCommand};

#[derive(Debug, Clone, PartialEq)]
enum Json {
    Null,
    Bool(bool),
    Number(f64),
    String(String),
    Array(Vec<Json>),
    Object(BTreeMap<String, Json>),
}

impl Json {
    fn get(&self, key: &str) -> &Json {
        match self {
            Json::Object(m) => m.get(key).unwrap_or_else(|| panic!("missing key {key:?} in {self:?}")),
            _ => panic!("{self:?} is not an object"),
        }
    }
    fn str(&self) -> &str {
        match self {
            Json::String(s) => s,
            _ => panic!("{self:?} is not a string"),
        }
    }
    fn usize(&self) -> usize {
        match self {
            Json::Number(n) if n.fract() == 0.0 && *n >= 0.0 => *n as usize,
            _ => panic!("{self:?} is not a non-negative integer"),
        }
    }
    fn array(&self) -> &[Json] {
        match self {
            Json::Array(a) => a,
            _ => panic!("{self:?} is not an array"),
        }
    }
    fn bool(&self) -> bool {
        match self {
            Json::Bool(b) => *b,
            _ => panic!("{self:?} is not a boolean"),
        }
    }
    fn keys(&self) -> Vec<&str> {
        match self {
            Json::Object(m) => m.keys().map(String::as_str).collect(),
            _ => panic!("{self:?} is not an object"),
        }
    }
}

#[derive(Debug)]
struct Parser<'a> {
    s: &'a [u8],
    i: usize,
}

impl Parser<'_> {
    fn parse(text: &str) -> Result<Json, String> {
        let mut p = Parser { s: text.as_bytes(), i: 0 };
        let v = p.value()?;
        p.ws();
        if p.i != p.s.len() {
            return Err(format!("trailing bytes at {}", p.i));
        }
        Ok(v)
    }

    fn ws(&mut self) {
        while matches!(self.s.get(self.i), Some(b' ' | b'\t' | b'\n' | b'\r')) {
            self.i += 1;
        }
    }

    fn eat(&mut self, c: u8) -> Result<(), String> {
        self.ws();
        if self.s.get(self.i) == Some(&c) {
            self.i += 1;
            Ok(())
        } else {
            Err(format!("expected {:?} at {}", c as char, self.i))
        }
    }

    fn literal(&mut self, word: &str, v: Json) -> Result<Json, String> {
        if self.s[self.i..].starts_with(word.as_bytes()) {
            self.i += word.len();
            Ok(v)
        } else {
            Err(format!("bad literal at {}", self.i))
        }
    }

    fn value(&mut self) -> Result<Json, String> {
        self.ws();
        match self.s.get(self.i).copied() {
            Some(b'{') => {
                self.i += 1;
                let mut m = BTreeMap::new();
                self.ws();
                if self.s.get(self.i) == Some(&b'}') {
                    self.i += 1;
                    return Ok(Json::Object(m));
                }
                loop {
                    self.ws();
                    let k = self.string()?;
                    self.eat(b':')?;
                    let v = self.value()?;
                    if m.insert(k.clone(), v).is_some() {
                        return Err(format!("duplicate key {k:?}"));
                    }
                    self.ws();
                    match self.s.get(self.i) {
                        Some(b',') => self.i += 1,
                        Some(b'}') => {
                            self.i += 1;
                            return Ok(Json::Object(m));
                        }
                        _ => return Err(format!("expected ',' or '}}' at {}", self.i)),
                    }
                }
            }
            Some(b'[') => {
                self.i += 1;
                let mut a = Vec::new();
                self.ws();
                if self.s.get(self.i) == Some(&b']') {
                    self.i += 1;
                    return Ok(Json::Array(a));
                }
                loop {
                    a.push(self.value()?);
                    self.ws();
                    match self.s.get(self.i) {
                        Some(b',') => self.i += 1,
                        Some(b']') => {
                            self.i += 1;
                            return Ok(Json::Array(a));
                        }
                        _ => return Err(format!("expected ',' or ']' at {}", self.i)),
                    }
                }
            }
            Some(b'"') => self.string().map(Json::String),
            Some(b't') => self.literal("true", Json::Bool(true)),
            Some(b'f') => self.literal("false", Json::Bool(false)),
            Some(b'n') => self.literal("null", Json::Null),
            Some(b'-' | b'0'..=b'9') => self.number(),
            _ => Err(format!("unexpected byte at {}", self.i)),
        }
    }

    fn string(&mut self) -> Result<String, String> {
        if self.s.get(self.i) != Some(&b'"') {
            return Err(format!("expected a string at {}", self.i));
        }
        self.i += 1;
        let mut out = String::new();
        loop {
            let c = *self.s.get(self.i).ok_or("unterminated string")?;
            self.i += 1;
            match c {
                b'"' => return Ok(out),
                b'\\' => {
                    let e = *self.s.get(self.i).ok_or("unterminated escape")?;
                    self.i += 1;
                    match e {
                        b'"' => out.push('"'),
                        b'\\' => out.push('\\'),
                        b'/' => out.push('/'),
                        b'b' => out.push('\u{8}'),
                        b'f' => out.push('\u{c}'),
                        b'n' => out.push('\n'),
                        b'r' => out.push('\r'),
                        b't' => out.push('\t'),
                        b'u' => {
                            let hex = self.s.get(self.i..self.i + 4).ok_or("short \\u escape")?;
                            let code =
                                u32::from_str_radix(std::str::from_utf8(hex).map_err(|e| e.to_string())?, 16)
                                    .map_err(|e| e.to_string())?;
                            out.push(char::from_u32(code).ok_or("surrogate in \\u escape")?);
                            self.i += 4;
                        }
                        _ => return Err(format!("bad escape at {}", self.i)),
                    }
                }
                c if c < 0x20 => return Err(format!("control character in string at {}", self.i)),
                _ => {
                    // Copy one UTF-8 sequence.
                    let start = self.i - 1;
                    let len = match c {
                        0x00..=0x7f => 1,
                        0xc0..=0xdf => 2,
                        0xe0..=0xef => 3,
                        _ => 4,
                    };
                    let bytes = self.s.get(start..start + len).ok_or("cut UTF-8 sequence")?;
                    out.push_str(std::str::from_utf8(bytes).map_err(|e| e.to_string())?);
                    self.i = start + len;
                }
            }
        }
    }

    fn number(&mut self) -> Result<Json, String> {
        let start = self.i;
        while matches!(self.s.get(self.i), Some(b'-' | b'+' | b'.' | b'e' | b'E' | b'0'..=b'9')) {
            self.i += 1;
        }
        let text = std::str::from_utf8(&self.s[start..self.i]).map_err(|e| e.to_string())?;
        let leading_zero = text.trim_start_matches('-').starts_with('0')
            && text.trim_start_matches('-').len() > 1
            && !text.trim_start_matches('-')[1..].starts_with(['.', 'e', 'E']);
        if leading_zero || text.ends_with(['.', '-', '+', 'e', 'E']) {
            return Err(format!("bad number {text:?}"));
        }
        text.parse().map(Json::Number).map_err(|_| format!("bad number {text:?}"))
    }
}

fn protocol() -> Json {
    let text = protocol_json();
    Parser::parse(&text).unwrap_or_else(|e| panic!("protocol JSON is malformed: {e}\n{text}"))
}

fn layouts_json() -> Json {
    protocol().get("payloads").clone()
}

#[test]
fn the_protocol_has_payloads_and_services_and_its_payloads_are_to_json_of_describe() {
    let json = protocol();
    assert_eq!(json.keys(), ["payloads", "remote_services", "remote_wake", "services"]);
    let alone = Parser::parse(&to_json(&describe())).unwrap();
    assert_eq!(json.get("payloads"), &alone);
}

#[test]
fn services_list_every_topic_with_its_payload_publisher_and_every_qos_value() {
    let json = protocol();
    check_services(json.get("services").array(), &SERVICES);
}

#[test]
fn remote_services_list_every_remote_copy_with_its_payload_publisher_and_every_qos_value() {
    let json = protocol();
    check_services(json.get("remote_services").array(), &REMOTE_SERVICES);
}

#[test]
fn the_remote_copies_wake_events_have_every_qos_value() {
    let wake = protocol().get("remote_wake").clone();
    assert_eq!(wake.keys(), ["max_listeners", "max_nodes", "max_notifiers"]);
    let WakeQos { max_notifiers, max_listeners, max_nodes } = WakeQos::REMOTE;
    assert_eq!(
        [wake.get("max_notifiers").usize(), wake.get("max_listeners").usize(), wake.get("max_nodes").usize()],
        [max_notifiers, max_listeners, max_nodes]
    );
}

fn check_services(services: &[Json], table: &[Service]) {
    assert_eq!(services.len(), table.len());
    for (j, s) in services.iter().zip(table) {
        assert_eq!(j.keys(), ["publisher", "qos", "topic", "type_name"]);
        assert_eq!(
            (j.get("topic").str(), j.get("type_name").str(), j.get("publisher").str()),
            (s.topic, s.type_name, s.publisher.as_str())
        );
        let q = j.get("qos");
        assert_eq!(
            q.keys(),
            [
                "enable_safe_overflow",
                "history_size",
                "max_nodes",
                "max_publishers",
                "max_subscribers",
                "subscriber_max_borrowed_samples",
                "subscriber_max_buffer_size",
            ]
        );
        let got = [
            q.get("max_publishers").usize(),
            q.get("max_subscribers").usize(),
            q.get("max_nodes").usize(),
            q.get("history_size").usize(),
            q.get("subscriber_max_buffer_size").usize(),
            q.get("subscriber_max_borrowed_samples").usize(),
        ];
        let want = [
            s.qos.max_publishers,
            s.qos.max_subscribers,
            s.qos.max_nodes,
            s.qos.history_size,
            s.qos.subscriber_max_buffer_size,
            s.qos.subscriber_max_borrowed_samples,
        ];
        assert_eq!(got, want, "{}", s.topic);
        assert_eq!(q.get("enable_safe_overflow").bool(), s.qos.enable_safe_overflow, "{}", s.topic);
    }
}

#[test]
fn the_protocol_json_shipped_beside_the_python_client_is_current() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../client-example/python/dujd_protocol.json");
    let shipped = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{path}: {e}"));
    assert!(
        shipped == protocol_json(),
        "{path} is out of date; regenerate it with\n  cargo run -q -p messages --example layout > client-example/python/dujd_protocol.json"
    );
}

#[test]
fn layout_json_is_well_formed_and_lists_the_six_payloads_in_order() {
    let json = layouts_json();
    let types: Vec<(&str, &str)> =
        json.array().iter().map(|t| (t.get("type_name").str(), t.get("rust_name").str())).collect();
    assert_eq!(
        types,
        [
            (PoseCommand::TYPE_NAME, "PoseCommand"),
            (JointSetpoint::TYPE_NAME, "JointSetpoint"),
            (LoopStatus::TYPE_NAME, "LoopStatus"),
            (JointState::TYPE_NAME, "JointState"),
            (TwistCommand::TYPE_NAME, "TwistCommand"),
            (JointJogCommand::TYPE_NAME, "JointJogCommand"),
        ]
    );
    assert_eq!(
        types.iter().map(|t| t.0).collect::<Vec<_>>(),
        [
            "dujd.PoseCommand.v1",
            "dujd.JointSetpoint.v4",
            "dujd.LoopStatus.v5",
            "dujd.JointState.v1",
            "dujd.TwistCommand.v1",
            "dujd.JointJogCommand.v1"
        ]
    );
}

#[test]
fn every_type_has_exactly_the_documented_keys_and_its_compiler_size_and_alignment() {
    let json = layouts_json();
    let sizes = [
        (core::mem::size_of::<PoseCommand>(), core::mem::align_of::<PoseCommand>()),
        (core::mem::size_of::<JointSetpoint>(), core::mem::align_of::<JointSetpoint>()),
        (core::mem::size_of::<LoopStatus>(), core::mem::align_of::<LoopStatus>()),
        (core::mem::size_of::<JointState>(), core::mem::align_of::<JointState>()),
        (core::mem::size_of::<TwistCommand>(), core::mem::align_of::<TwistCommand>()),
        (core::mem::size_of::<JointJogCommand>(), core::mem::align_of::<JointJogCommand>()),
    ];
    assert_eq!(json.array().len(), sizes.len());
    for (t, (size, align)) in json.array().iter().zip(sizes) {
        assert_eq!(t.keys(), ["align", "fields", "rust_name", "size", "type_name"]);
        assert_eq!((t.get("size").usize(), t.get("align").usize()), (size, align));
        for f in t.get("fields").array() {
            assert_eq!(f.keys(), ["kind", "name", "offset", "size"]);
        }
    }
    assert_eq!(sizes.map(|s| s.0), [80, 280, 360, 120, 72, 72]);
}

#[test]
fn fields_tile_each_type_in_memory_order_with_kinds_that_match_their_sizes() {
    for t in layouts_json().array() {
        let name = t.get("rust_name").str();
        let mut end = 0;
        for f in t.get("fields").array() {
            let (offset, size, kind) = (f.get("offset").usize(), f.get("size").usize(), f.get("kind").str());
            assert_eq!(offset, end, "{name}.{}: gap or overlap", f.get("name").str());
            end = offset + size;
            // "u64" -> 8, "f64[3]" -> 24.
            let (scalar, count) = match kind.split_once('[') {
                Some((s, n)) => (s, n.trim_end_matches(']').parse::<usize>().unwrap()),
                None => (kind, 1),
            };
            let bits: usize = scalar[1..].parse().unwrap_or_else(|_| panic!("kind {kind:?}"));
            assert!(matches!(&scalar[..1], "u" | "i" | "f"), "kind {kind:?}");
            assert_eq!(bits / 8 * count, size, "{name}.{}: kind {kind} vs size {size}", f.get("name").str());
        }
        assert_eq!(end, t.get("size").usize(), "{name}: trailing padding");
    }
}

#[test]
fn field_names_match_the_protocol_tables() {
    let json = layouts_json();
    let names: Vec<Vec<&str>> = json
        .array()
        .iter()
        .map(|t| t.get("fields").array().iter().map(|f| f.get("name").str()).collect())
        .collect();
    assert_eq!(names[0], POSE_COMMAND.map(|r| r.0));
    assert_eq!(names[1], JOINT_SETPOINT.map(|r| r.0));
    assert_eq!(names[2].len(), 36);
    assert_eq!((names[2][0], names[2][13], names[2][16]), ("seq", "mode", "status_send_errors"));
    assert_eq!((names[2][17], names[2][26]), ("stall_faults", "command_kind"));
    assert_eq!((names[2][27], names[2][28]), ("tool_position_m", "tool_orientation_xyzw"));
    assert_eq!((names[2][29], names[2][35]), ("kind_refused_commands", "velocity_receive_errors"));
    assert_eq!(names[3], JOINT_STATE.map(|r| r.0));
    assert_eq!(names[4], TWIST_COMMAND.map(|r| r.0));
    assert_eq!(names[5], JOINT_JOG_COMMAND.map(|r| r.0));
}

/// One row of a documented field table: name, offset (bytes), size (bytes), kind.
type Row = (&'static str, usize, usize, &'static str);

/// The README's `PoseCommand` table.
const POSE_COMMAND: [Row; 6] = [
    ("seq", 0, 8, "u64"),
    ("stamp_ns", 8, 8, "u64"),
    ("position_m", 16, 24, "f64[3]"),
    ("orientation_xyzw", 40, 32, "f64[4]"),
    ("flags", 72, 4, "u32"),
    ("_reserved", 76, 4, "u32"),
];

/// The README's `JointSetpoint` table.
const JOINT_SETPOINT: [Row; 17] = [
    ("seq", 0, 8, "u64"),
    ("stamp_ns", 8, 8, "u64"),
    ("published_ns", 16, 8, "u64"),
    ("command_seq", 24, 8, "u64"),
    ("command_stamp_ns", 32, 8, "u64"),
    ("positions", 40, 48, "f64[6]"),
    ("velocities", 88, 48, "f64[6]"),
    ("accelerations", 136, 48, "f64[6]"),
    ("cpe_m", 184, 8, "f64"),
    ("det_j", 192, 8, "f64"),
    ("status", 200, 4, "u32"),
    ("branch", 204, 4, "u32"),
    ("iterations", 208, 4, "u32"),
    ("flags", 212, 4, "u32"),
    ("path_time_ns", 216, 8, "u64"),
    ("tool_position_m", 224, 24, "f64[3]"),
    ("tool_orientation_xyzw", 248, 32, "f64[4]"),
];

/// The README's `JointState` table.
const JOINT_STATE: [Row; 6] = [
    ("seq", 0, 8, "u64"),
    ("stamp_ns", 8, 8, "u64"),
    ("positions", 16, 48, "f64[6]"),
    ("velocities", 64, 48, "f64[6]"),
    ("valid", 112, 4, "u32"),
    ("_reserved", 116, 4, "u32"),
];

/// The README's `TwistCommand` table.
const TWIST_COMMAND: [Row; 6] = [
    ("seq", 0, 8, "u64"),
    ("stamp_ns", 8, 8, "u64"),
    ("linear_m_s", 16, 24, "f64[3]"),
    ("angular_rad_s", 40, 24, "f64[3]"),
    ("frame", 64, 4, "u32"),
    ("flags", 68, 4, "u32"),
];

/// The README's `JointJogCommand` table.
const JOINT_JOG_COMMAND: [Row; 5] = [
    ("seq", 0, 8, "u64"),
    ("stamp_ns", 8, 8, "u64"),
    ("velocities", 16, 48, "f64[6]"),
    ("mask", 64, 4, "u32"),
    ("flags", 68, 4, "u32"),
];

/// A table's rows as the owned rows that `described_fields` and `json_fields` return.
fn owned(rows: &[Row]) -> Vec<(String, usize, usize, String)> {
    rows.iter().map(|(n, o, s, k)| ((*n).to_owned(), *o, *s, (*k).to_owned())).collect()
}

fn by_name(name: &str) -> TypeLayout {
    describe().into_iter().find(|l| l.rust_name == name).unwrap()
}

/// The rows of `describe()` for one type.
fn described_fields(l: &TypeLayout) -> Vec<(String, usize, usize, String)> {
    l.fields.iter().map(|f| (f.name.to_owned(), f.offset, f.size, f.kind.clone())).collect()
}

/// The rows of the JSON's `i`-th payload.
fn json_fields(json: &Json, i: usize) -> Vec<(String, usize, usize, String)> {
    json.array()[i]
        .get("fields")
        .array()
        .iter()
        .map(|f| {
            let name = f.get("name").str().to_owned();
            (name, f.get("offset").usize(), f.get("size").usize(), f.get("kind").str().to_owned())
        })
        .collect()
}

/// The documented tables: the payload's place in the JSON, its Rust and iceoryx2 type names,
/// its size (bytes) and its rows. Every payload aligns to 8 bytes.
const DOCUMENTED: [(usize, &str, &str, usize, &[Row]); 5] = [
    (0, "PoseCommand", "dujd.PoseCommand.v1", 80, &POSE_COMMAND),
    (1, "JointSetpoint", "dujd.JointSetpoint.v4", 280, &JOINT_SETPOINT),
    (3, "JointState", "dujd.JointState.v1", 120, &JOINT_STATE),
    (4, "TwistCommand", "dujd.TwistCommand.v1", 72, &TWIST_COMMAND),
    (5, "JointJogCommand", "dujd.JointJogCommand.v1", 72, &JOINT_JOG_COMMAND),
];

#[test]
fn every_documented_table_is_the_layout_describe_and_the_json_give() {
    let json = layouts_json();
    for (i, rust_name, type_name, size, rows) in DOCUMENTED {
        let l = by_name(rust_name);
        assert_eq!((l.type_name, l.size, l.align), (type_name, size, 8), "{rust_name}");
        assert_eq!(described_fields(&l), owned(rows), "{rust_name}: describe()");
        assert_eq!(json_fields(&json, i), owned(rows), "{rust_name}: the JSON");
    }
}

#[test]
fn the_reader_here_rejects_malformed_json() {
    for bad in
        ["", "[", "[1,]", "{\"a\":1,}", "{\"a\" 1}", "[01]", "[1.]", "\"a", "[] x", "{\"a\":1,\"a\":2}"]
    {
        assert!(Parser::parse(bad).is_err(), "{bad:?} accepted");
    }
    assert_eq!(Parser::parse(" [1, -2.5e3, \"\\u0041\", true, null] ").unwrap().array().len(), 5);
}

#[test]
fn the_readme_qos_table_states_every_value_of_messages_qos() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../README.md");
    let readme = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{path}: {e}"));
    let cells = |line: &str| -> Vec<String> {
        line.trim().trim_matches('|').split('|').map(|c| c.trim().trim_matches('`').to_owned()).collect()
    };
    let header = readme
        .lines()
        .find(|l| l.starts_with("| topic | payload | publisher |"))
        .unwrap_or_else(|| panic!("{path}: no QoS table (a row starting `| topic | payload | publisher |`)"));
    assert_eq!(
        cells(header)[3..],
        [
            "max_publishers",
            "max_subscribers",
            "max_nodes",
            "history_size",
            "subscriber_max_buffer_size",
            "subscriber_max_borrowed_samples",
            "enable_safe_overflow",
        ]
    );
    for s in SERVICES.iter().chain(&REMOTE_SERVICES) {
        let row = readme
            .lines()
            .find(|l| l.starts_with(&format!("| `{}` |", s.topic)))
            .unwrap_or_else(|| panic!("{path}: the QoS table has no row for {}", s.topic));
        let q = s.qos;
        let want = [
            q.max_publishers.to_string(),
            q.max_subscribers.to_string(),
            q.max_nodes.to_string(),
            q.history_size.to_string(),
            q.subscriber_max_buffer_size.to_string(),
            q.subscriber_max_borrowed_samples.to_string(),
            q.enable_safe_overflow.to_string(),
        ];
        assert_eq!(cells(row)[3..], want, "README QoS row of {}", s.topic);
    }
}

/// The payload tables of a document (`text`, the README or the crate docs with `//! ` removed):
/// for each layout, the rows of the table after its heading line
/// (`` `JointState` — `"dujd.JointState.v1"`, 120 bytes ``) as `(offset, size, field, type)`.
fn doc_table(
    text: &str,
    rust_name: &str,
    type_name: &str,
    size: usize,
) -> Vec<(usize, usize, String, String)> {
    let heading = format!("`{rust_name}` — `\"{type_name}\"`, {size} bytes");
    let mut lines = text.lines().skip_while(|l| !l.starts_with(&heading));
    assert!(lines.next().is_some(), "no table heading starting with {heading:?}");
    let table: Vec<&str> =
        lines.skip_while(|l| !l.starts_with('|')).take_while(|l| l.starts_with('|')).skip(2).collect();
    table
        .iter()
        .map(|row| {
            let cells: Vec<&str> = row.trim().trim_matches('|').split('|').map(str::trim).collect();
            assert_eq!(cells.len(), 4, "{row}");
            let number =
                |c: &str| c.parse::<usize>().unwrap_or_else(|_| panic!("{row}: {c:?} is not a number"));
            let code = |c: &str| c.trim_matches('`').to_owned();
            (number(cells[0]), number(cells[1]), code(cells[2]), code(cells[3]))
        })
        .collect()
}

#[test]
fn the_payload_tables_of_the_readme_and_the_crate_docs_state_every_field_of_describe() {
    let root = concat!(env!("CARGO_MANIFEST_DIR"), "/..");
    let read = |path: &str| {
        std::fs::read_to_string(format!("{root}/{path}")).unwrap_or_else(|e| panic!("{path}: {e}"))
    };
    let readme = read("README.md");
    let crate_docs: String = read("messages/src/lib.rs")
        .lines()
        .filter_map(|l| l.strip_prefix("//!"))
        .map(|l| l.strip_prefix(' ').unwrap_or(l))
        .collect::<Vec<_>>()
        .join("\n");
    for (doc, text) in [("README.md", &readme), ("messages/src/lib.rs", &crate_docs)] {
        for l in describe() {
            let want: Vec<(usize, usize, String, String)> =
                l.fields.iter().map(|f| (f.offset, f.size, f.name.to_owned(), f.kind.clone())).collect();
            assert_eq!(
                doc_table(text, l.rust_name, l.type_name, l.size),
                want,
                "{doc}: the {} table",
                l.rust_name
            );
        }
    }
}
