//! The work pool: a fixed number of worker threads behind a bounded queue.
//!
//! The pipeline is CPU-bound (hundreds of milliseconds of rayon work per image), so it must not
//! run on the async threads, or health checks and metrics would wait behind it. `spawn_blocking`
//! alone would not bound the work: its pool grows to hundreds of threads, so a burst of requests
//! would all compute at once, each slower, and memory would grow with the burst. Here at most
//! `workers` jobs run and at most `capacity` wait; a full queue is refused at once (the handler
//! answers 503 with `Retry-After`), which is what lets a client back off instead of timing out.
//!
//! A job whose caller has gone (the client disconnected, or its deadline passed while it waited)
//! is dropped when a worker takes it, without running. A panic in a job is caught here: the
//! caller gets [`PoolError::Panicked`] and the worker thread lives on.

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::sync::atomic::{AtomicI64, Ordering};
use std::sync::mpsc::{Receiver, SyncSender, TrySendError, sync_channel};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::Instant;

use tokio::sync::oneshot;

type Task = Box<dyn FnOnce() + Send + 'static>;

/// Why a job gave no result.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum PoolError {
    /// The queue was full.
    Busy,
    /// The deadline passed (waiting or running).
    Timeout,
    /// The job panicked; the panic's message.
    Panicked(String),
    /// The pool is shutting down.
    Closed,
}

/// Counters the metrics read.
#[derive(Debug, Default)]
pub struct PoolStats {
    /// Jobs waiting in the queue.
    pub queued: AtomicI64,
    /// Jobs running.
    pub running: AtomicI64,
}

/// Worker threads behind a bounded queue.
pub struct Pool {
    sender: Mutex<Option<SyncSender<Task>>>,
    workers: Mutex<Vec<JoinHandle<()>>>,
    stats: Arc<PoolStats>,
}

impl Pool {
    /// `workers` threads (at least 1) taking jobs from a queue of `capacity` (at least 1).
    pub fn new(workers: usize, capacity: usize) -> std::io::Result<Self> {
        let (tx, rx) = sync_channel::<Task>(capacity.max(1));
        let rx = Arc::new(Mutex::new(rx));
        let stats = Arc::new(PoolStats::default());
        let mut handles = Vec::new();
        for i in 0..workers.max(1) {
            let rx = Arc::clone(&rx);
            handles.push(
                std::thread::Builder::new().name(format!("grasp-worker-{i}")).spawn(move || work(&rx))?,
            );
        }
        Ok(Self { sender: Mutex::new(Some(tx)), workers: Mutex::new(handles), stats })
    }

    /// The queue and running counts.
    pub fn stats(&self) -> &PoolStats {
        &self.stats
    }

    /// Runs `f` on a worker, waiting at most until `deadline`. Refused with
    /// [`PoolError::Busy`] at once when the queue is full.
    pub async fn run<R, F>(&self, deadline: Instant, f: F) -> Result<R, PoolError>
    where
        R: Send + 'static,
        F: FnOnce() -> R + Send + 'static,
    {
        let (tx, rx) = oneshot::channel::<Result<R, PoolError>>();
        let stats = Arc::clone(&self.stats);
        let task: Task = Box::new(move || {
            stats.queued.fetch_sub(1, Ordering::Relaxed);
            // The caller has gone or cannot use the result any more: do not spend the CPU.
            if tx.is_closed() || Instant::now() >= deadline {
                return;
            }
            stats.running.fetch_add(1, Ordering::Relaxed);
            let result =
                catch_unwind(AssertUnwindSafe(f)).map_err(|p| PoolError::Panicked(panic_message(&*p)));
            stats.running.fetch_sub(1, Ordering::Relaxed);
            let _ = tx.send(result);
        });
        {
            let guard = self.sender.lock().unwrap_or_else(|e| e.into_inner());
            let Some(sender) = guard.as_ref() else { return Err(PoolError::Closed) };
            // Counted before sending so that a worker's decrement never precedes it.
            self.stats.queued.fetch_add(1, Ordering::Relaxed);
            match sender.try_send(task) {
                Ok(()) => {}
                Err(TrySendError::Full(_)) => {
                    self.stats.queued.fetch_sub(1, Ordering::Relaxed);
                    return Err(PoolError::Busy);
                }
                Err(TrySendError::Disconnected(_)) => {
                    self.stats.queued.fetch_sub(1, Ordering::Relaxed);
                    return Err(PoolError::Closed);
                }
            }
        }
        let deadline = tokio::time::Instant::from_std(deadline);
        match tokio::time::timeout_at(deadline, rx).await {
            Ok(Ok(result)) => result,
            // Dropped unrun: its deadline had passed when a worker took it.
            Ok(Err(_)) => Err(PoolError::Timeout),
            Err(_) => Err(PoolError::Timeout),
        }
    }

    /// Stops taking jobs, lets the workers finish the queued ones, and joins them.
    pub fn shutdown(&self) {
        drop(self.sender.lock().unwrap_or_else(|e| e.into_inner()).take());
        let handles = std::mem::take(&mut *self.workers.lock().unwrap_or_else(|e| e.into_inner()));
        for h in handles {
            let _ = h.join();
        }
    }
}

impl Drop for Pool {
    fn drop(&mut self) {
        self.shutdown();
    }
}

fn work(rx: &Mutex<Receiver<Task>>) {
    loop {
        // The lock is held only while waiting for the next job, not while running it.
        let task = match rx.lock() {
            Ok(r) => r.recv(),
            Err(poisoned) => poisoned.into_inner().recv(),
        };
        match task {
            Ok(task) => task(),
            Err(_) => return, // the pool was shut down and the queue is empty
        }
    }
}

/// The text of a panic payload (`panic!("...")` gives a `&str` or a `String`).
pub fn panic_message(p: &(dyn std::any::Any + Send)) -> String {
    if let Some(s) = p.downcast_ref::<&str>() {
        s.to_string()
    } else if let Some(s) = p.downcast_ref::<String>() {
        s.clone()
    } else {
        "a panic without a message".to_string()
    }
}

#[cfg(test)]
mod tests {
    use std::time::Duration;

    use super::*;

    fn runtime() -> tokio::runtime::Runtime {
        tokio::runtime::Builder::new_current_thread().enable_all().build().unwrap()
    }

    #[test]
    fn a_panicking_job_is_an_error_and_the_worker_lives_on() {
        let pool = Pool::new(1, 2).unwrap();
        let rt = runtime();
        let far = Instant::now() + Duration::from_secs(30);
        let r: Result<u32, _> = rt.block_on(pool.run(far, || panic!("boom in a job")));
        assert_eq!(r, Err(PoolError::Panicked("boom in a job".into())));
        assert_eq!(rt.block_on(pool.run(far, || 7)), Ok(7));
        assert_eq!(pool.stats().running.load(Ordering::Relaxed), 0);
        assert_eq!(pool.stats().queued.load(Ordering::Relaxed), 0);
    }

    #[test]
    fn a_full_queue_is_refused_at_once_and_slow_jobs_time_out() {
        let pool = Arc::new(Pool::new(1, 1).unwrap());
        let rt = tokio::runtime::Builder::new_multi_thread().worker_threads(2).enable_all().build().unwrap();
        let far = Instant::now() + Duration::from_secs(30);
        let (release, gate) = std::sync::mpsc::channel::<()>();
        let gate = Mutex::new(gate);
        // One job runs (blocked on the gate), one waits in the queue: the third is refused.
        let p = Arc::clone(&pool);
        let running = rt.spawn(async move {
            p.run(far, move || {
                let _ = gate.lock().unwrap().recv();
                1
            })
            .await
        });
        while pool.stats().running.load(Ordering::Relaxed) == 0 {
            std::thread::sleep(Duration::from_millis(5));
        }
        let p = Arc::clone(&pool);
        let queued = rt.spawn(async move { p.run(far, || 2).await });
        while pool.stats().queued.load(Ordering::Relaxed) == 0 {
            std::thread::sleep(Duration::from_millis(5));
        }
        assert_eq!(rt.block_on(pool.run(far, || 3)), Err(PoolError::Busy));
        release.send(()).unwrap();
        assert_eq!(rt.block_on(running).unwrap(), Ok(1));
        assert_eq!(rt.block_on(queued).unwrap(), Ok(2));
        let soon = Instant::now() + Duration::from_millis(50);
        let slow = rt.block_on(pool.run(soon, || std::thread::sleep(Duration::from_millis(300))));
        assert_eq!(slow, Err(PoolError::Timeout));
    }
}
