//! The iceoryx2 config shipped for the tunnel (`config/tunnel/config/iceoryx2.toml`) gives the
//! tunnel's mirrors exactly dujd's remote QoS: its `[defaults.publish-subscribe]` section is
//! `messages::qos::remote_defaults_toml()`, and it sets no prefix (the daemon's default).

#[test]
fn the_tunnels_iceoryx2_defaults_are_the_remote_qos() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../config/tunnel/config/iceoryx2.toml");
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{path}: {e}"));
    let settings: String = text
        .lines()
        .filter(|l| !l.trim_start().starts_with('#') && !l.trim().is_empty())
        .map(|l| format!("{l}\n"))
        .collect();
    assert_eq!(
        settings,
        messages::qos::remote_defaults_toml(),
        "{path} must hold exactly the remote defaults (messages::qos::remote_defaults_toml)"
    );
    assert!(!settings.contains("[global]"), "{path}: the tunnel must keep the daemon's iceoryx2 prefix");
}
