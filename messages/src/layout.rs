//! The protocol as data, for foreign peers: the payload layouts as the compiler laid them out,
//! and the services with their QoS.
//!
//! [`describe`] reports every payload's type name, size, alignment and each field's offset,
//! size and kind (`"u64"`, `"f64[3]"`, ...), computed with `offset_of!`/`size_of` rather than
//! written by hand, and [`to_json`] renders that as JSON. [`protocol_json`] adds the services
//! ([`qos::SERVICES`]: topic, payload, publisher, QoS) and the remote copies a tunnel may bridge
//! ([`qos::REMOTE_SERVICES`], the same shape, topics `remote/...`) and the QoS of their wake events
//! ([`WakeQos::REMOTE`]: a remote controller notifies its command copy's) around it:
//!
//! ```json
//! {
//! "payloads": [ {"type_name": .., "rust_name": .., "size": .., "align": .., "fields": [..]}, .. ],
//! "services": [ {"topic": "pose_command", "type_name": .., "publisher": "controller",
//!                "qos": {"max_publishers": 1, .., "enable_safe_overflow": true}}, .. ],
//! "remote_services": [ {"topic": "remote/pose_command", .., "qos": {"max_publishers": 2, ..}}, .. ],
//! "remote_wake": {"max_notifiers": 4, "max_listeners": 4, "max_nodes": 20}
//! }
//! ```
//!
//! `cargo run -q -p messages --example layout` prints it; the copy the Python client reads its
//! QoS from, `client-example/python/dujd_protocol.json`, is checked against it
//! (`messages/tests/layout_json.rs`). A Python `ctypes` mirror (or any other language binding)
//! is checked against the payloads, so the Rust structs and [`qos`] stay the single source of
//! truth.

use core::mem::{align_of, offset_of, size_of};

use crate::qos::{self, Qos, Service, WakeQos};
use crate::{
    JointJogCommand, JointSetpoint, JointState, LoopStatus, PoseCommand, TeleopCounters, TwistCommand,
};

/// One field of a payload.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FieldLayout {
    /// The field name, as in the Rust struct.
    pub name: &'static str,
    /// Byte offset from the start of the payload.
    pub offset: usize,
    /// Size, bytes.
    pub size: usize,
    /// Primitive kind, with `[N]` for arrays: `"u32"`, `"u64"`, `"f64"`, `"f64[3]"`.
    pub kind: String,
}

/// One payload type.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TypeLayout {
    /// The iceoryx2 type name (`"dujd.PoseCommand.v1"`).
    pub type_name: &'static str,
    /// The Rust type name (`"PoseCommand"`).
    pub rust_name: &'static str,
    /// Size, bytes.
    pub size: usize,
    /// Alignment, bytes.
    pub align: usize,
    /// The fields in declaration (= memory) order.
    pub fields: Vec<FieldLayout>,
}

impl TypeLayout {
    /// Whether the fields tile the type exactly: each starts where the previous ended and the
    /// last ends at `size` (no implicit padding anywhere).
    pub fn is_tightly_packed(&self) -> bool {
        let mut end = 0;
        for f in &self.fields {
            if f.offset != end {
                return false;
            }
            end = f.offset + f.size;
        }
        end == self.size
    }

    /// The layout with a nested struct of `u64` counters at `offset` appended, each field by its
    /// own name as a foreign mirror reads it in place (`LoopStatus::teleop`'s
    /// [`TeleopCounters::NAMES`], in memory order).
    fn with_u64s_of(mut self, offset: usize, names: &[&'static str]) -> Self {
        self.fields.extend(names.iter().enumerate().map(|(i, &name)| FieldLayout {
            name,
            offset: offset + i * size_of::<u64>(),
            size: size_of::<u64>(),
            kind: "u64".to_owned(),
        }));
        self
    }

    /// This layout as a JSON object (keys: `type_name`, `rust_name`, `size`, `align`, `fields`
    /// with `name`, `offset`, `size`, `kind`).
    pub fn to_json(&self) -> String {
        let mut out = String::new();
        self.write_json(&mut out);
        out
    }

    fn write_json(&self, out: &mut String) {
        out.push_str("{\"type_name\":");
        push_json_str(out, self.type_name);
        out.push_str(",\"rust_name\":");
        push_json_str(out, self.rust_name);
        out.push_str(&format!(",\"size\":{},\"align\":{},\"fields\":[", self.size, self.align));
        for (i, f) in self.fields.iter().enumerate() {
            if i > 0 {
                out.push(',');
            }
            out.push_str("{\"name\":");
            push_json_str(out, f.name);
            out.push_str(&format!(",\"offset\":{},\"size\":{},\"kind\":", f.offset, f.size));
            push_json_str(out, &f.kind);
            out.push('}');
        }
        out.push_str("]}");
    }
}

/// Builds a [`TypeLayout`] from a struct and its field list. The field list is checked against
/// the struct by the compiler in one direction (an unknown field fails `offset_of!`) and by
/// `describe_covers_every_field` in the other (a missing field leaves a gap).
macro_rules! type_layout {
    ($ty:ident { $($field:ident),+ $(,)? }) => {
        TypeLayout {
            type_name: <$ty>::TYPE_NAME,
            rust_name: stringify!($ty),
            size: size_of::<$ty>(),
            align: align_of::<$ty>(),
            fields: vec![$(FieldLayout {
                name: stringify!($field),
                offset: offset_of!($ty, $field),
                size: field_size(|v: &$ty| &v.$field),
                kind: field_kind(|v: &$ty| &v.$field),
            }),+],
        }
    };
}

/// The layouts of all payloads: `PoseCommand`, `JointSetpoint`, `LoopStatus`, `JointState`,
/// `TwistCommand`, `JointJogCommand` (the order of [`qos::SERVICES`]).
pub fn describe() -> Vec<TypeLayout> {
    vec![
        type_layout!(PoseCommand { seq, stamp_ns, position_m, orientation_xyzw, flags, _reserved }),
        type_layout!(JointSetpoint {
            seq,
            stamp_ns,
            published_ns,
            command_seq,
            command_stamp_ns,
            positions,
            velocities,
            accelerations,
            cpe_m,
            det_j,
            status,
            branch,
            iterations,
            flags,
            path_time_ns,
            tool_position_m,
            tool_orientation_xyzw,
        }),
        type_layout!(LoopStatus {
            seq,
            stamp_ns,
            ticks,
            deadline_misses,
            skipped_periods,
            rejected_commands,
            unreachable_commands,
            stale_ticks,
            log_records_lost,
            window_ticks,
            wake_lateness_ns,
            tick_duration_ns,
            rate_hz,
            mode,
            command_receive_errors,
            setpoint_send_errors,
            status_send_errors,
            stall_faults,
            longest_stall_ns,
            stamp_lag_ns,
            path_lag_ns,
            command_delay_ns,
            command_period_ns,
            command_jitter_ns,
            remote_clock_offset_ns,
            command_clock,
            command_kind,
            tool_position_m,
            tool_orientation_xyzw,
        })
        .with_u64s_of(offset_of!(LoopStatus, teleop), &TeleopCounters::NAMES),
        type_layout!(JointState { seq, stamp_ns, positions, velocities, valid, _reserved }),
        type_layout!(TwistCommand { seq, stamp_ns, linear_m_s, angular_rad_s, frame, flags }),
        type_layout!(JointJogCommand { seq, stamp_ns, velocities, mask, flags }),
    ]
}

/// All layouts as a JSON array of [`TypeLayout::to_json`] objects.
pub fn to_json(layouts: &[TypeLayout]) -> String {
    let mut out = String::from("[");
    for (i, l) in layouts.iter().enumerate() {
        if i > 0 {
            out.push(',');
        }
        l.write_json(&mut out);
    }
    out.push(']');
    out
}

/// The whole protocol as JSON: `{"payloads": [..], "services": [..], "remote_services": [..],
/// "remote_wake": {..}}`
/// (module docs), one
/// payload or service per line so that a change shows as a readable diff.
pub fn protocol_json() -> String {
    let mut out = String::from("{\n\"payloads\": [\n");
    for (i, l) in describe().iter().enumerate() {
        if i > 0 {
            out.push_str(",\n");
        }
        l.write_json(&mut out);
    }
    out.push_str("\n],\n\"services\": [\n");
    for (i, s) in qos::SERVICES.iter().enumerate() {
        if i > 0 {
            out.push_str(",\n");
        }
        write_service_json(&mut out, s);
    }
    out.push_str("\n],\n\"remote_services\": [\n");
    for (i, s) in qos::REMOTE_SERVICES.iter().enumerate() {
        if i > 0 {
            out.push_str(",\n");
        }
        write_service_json(&mut out, s);
    }
    let WakeQos { max_notifiers, max_listeners, max_nodes } = WakeQos::REMOTE;
    out.push_str(&format!(
        "\n],\n\"remote_wake\": {{\"max_notifiers\":{max_notifiers},\"max_listeners\":{max_listeners},\"max_nodes\":{max_nodes}}}\n}}\n"
    ));
    out
}

fn write_service_json(out: &mut String, s: &Service) {
    out.push_str("{\"topic\":");
    push_json_str(out, s.topic);
    out.push_str(",\"type_name\":");
    push_json_str(out, s.type_name);
    out.push_str(",\"publisher\":");
    push_json_str(out, s.publisher.as_str());
    let Qos {
        max_publishers,
        max_subscribers,
        max_nodes,
        history_size,
        subscriber_max_buffer_size,
        subscriber_max_borrowed_samples,
        enable_safe_overflow,
    } = s.qos;
    out.push_str(&format!(
        ",\"qos\":{{\"max_publishers\":{max_publishers},\"max_subscribers\":{max_subscribers},\"max_nodes\":{max_nodes},\"history_size\":{history_size},\"subscriber_max_buffer_size\":{subscriber_max_buffer_size},\"subscriber_max_borrowed_samples\":{subscriber_max_borrowed_samples},\"enable_safe_overflow\":{enable_safe_overflow}}}}}"
    ));
}

fn field_size<T, F>(_project: fn(&T) -> &F) -> usize {
    size_of::<F>()
}

fn field_kind<T, F: Kind>(_project: fn(&T) -> &F) -> String {
    F::kind()
}

/// The protocol name of a field type.
trait Kind {
    fn kind() -> String;
}

macro_rules! primitive_kind {
    ($($t:ty),+) => { $(impl Kind for $t { fn kind() -> String { stringify!($t).to_owned() } })+ };
}
primitive_kind!(u8, u16, u32, u64, i8, i16, i32, i64, f32, f64);

impl<T: Kind, const N: usize> Kind for [T; N] {
    fn kind() -> String {
        format!("{}[{N}]", T::kind())
    }
}

fn push_json_str(out: &mut String, s: &str) {
    out.push('"');
    for c in s.chars() {
        match c {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            c if (c as u32) < 0x20 => out.push_str(&format!("\\u{:04x}", c as u32)),
            c => out.push(c),
        }
    }
    out.push('"');
}

#[cfg(test)]
mod tests {
    use super::*;

    fn by_name(name: &str) -> TypeLayout {
        describe().into_iter().find(|l| l.rust_name == name).unwrap()
    }

    #[test]
    fn no_payload_has_implicit_padding() {
        for l in describe() {
            let sum: usize = l.fields.iter().map(|f| f.size).sum();
            assert_eq!(sum, l.size, "{}", l.rust_name);
            assert!(l.is_tightly_packed(), "{}", l.rust_name);
            assert_eq!(l.align, 8, "{}", l.rust_name);
        }
    }

    #[test]
    fn describe_covers_every_field() {
        // A field left out of the macro call would leave a gap, so the tight packing above
        // already implies it; the counts make the failure obvious.
        assert_eq!(by_name("PoseCommand").fields.len(), 6);
        assert_eq!(by_name("JointSetpoint").fields.len(), 17);
        assert_eq!(by_name("LoopStatus").fields.len(), 36);
        assert_eq!(by_name("JointState").fields.len(), 6);
        assert_eq!(by_name("TwistCommand").fields.len(), 6);
        assert_eq!(by_name("JointJogCommand").fields.len(), 5);
    }

    #[test]
    fn status_size_and_tail_offsets_match_the_documented_table() {
        let l = by_name("LoopStatus");
        assert_eq!((l.type_name, l.size), ("dujd.LoopStatus.v5", 360));
        let wl = l.fields.iter().find(|f| f.name == "wake_lateness_ns").unwrap();
        assert_eq!((wl.offset, wl.kind.as_str()), (80, "u64[4]"));
        let errors: Vec<(&str, usize)> = l.fields[14..17].iter().map(|f| (f.name, f.offset)).collect();
        assert_eq!(
            errors,
            [("command_receive_errors", 152), ("setpoint_send_errors", 160), ("status_send_errors", 168)]
        );
        let offset = l.fields.iter().find(|f| f.name == "remote_clock_offset_ns").unwrap();
        assert_eq!((offset.offset, offset.kind.as_str()), (232, "i64"));
        let kind = l.fields.iter().find(|f| f.name == "command_kind").unwrap();
        assert_eq!((kind.offset, kind.size), (244, 4));
        let tail: Vec<(&str, usize, &str)> =
            l.fields[27..].iter().map(|f| (f.name, f.offset, f.kind.as_str())).collect();
        assert_eq!(tail[..2], [("tool_position_m", 248, "f64[3]"), ("tool_orientation_xyzw", 272, "f64[4]")]);
        // The teleop counters in place, by their own names, from 304 on.
        let teleop: Vec<(&str, usize, &str)> =
            TeleopCounters::NAMES.iter().enumerate().map(|(i, &n)| (n, 304 + 8 * i, "u64")).collect();
        assert_eq!(tail[2..], teleop[..]);
        assert_eq!(TeleopCounters::NAMES[0], "kind_refused_commands");
    }

    #[test]
    fn json_names_every_type_and_field() {
        let json = to_json(&describe());
        assert!(json.starts_with("[{\"type_name\":\"dujd.PoseCommand.v1\""));
        assert!(json.contains("{\"name\":\"position_m\",\"offset\":16,\"size\":24,\"kind\":\"f64[3]\"}"));
        assert!(json.contains(
            "\"type_name\":\"dujd.LoopStatus.v5\",\"rust_name\":\"LoopStatus\",\"size\":360,\"align\":8"
        ));
        assert!(json.contains("{\"name\":\"valid\",\"offset\":112,\"size\":4,\"kind\":\"u32\"}"));
        assert!(json.ends_with("]}]"));
        // Balanced brackets: a cheap well-formedness check without a JSON dependency.
        assert_eq!(json.matches('{').count(), json.matches('}').count());
        assert_eq!(json.matches('[').count(), json.matches(']').count());
    }

    #[test]
    fn payloads_are_listed_in_the_order_of_the_services() {
        let payloads: Vec<_> = describe().iter().map(|l| l.type_name).collect();
        let services: Vec<_> = qos::SERVICES.iter().map(|s| s.type_name).collect();
        assert_eq!(payloads, services);
    }

    #[test]
    fn json_strings_are_escaped() {
        let mut s = String::new();
        push_json_str(&mut s, "a\"b\\c\n");
        assert_eq!(s, "\"a\\\"b\\\\c\\u000a\"");
    }
}
