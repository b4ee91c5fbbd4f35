//! One accounted memory budget for everything large on the request path: request bodies while they
//! are read, the parse, job inputs (scenes, meshes and their collision worlds, queued or running) and
//! heavy responses in flight (big job views, plots, streamed CSV). Each borrows bytes with an RAII
//! [`Permit`] and gives them back when the permit drops, so a refused or cancelled request, a
//! finished job or a closed download cannot leak budget.
//!
//! When a permit cannot be had the request is refused at once (admission control): 503 with
//! `Retry-After` for transient request memory, 429 for job inputs (the queue is full in bytes), and
//! 413 for a single request that could never fit. Nothing waits for memory, so nothing can pile up.
//! [`Limits::derive`] splits the process's memory bound into the budget and the rest; the split
//! and where the factors below come from: docs/service.md.

use std::sync::Arc;
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};

const MIB: usize = 1024 * 1024;

/// The memory bound the README states (the deployment's limit).
pub const DEFAULT_MEMORY_LIMIT_BYTES: usize = 512 * MIB;
/// Process baseline kept out of every budget.
pub const BASE_BYTES: usize = 64 * MIB;
/// Working memory of one running job beyond its accounted input.
pub const PER_WORKER_BYTES: usize = 24 * MIB;
/// The smallest budget [`Limits::derive`] hands out.
pub const MIN_BUDGET_BYTES: usize = 32 * MIB;

/// Bytes the typed parse of a body may take at its peak, per body byte: the body itself, serde's
/// buffered `Content` of an internally tagged obstacle (a mesh's numbers, about 5 times their
/// text), the typed values and the doubling of growing vectors (docs/service.md).
pub const PARSE_FACTOR: usize = 8;
/// A job input's bytes per byte of its scene's meshes, at the peak of its validation: the request's
/// copy, the prepared scene, the job's shared copy, the collision world (parry's triangle mesh with
/// its BVH) and the validation's scratch (docs/service.md).
pub const MESH_INPUT_FACTOR: usize = 20;
/// Each further run of a comparison (one per method) holds its own scene copy and world.
pub const MESH_RUN_FACTOR: usize = 8;
/// Scene copies (with their collision worlds) a mission's input is counted for in the memory
/// budget: its own, and two sorties planned at the same time.
pub const MISSION_RUNS: usize = 3;
/// A job input's fixed part (the prepared request, the default scene's world).
pub const JOB_INPUT_FIXED_BYTES: usize = 2 * MIB;
/// Rendering a job view as JSON, per estimated byte of the result it holds.
pub const RESPONSE_FACTOR: usize = 3;
/// What one plot render may hold (SVG text and its intermediates).
pub const PLOT_BYTES: usize = 16 * MIB;
/// What one streamed CSV download holds: its sampler and a few chunks in flight.
pub const CSV_STREAM_BYTES: usize = 2 * MIB;

/// How the stated bound is split (docs/service.md).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Limits {
    pub memory_limit_bytes: usize,
    pub base_bytes: usize,
    pub max_retained_bytes: usize,
    pub worker_bytes: usize,
    pub budget_bytes: usize,
}

impl Limits {
    /// Splits `memory_limit_bytes` for `workers` workers.
    pub fn derive(memory_limit_bytes: usize, workers: usize) -> Limits {
        let retained = memory_limit_bytes / 4;
        let worker_bytes = workers.max(1) * PER_WORKER_BYTES;
        let budget = memory_limit_bytes
            .saturating_sub(BASE_BYTES + retained + worker_bytes)
            .max(MIN_BUDGET_BYTES);
        Limits {
            memory_limit_bytes,
            base_bytes: BASE_BYTES,
            max_retained_bytes: retained,
            worker_bytes,
            budget_bytes: budget,
        }
    }
}

/// Why a permit was refused.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Spent {
    pub wanted: usize,
    pub available: usize,
    /// The request wants more than the whole budget: waiting will not help.
    pub never: bool,
}

/// The shared budget.
#[derive(Debug)]
pub struct Budget {
    limit: usize,
    used: AtomicUsize,
    peak: AtomicUsize,
    refused: AtomicU64,
}

/// Bytes borrowed from a [`Budget`], returned on drop.
#[derive(Debug)]
pub struct Permit {
    budget: Arc<Budget>,
    bytes: usize,
}

impl Budget {
    pub fn new(limit_bytes: usize) -> Arc<Budget> {
        Arc::new(Budget {
            limit: limit_bytes,
            used: AtomicUsize::new(0),
            peak: AtomicUsize::new(0),
            refused: AtomicU64::new(0),
        })
    }

    pub fn limit(&self) -> usize {
        self.limit
    }

    /// Bytes lent out now.
    pub fn used(&self) -> usize {
        self.used.load(Ordering::SeqCst)
    }

    /// The most ever lent out at once.
    pub fn peak(&self) -> usize {
        self.peak.load(Ordering::SeqCst)
    }

    /// Permits refused so far.
    pub fn refused(&self) -> u64 {
        self.refused.load(Ordering::Relaxed)
    }

    /// The budget's series in the Prometheus text format.
    pub fn render_prometheus(&self, o: &mut String) {
        use std::fmt::Write;
        let _ = writeln!(
            o,
            "# HELP quayplan_memory_budget_bytes The in-flight memory budget: limit, lent out now, most ever lent."
        );
        let _ = writeln!(o, "# TYPE quayplan_memory_budget_bytes gauge");
        for (state, v) in [
            ("limit", self.limit()),
            ("used", self.used()),
            ("peak", self.peak()),
        ] {
            let _ = writeln!(o, "quayplan_memory_budget_bytes{{state=\"{state}\"}} {v}");
        }
        let _ = writeln!(
            o,
            "# HELP quayplan_memory_budget_refused_total Permits refused (answered 413, 429 or 503)."
        );
        let _ = writeln!(o, "# TYPE quayplan_memory_budget_refused_total counter");
        let _ = writeln!(o, "quayplan_memory_budget_refused_total {}", self.refused());
    }

    fn take(&self, bytes: usize) -> Result<(), Spent> {
        let mut cur = self.used.load(Ordering::SeqCst);
        loop {
            let next = cur.saturating_add(bytes);
            if next > self.limit {
                self.refused.fetch_add(1, Ordering::Relaxed);
                return Err(Spent {
                    wanted: bytes,
                    available: self.limit.saturating_sub(cur),
                    never: bytes > self.limit,
                });
            }
            match self
                .used
                .compare_exchange_weak(cur, next, Ordering::SeqCst, Ordering::SeqCst)
            {
                Ok(_) => {
                    self.peak.fetch_max(next, Ordering::SeqCst);
                    return Ok(());
                }
                Err(now) => cur = now,
            }
        }
    }

    fn give(&self, bytes: usize) {
        self.used.fetch_sub(bytes, Ordering::SeqCst);
    }

    /// Borrows `bytes`, or refuses at once.
    pub fn try_acquire(self: &Arc<Self>, bytes: usize) -> Result<Permit, Spent> {
        self.take(bytes)?;
        Ok(Permit {
            budget: self.clone(),
            bytes,
        })
    }
}

impl Permit {
    pub fn bytes(&self) -> usize {
        self.bytes
    }

    /// Borrows `extra` more bytes on the same permit.
    pub fn grow(&mut self, extra: usize) -> Result<(), Spent> {
        self.budget.take(extra)?;
        self.bytes += extra;
        Ok(())
    }

    /// Sets the permit to `bytes`: shrinking always succeeds, growing may be refused (and then the
    /// permit keeps what it had).
    pub fn resize(&mut self, bytes: usize) -> Result<(), Spent> {
        if bytes >= self.bytes {
            self.grow(bytes - self.bytes)
        } else {
            self.budget.give(self.bytes - bytes);
            self.bytes = bytes;
            Ok(())
        }
    }
}

impl Drop for Permit {
    fn drop(&mut self) {
        self.budget.give(self.bytes);
    }
}

/// Makes freed memory go back to the kernel instead of staying resident (glibc only; a no-op
/// elsewhere). Called once at start, before any thread. Two settings:
/// - at most two malloc arenas: by default glibc keeps up to eight per core, one per thread that
///   contends, and each keeps the high-water mark of the requests its thread parsed;
/// - a fixed mmap threshold of 256 KiB: large buffers (bodies, meshes, CSV pieces, result text)
///   are mapped and unmapped, not carved from an arena (the default threshold grows to 32 MiB
///   after the first large free, and then they stay resident).
pub fn tune_allocator() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    {
        unsafe extern "C" {
            fn mallopt(param: i32, value: i32) -> i32;
        }
        const M_MMAP_THRESHOLD: i32 = -3;
        const M_ARENA_MAX: i32 = -8;
        // SAFETY: mallopt only adjusts glibc's allocator parameters; it is called before the
        // runtime and the workers start.
        unsafe {
            mallopt(M_ARENA_MAX, 2);
            mallopt(M_MMAP_THRESHOLD, 256 * 1024);
        }
    }
}

/// The bytes a scene's meshes and points hold (the part that scales with the request).
pub fn scene_bytes(scene: &crate::scene::Scene) -> usize {
    obstacle_bytes(&scene.obstacles) + scene.vulnerable_points.len() * 64
}

/// The bytes a scene's obstacles hold: each obstacle, plus a mesh's vertices and triangles.
pub fn obstacle_bytes(obstacles: &[crate::scene::Obstacle]) -> usize {
    use crate::scene::Obstacle;
    obstacles
        .iter()
        .map(|o| {
            std::mem::size_of::<Obstacle>()
                + match o {
                    Obstacle::Mesh {
                        vertices,
                        triangles,
                        ..
                    } => vertices.len() * 24 + triangles.len() * 12,
                    _ => 0,
                }
        })
        .sum::<usize>()
}

/// What a job with this (optional, inline) scene holds while it is queued or running.
pub fn job_input_bytes(scene: Option<&crate::scene::Scene>, runs: usize) -> usize {
    JOB_INPUT_FIXED_BYTES
        + scene.map_or(0, |s| {
            scene_bytes(s)
                .saturating_mul(MESH_INPUT_FACTOR + MESH_RUN_FACTOR * runs.saturating_sub(1))
        })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn permits_return_their_bytes_when_dropped() {
        let b = Budget::new(1000);
        let p = b.try_acquire(600).unwrap();
        assert_eq!(b.used(), 600);
        let e = b.try_acquire(500).unwrap_err();
        assert_eq!(
            e,
            Spent {
                wanted: 500,
                available: 400,
                never: false
            }
        );
        drop(p);
        assert_eq!(b.used(), 0);
        let q = b.try_acquire(1000).unwrap();
        assert_eq!(b.peak(), 1000);
        drop(q);
        assert!(b.try_acquire(1001).unwrap_err().never);
        assert_eq!(b.refused(), 2);
        assert_eq!(b.used(), 0);
    }

    #[test]
    fn grow_and_resize_keep_the_count_exact() {
        let b = Budget::new(100);
        let mut p = b.try_acquire(10).unwrap();
        p.grow(50).unwrap();
        assert_eq!((p.bytes(), b.used()), (60, 60));
        // A refused growth leaves the permit as it was.
        assert!(p.resize(101).is_err());
        assert_eq!((p.bytes(), b.used()), (60, 60));
        p.resize(5).unwrap();
        assert_eq!((p.bytes(), b.used()), (5, 5));
        let other = b.try_acquire(95).unwrap();
        assert!(p.grow(1).is_err());
        drop(other);
        drop(p);
        assert_eq!(b.used(), 0);
    }

    #[test]
    fn concurrent_borrowers_never_exceed_the_limit() {
        let b = Budget::new(10_000);
        let handles: Vec<_> = (0..8)
            .map(|_| {
                let b = b.clone();
                std::thread::spawn(move || {
                    for i in 0..2_000 {
                        if let Ok(p) = b.try_acquire(1 + i % 3_000) {
                            assert!(b.used() <= b.limit());
                            drop(p);
                        }
                    }
                })
            })
            .collect();
        for h in handles {
            h.join().unwrap();
        }
        assert_eq!(b.used(), 0);
        assert!(b.peak() <= 10_000);
    }

    #[test]
    fn the_default_bound_splits_as_documented() {
        let l = Limits::derive(DEFAULT_MEMORY_LIMIT_BYTES, 2);
        assert_eq!(l.max_retained_bytes, 128 * MIB);
        assert_eq!(l.worker_bytes, 48 * MIB);
        assert_eq!(l.budget_bytes, 272 * MIB);
        assert_eq!(
            l.base_bytes + l.max_retained_bytes + l.worker_bytes + l.budget_bytes,
            DEFAULT_MEMORY_LIMIT_BYTES
        );
        // Too many workers for the bound: the budget keeps its floor.
        assert_eq!(
            Limits::derive(DEFAULT_MEMORY_LIMIT_BYTES, 64).budget_bytes,
            MIN_BUDGET_BYTES
        );
    }
}
