//! A scratch redis-server for the script tests of this folder.

use std::time::Duration;

/// Stops its redis-server when the test ends, failed or not.
pub struct Server(std::process::Child);
impl Drop for Server {
    fn drop(&mut self) {
        self.0.kill().ok();
        self.0.wait().ok();
    }
}

/// A redis-server of its own on a free port (no persistence), or None when none is
/// installed outside CI (the integration tests in `tests/redis_store.rs` say so loudly).
pub fn scratch_redis() -> Option<(Server, redis::Client)> {
    let ci = std::env::var("CI").is_ok_and(|v| !v.is_empty() && v != "0" && v != "false");
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .ok()?
        .local_addr()
        .ok()?
        .port();
    let child = std::process::Command::new("redis-server")
        .args([
            "--port",
            &port.to_string(),
            "--save",
            "",
            "--appendonly",
            "no",
        ])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn();
    let server = match child {
        Ok(c) => Server(c),
        Err(e) if !ci => {
            eprintln!("redis-server not started ({e}): the script tests did not run");
            return None;
        }
        Err(e) => panic!("CI must have redis-server: {e}"),
    };
    let client = redis::Client::open(format!("redis://127.0.0.1:{port}")).unwrap();
    for _ in 0..100 {
        if let Ok(mut c) = client.get_connection()
            && redis::cmd("PING").query::<String>(&mut c).is_ok()
        {
            return Some((server, client));
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    panic!("redis-server on port {port} did not answer");
}

/// The workers' consumer group on `keys`' stream (made with the stream), as a replica makes it.
pub fn create_group(c: &mut redis::Connection, keys: &super::keys::Keys) {
    redis::cmd("XGROUP")
        .arg("CREATE")
        .arg(&keys.queue)
        .arg(super::keys::GROUP)
        .arg("0")
        .arg("MKSTREAM")
        .query::<()>(c)
        .unwrap();
}
