//! Which addresses other machines can reach: the test behind garla's protected mode, where a
//! process refuses to put a run's zenoh session or its `/metrics` on the network in plain
//! text unless told `--insecure` (or `--insecure-metrics`), as Redis's protected mode does.

use std::net::{IpAddr, ToSocketAddrs};

/// Whether `host` (a name, an IPv4 address or an IPv6 address with or without brackets)
/// reaches this machine only: a loopback address, `localhost`, or a name every address of
/// which is loopback. A name that does not resolve counts as reachable from elsewhere (the
/// safe answer: the process that uses it fails on its own if it cannot resolve it either).
pub fn is_loopback_host(host: &str) -> bool {
    let bare = host
        .strip_prefix('[')
        .and_then(|h| h.strip_suffix(']'))
        .unwrap_or(host);
    if let Ok(ip) = bare.parse::<IpAddr>() {
        return ip.is_loopback();
    }
    if bare.eq_ignore_ascii_case("localhost") {
        return true;
    }
    match (bare, 0).to_socket_addrs() {
        Ok(addresses) => {
            let addresses: Vec<_> = addresses.collect();
            !addresses.is_empty() && addresses.iter().all(|a| a.ip().is_loopback())
        }
        Err(_) => false,
    }
}

/// Whether `address` (`HOST:PORT`, `[V6]:PORT`) is reachable from this machine only.
pub fn is_loopback_address(address: &str) -> bool {
    match address.rsplit_once(':') {
        Some((host, _port)) => is_loopback_host(host),
        None => is_loopback_host(address),
    }
}

/// Whether the zenoh `endpoint` (`LINK/ADDRESS[?METADATA][#CONFIG]`) is reachable from other
/// machines: a network link (tcp, udp, tls, quic, ws...) on an address that is not loopback.
/// A Unix socket or a shared-memory link is local; an endpoint without a `/` is left to
/// zenoh, which refuses it.
pub fn is_network_endpoint(endpoint: &str) -> bool {
    let Some((link, rest)) = endpoint.split_once('/') else {
        return false;
    };
    if link.starts_with("unixsock") || link == "unixpipe" || link == "vsock" {
        return false;
    }
    let address = rest.split(['?', '#']).next().unwrap_or(rest);
    !is_loopback_address(address)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn loopback_addresses_and_names_are_local() {
        for host in [
            "127.0.0.1",
            "127.0.1.1",
            "::1",
            "[::1]",
            "localhost",
            "LOCALHOST",
        ] {
            assert!(is_loopback_host(host), "{host}");
        }
        for host in [
            "0.0.0.0",
            "::",
            "[::]",
            "10.0.0.1",
            "192.168.1.20",
            "2001:db8::1",
        ] {
            assert!(!is_loopback_host(host), "{host}");
        }
        // A name that does not resolve is treated as reachable from elsewhere.
        assert!(!is_loopback_host("no-such-host.invalid"));
    }

    #[test]
    fn endpoints_are_classified_by_their_address_not_their_link() {
        for endpoint in [
            "tcp/0.0.0.0:7447",
            "tcp/learner.invalid:7447",
            "tls/10.0.0.1:7447",
            "udp/[::]:7447",
            "quic/192.168.0.2:7447#iface=eth0",
        ] {
            assert!(is_network_endpoint(endpoint), "{endpoint}");
        }
        for endpoint in [
            "tcp/127.0.0.1:7447",
            "tcp/localhost:7447",
            "tcp/[::1]:7447",
            "tls/127.0.0.1:7447?prio=1",
            "unixsock-stream//tmp/garla.sock",
            "not-an-endpoint",
        ] {
            assert!(!is_network_endpoint(endpoint), "{endpoint}");
        }
        assert!(is_loopback_address("127.0.0.1:9100"));
        assert!(!is_loopback_address("0.0.0.0:9100"));
        assert!(!is_loopback_address("[::]:9100"));
        assert!(is_loopback_address("[::1]:9100"));
    }
}
