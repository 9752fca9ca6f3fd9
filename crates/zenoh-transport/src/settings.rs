//! A process's Zenoh session, from the transport flags.
//!
//! Every configuration this crate writes changes Zenoh's defaults so that
//! nothing leaves the endpoints the user named: multicast scouting off (no
//! datagram to 224.0.0.224:7446), no default `tcp/[::]:0` listener, the
//! listen and connect endpoints exactly the flags'. Gossip stays on, so
//! agents in peer mode learn each other's (configured) listen endpoints
//! through the coordinator and talk directly. Timestamping is off (the
//! clock is the coordinator's steps, not wall time).

use swarm_ipc::{TransportArgs, ZenohMode};

use crate::{RunKey, ZenohError};

/// One process's Zenoh session settings.
#[derive(Debug, Clone)]
pub struct Settings {
    /// Peer or client.
    pub mode: ZenohMode,
    /// Endpoints to listen on (a client listens on none).
    pub listen: Vec<String>,
    /// Endpoints to connect to.
    pub connect: Vec<String>,
    /// The run key (see [`crate::key`]).
    pub key: RunKey,
}

fn check_endpoints(flag: &'static str, values: &[String]) -> Result<(), ZenohError> {
    for v in values {
        let e: zenoh::config::EndPoint =
            v.parse()
                .map_err(|e: zenoh::Error| ZenohError::InvalidEndpoint {
                    flag,
                    value: v.clone(),
                    why: e.to_string(),
                })?;
        if e.protocol().as_str() != "tcp" {
            return Err(ZenohError::InvalidEndpoint {
                flag,
                value: v.clone(),
                why: "this build speaks TCP only (tcp/HOST:PORT)".into(),
            });
        }
    }
    Ok(())
}

impl Settings {
    /// From the command line; `default_mode` when `--zenoh-mode` is absent.
    /// `ZENOH_RUNTIME`, if set, is checked too ([`crate::runtime`]).
    pub fn from_args(a: &TransportArgs, default_mode: ZenohMode) -> Result<Settings, ZenohError> {
        crate::runtime::check_env()?;
        let key_file = a.zenoh_key_file.as_ref().ok_or_else(|| {
            ZenohError::InvalidSettings(
                "--zenoh-key-file is required with --transport zenoh (32 hex digits, the same file for every process of the run)"
                    .into(),
            )
        })?;
        let s = Settings {
            mode: a.zenoh_mode.unwrap_or(default_mode),
            listen: a.zenoh_listen.clone(),
            connect: a.zenoh_connect.clone(),
            key: RunKey::from_file(key_file)?,
        };
        s.check()?;
        Ok(s)
    }

    /// The endpoints parse; a client has somewhere to connect to and
    /// nothing to listen on; someone listens or connects.
    pub fn check(&self) -> Result<(), ZenohError> {
        check_endpoints("--zenoh-listen", &self.listen)?;
        check_endpoints("--zenoh-connect", &self.connect)?;
        match self.mode {
            ZenohMode::Client if self.connect.is_empty() => Err(ZenohError::InvalidSettings(
                "a client needs --zenoh-connect (the coordinator's or a router's endpoint)".into(),
            )),
            ZenohMode::Client if !self.listen.is_empty() => Err(ZenohError::InvalidSettings(
                "a client does not listen: drop --zenoh-listen or use --zenoh-mode peer".into(),
            )),
            ZenohMode::Peer if self.listen.is_empty() && self.connect.is_empty() => {
                Err(ZenohError::InvalidSettings(
                    "a peer needs --zenoh-listen or --zenoh-connect (multicast discovery is off)"
                        .into(),
                ))
            }
            _ => Ok(()),
        }
    }

    /// The Zenoh configuration of these settings.
    pub fn zenoh_config(&self) -> Result<zenoh::Config, ZenohError> {
        let mut c = zenoh::Config::default();
        let json = |v: &[String]| {
            format!(
                "[{}]",
                v.iter()
                    .map(|e| format!("\"{}\"", e.replace(['\\', '"'], "")))
                    .collect::<Vec<_>>()
                    .join(",")
            )
        };
        let set = |c: &mut zenoh::Config, k: &str, v: &str| {
            c.insert_json5(k, v)
                .map_err(|e| ZenohError::InvalidSettings(format!("{k} = {v}: {e}")))
        };
        set(&mut c, "mode", &format!("\"{}\"", self.mode.as_str()))?;
        set(&mut c, "listen/endpoints", &json(&self.listen))?;
        set(&mut c, "connect/endpoints", &json(&self.connect))?;
        set(&mut c, "scouting/multicast/enabled", "false")?;
        set(&mut c, "timestamping/enabled", "false")?;
        Ok(c)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn settings(mode: ZenohMode, listen: &[&str], connect: &[&str]) -> Settings {
        Settings {
            mode,
            listen: listen.iter().map(|s| s.to_string()).collect(),
            connect: connect.iter().map(|s| s.to_string()).collect(),
            key: RunKey::from_bytes([1; 16]),
        }
    }

    #[test]
    fn endpoints_are_checked_and_named() {
        let e = settings(ZenohMode::Peer, &["tcp/127.0.0.1:7447"], &["nonsense"])
            .check()
            .unwrap_err();
        assert!(
            e.to_string().contains("--zenoh-connect") && e.is_invalid_input(),
            "{e}"
        );
        let e = settings(ZenohMode::Peer, &["udp/127.0.0.1:7447"], &[])
            .check()
            .unwrap_err();
        assert!(e.to_string().contains("TCP only"), "{e}");
        assert!(settings(ZenohMode::Client, &[], &[]).check().is_err());
        assert!(settings(
            ZenohMode::Client,
            &["tcp/127.0.0.1:1"],
            &["tcp/127.0.0.1:2"]
        )
        .check()
        .is_err());
        assert!(settings(ZenohMode::Peer, &[], &[]).check().is_err());
        settings(ZenohMode::Client, &[], &["tcp/127.0.0.1:7447"])
            .check()
            .unwrap();
    }

    #[test]
    fn the_configuration_names_only_the_given_endpoints_and_no_multicast() {
        let c = settings(
            ZenohMode::Peer,
            &["tcp/127.0.0.1:7447"],
            &["tcp/10.0.0.1:7447"],
        )
        .zenoh_config()
        .unwrap();
        let text = format!("{c}");
        assert!(
            text.contains("127.0.0.1:7447") && text.contains("10.0.0.1:7447"),
            "{text}"
        );
        let v = |k: &str| c.get_json(k).unwrap();
        assert_eq!(v("scouting/multicast/enabled"), "false");
        assert_eq!(v("mode"), "\"peer\"");
        assert!(!text.contains("[::]"), "a default listener is left: {text}");
    }
}
