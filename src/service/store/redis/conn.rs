//! The store's two kinds of connection: the shared async connection manager of the handlers and
//! background tasks, and each worker thread's own blocking connection.

use super::config::BLOCK_MS;
use redis::Client;
use redis::aio::{ConnectionManager, ConnectionManagerConfig};
use std::time::Duration;

/// A connection manager that connects lazily and re-connects with backoff.
pub fn manager(
    client: &Client,
    response_timeout: Duration,
) -> redis::RedisResult<ConnectionManager> {
    let cfg = ConnectionManagerConfig::new()
        .set_connection_timeout(Some(Duration::from_millis(500)))
        .set_response_timeout(Some(response_timeout))
        .set_number_of_retries(2)
        .set_min_delay(Duration::from_millis(50))
        .set_max_delay(Duration::from_secs(2));
    ConnectionManager::new_lazy_with_config(client.clone(), cfg)
}

/// A worker's own blocking connection (no hop through the async runtime), made on first use and
/// made again after an error.
pub struct BlockingConn {
    client: Client,
    conn: Option<redis::Connection>,
}

impl BlockingConn {
    pub fn new(client: &Client) -> BlockingConn {
        BlockingConn {
            client: client.clone(),
            conn: None,
        }
    }

    /// Runs `f` on the connection, connecting first if needed; a broken connection is dropped
    /// so that the next call makes a new one.
    pub fn call<T>(
        &mut self,
        f: impl FnOnce(&mut redis::Connection) -> redis::RedisResult<T>,
    ) -> redis::RedisResult<T> {
        let conn = match &mut self.conn {
            Some(c) => c,
            None => {
                let c = self
                    .client
                    .get_connection_with_timeout(Duration::from_millis(500))?;
                // Longer than a blocking read of the queue.
                c.set_read_timeout(Some(
                    Duration::from_millis(BLOCK_MS) + Duration::from_secs(2),
                ))?;
                c.set_write_timeout(Some(Duration::from_secs(2)))?;
                self.conn.insert(c)
            }
        };
        let r = f(conn);
        if let Err(e) = &r
            && (e.is_io_error()
                || e.is_timeout()
                || e.is_connection_dropped()
                || e.is_unrecoverable_error())
        {
            self.conn = None;
        }
        r
    }
}
