//! CPU priorities of the threads that plan. Workers run at nice [`WORKER_NICE`], below the async
//! threads that answer probes and small requests. While another tenant was active lately (the
//! reserve's window), a job of a tenant that already has another job running (counted across
//! the replicas on Redis) runs at nice [`EXTRA_JOB_NICE`] on a thread of its own: where jobs
//! contend for the cores, each tenant's first job gets most of them, so one tenant's flood slows
//! another tenant's plan little; on idle cores the nice value changes nothing, and a tenant
//! alone keeps every job at the worker's priority. Linux lets an unprivileged thread raise its nice value but never lower it again,
//! hence the thread of its own for the lower one. Linux with glibc only; a no-op elsewhere.

/// The nice value of the planning workers and the blocking threads that parse and validate.
pub const WORKER_NICE: i32 = 10;
/// The nice value of a job whose tenant has another job running.
pub const EXTRA_JOB_NICE: i32 = 19;

/// Sets the calling thread's nice value (only ever raised: see the module's note).
pub fn set_thread_nice(nice: i32) {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    {
        unsafe extern "C" {
            fn gettid() -> i32;
            fn setpriority(which: i32, who: u32, prio: i32) -> i32;
        }
        const PRIO_PROCESS: i32 = 0;
        // SAFETY: both only read or set the calling thread's scheduling priority.
        unsafe {
            let tid = gettid();
            if tid > 0 {
                setpriority(PRIO_PROCESS, tid as u32, nice);
            }
        }
    }
    #[cfg(not(all(target_os = "linux", target_env = "gnu")))]
    let _ = nice;
}

/// Lowers the calling thread's CPU priority to [`WORKER_NICE`]. Planning workers and the
/// blocking threads that parse, validate and format call it, so the async threads that answer
/// probes and small requests win the cores whenever they have work.
pub fn lower_thread_priority() {
    set_thread_nice(WORKER_NICE);
}

/// Runs `f` as the job of a tenant with `running` jobs running, this one included: at once on
/// this thread for its first, else on a scoped thread at [`EXTRA_JOB_NICE`] (here, at the
/// worker's priority, if no thread can be had). A panic in `f` goes on to the caller.
pub fn run_at_share<R: Send>(running: usize, f: impl FnOnce() -> R + Send) -> R {
    if running <= 1 {
        return f();
    }
    let mut job = Some(f);
    let ran = std::thread::scope(|s| {
        let spawned = std::thread::Builder::new()
            .name("quayplan-extra-job".into())
            .spawn_scoped(s, || {
                set_thread_nice(EXTRA_JOB_NICE);
                job.take().map(|f| f())
            });
        spawned.ok().map(|h| h.join())
    });
    match ran {
        Some(Ok(Some(r))) => r,
        Some(Err(panic)) => std::panic::resume_unwind(panic),
        // Not spawned: the job is still here.
        _ => match job.take() {
            Some(f) => f(),
            None => unreachable!("a job that ran answers"),
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The calling thread's nice value, from /proc.
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    fn nice_now() -> i32 {
        let stat = std::fs::read_to_string("/proc/thread-self/stat").unwrap();
        // Fields after the command's closing parenthesis; nice is the 19th field of the line.
        let rest = &stat[stat.rfind(')').unwrap() + 2..];
        rest.split(' ').nth(16).unwrap().parse().unwrap()
    }

    #[test]
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    fn a_tenants_extra_job_runs_at_the_lowest_priority_and_its_first_does_not() {
        std::thread::spawn(|| {
            lower_thread_priority();
            assert_eq!(run_at_share(1, nice_now), WORKER_NICE);
            assert_eq!(run_at_share(2, nice_now), EXTRA_JOB_NICE);
            assert_eq!(nice_now(), WORKER_NICE, "the worker's own priority is kept");
            let caught = std::panic::catch_unwind(|| run_at_share(3, || panic!("boom")));
            assert!(caught.is_err(), "a panic reaches the caller");
        })
        .join()
        .unwrap();
    }
}
