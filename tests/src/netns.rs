//! Hosts of a private network on one machine, for the multi-host test: each host a
//! network namespace with one interface, all wired by veth pairs to a bridge in a switch
//! namespace of their own. The addresses exist only inside these namespaces; the
//! machine's own namespace gains neither an interface nor a route, so no packet of the
//! test can leave them. Everything is removed when the `Network` is dropped.

use std::path::Path;
use std::process::Command;

/// The subnet the hosts share; host `i` (from 0) has `.{i + 1}`. A private range: it
/// exists only inside the test's namespaces, so it can collide with nothing.
const SUBNET: &str = "10.231.7";

/// Why namespaces cannot be made here, if they cannot: they need root and `ip`.
pub fn unavailable() -> Option<String> {
    let status = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    let root = status
        .lines()
        .find_map(|line| line.strip_prefix("Uid:"))
        .and_then(|ids| ids.split_whitespace().nth(1))
        .is_some_and(|effective| effective == "0");
    if !root {
        return Some("not running as root (network namespaces need it)".into());
    }
    let has_ip = std::env::var_os("PATH").is_some_and(|path| {
        std::env::split_paths(&path).any(|dir| Path::new(&dir).join("ip").is_file())
    });
    if !has_ip {
        return Some("no `ip` command (iproute2) on PATH".into());
    }
    None
}

pub struct Network {
    switch: String,
    hosts: Vec<String>,
}

impl Network {
    /// Namespaces named after this process and `hosts`, up and wired to the switch.
    pub fn create(hosts: &[&str]) -> Network {
        let prefix = format!("eant{}", std::process::id());
        let mut network = Network {
            switch: format!("{prefix}-switch"),
            hosts: Vec::new(),
        };
        ip(&["netns", "add", &network.switch]);
        ip(&[
            "-n",
            &network.switch,
            "link",
            "add",
            "br0",
            "type",
            "bridge",
        ]);
        ip(&["-n", &network.switch, "link", "set", "br0", "up"]);
        for (index, host) in hosts.iter().enumerate() {
            let namespace = format!("{prefix}-{host}");
            ip(&["netns", "add", &namespace]);
            network.hosts.push(namespace.clone());
            // The pair is made inside the namespaces: the switch's end, the host's eth0.
            let port = format!("port{index}");
            let switch = network.switch.as_str();
            ip(&[
                "-n", switch, "link", "add", &port, "type", "veth", "peer", "name", "eth0",
                "netns", &namespace,
            ]);
            ip(&["-n", switch, "link", "set", &port, "master", "br0", "up"]);
            let address = format!("{SUBNET}.{}/24", index + 1);
            ip(&["-n", &namespace, "addr", "add", &address, "dev", "eth0"]);
            ip(&["-n", &namespace, "link", "set", "eth0", "up"]);
            ip(&["-n", &namespace, "link", "set", "lo", "up"]);
        }
        network
    }

    /// The address of the `index`th host given to `create`.
    pub fn address(&self, index: usize) -> String {
        assert!(index < self.hosts.len(), "no host {index}");
        format!("{SUBNET}.{}", index + 1)
    }

    /// `program` to be run inside the `index`th host.
    pub fn command(&self, index: usize, program: &Path) -> Command {
        let mut command = Command::new("ip");
        command
            .args(["netns", "exec", &self.hosts[index]])
            .arg(program);
        command
    }

    /// The `index`th host's view of its addresses, `ip -brief addr` as text.
    pub fn addresses_seen_by(&self, index: usize) -> String {
        let out = Command::new("ip")
            .args(["-n", &self.hosts[index], "-brief", "addr"])
            .output()
            .expect("ip runs");
        String::from_utf8_lossy(&out.stdout).into_owned()
    }
}

impl Drop for Network {
    /// Deleting a namespace deletes its interfaces, and with them the veth pairs.
    fn drop(&mut self) {
        for namespace in self.hosts.iter().chain(std::iter::once(&self.switch)) {
            let _ = Command::new("ip")
                .args(["netns", "del", namespace])
                .status();
        }
    }
}

fn ip(args: &[&str]) {
    let out = Command::new("ip").args(args).output().expect("ip runs");
    assert!(
        out.status.success(),
        "ip {}: {}",
        args.join(" "),
        String::from_utf8_lossy(&out.stderr)
    );
}
