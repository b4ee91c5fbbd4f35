//! Jobs on Redis 7 (or Valkey): any replica answers for any job, a dead replica's jobs run
//! elsewhere. The queue is a Stream with a consumer group whose entries are bound to the jobs
//! of the tenants in turn when claimed, each result a record written once with a TTL, progress
//! and cancellation go over pub/sub.
//!
//! How it works (keys, the final record, the `?wait` path, direct runs, polls):
//! docs/redis-store.md.

mod cache;
mod config;
mod conn;
mod direct;
mod durability;
mod events;
mod fetch;
mod finish;
mod health;
mod job_store;
mod keys;
mod metrics;
mod progress;
mod record;
mod reply;
#[cfg(test)]
mod scratch;
mod scripts;
mod slots;
mod store;
mod submit;
mod tenants;
mod timing;
mod turns;
mod withdraw;
mod work;
mod worker;

pub use config::{MAX_ATTEMPTS, PROGRESS_EVERY, RedisConfig};
pub use store::RedisStore;
pub use worker::worker_lost_problem;
