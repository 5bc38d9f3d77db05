//! The async front of the recorder: one writer thread, a bounded queue, an answer per job.

use std::path::PathBuf;
use std::sync::{Mutex, PoisonError};
use std::thread::JoinHandle;

use playsafe_dataset::{Episode, SourceKind};
use tokio::sync::{mpsc, oneshot};

use super::{Finished, Recorded, RecorderConfig, Recordings};

/// What [`Recorder::record`] answers once [`Recorder::finish`] has been called.
const FINISHED: &str = "the recorder has finished";

/// A job for the writer thread.
enum Job {
    /// Record an episode and answer with the result.
    Record {
        kind: SourceKind,
        /// Boxed: the queue's slots stay small.
        episode: Box<Episode>,
        reply: oneshot::Sender<Result<Recorded, String>>,
    },
    /// Finish every file, answer with the list and stop.
    Finish {
        reply: oneshot::Sender<(Vec<PathBuf>, Vec<Finished>)>,
    },
}

/// The recorder the server uses (the module's docs): ONE writer thread (a `std::thread`, so
/// the disk is never waited for on a tokio worker) owning a [`Recordings`], fed through a
/// bounded queue of [`RecorderConfig::queue`] jobs; [`Recorder::record`] waits for a free
/// slot (back-pressure), then for its episode to be written.
///
/// Episodes are written in the order their jobs enter the queue. Dropped without
/// [`Recorder::finish`], the queue closes and the drop waits (blocking) for the thread to
/// write every queued episode and finish the files.
pub struct Recorder {
    /// `None` once finishing has begun.
    jobs: Mutex<Option<mpsc::Sender<Job>>>,
    /// What the first [`Recorder::finish`] returned, and the finished files' hashes.
    finished: Mutex<Option<(Vec<PathBuf>, Vec<Finished>)>>,
    thread: Option<JoinHandle<()>>,
}

impl Recorder {
    /// Starts the writer thread; nothing is created on disk until the first episode.
    pub fn start(config: RecorderConfig) -> Self {
        let (tx, rx) = mpsc::channel(config.queue.max(1));
        let recordings = Recordings::new(config);
        let thread = std::thread::Builder::new()
            .name("playsafe-recorder".into())
            .spawn(move || writer_thread(recordings, rx))
            .expect("cannot start the recorder's thread");
        Recorder {
            jobs: Mutex::new(Some(tx)),
            finished: Mutex::new(None),
            thread: Some(thread),
        }
    }

    /// Records `episode` of source `kind` (see [`Recordings::record`]): waits for a free queue
    /// slot, then for the writer thread to write and flush it; the episode is readable from
    /// [`Recorded::path`] when this returns. After [`Recorder::finish`]: the error
    /// `the recorder has finished`.
    pub async fn record(&self, kind: SourceKind, episode: Episode) -> Result<Recorded, String> {
        let Some(tx) = self.sender() else {
            return Err(FINISHED.into());
        };
        let (reply, answer) = oneshot::channel();
        let job = Job::Record {
            kind,
            episode: Box::new(episode),
            reply,
        };
        if tx.send(job).await.is_ok() {
            if let Ok(result) = answer.await {
                return result;
            }
        }
        // Refused or dropped unanswered: the thread finished before reaching the job, or
        // stopped.
        Err(self.gone())
    }

    /// Why a job went unanswered.
    fn gone(&self) -> String {
        let finishing = self
            .jobs
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .is_none();
        if finishing {
            FINISHED.into()
        } else {
            "the recorder's thread stopped (see stderr)".into()
        }
    }

    /// Writes every episode queued before this call, then finishes the files (summary and
    /// footer) and returns every file written, in creation order (see
    /// [`Recordings::finish`]). Awaits the writer thread without blocking the runtime.
    /// Idempotent: a later call returns the same list (or an empty one while the first is
    /// still finishing).
    pub async fn finish(&self) -> Vec<PathBuf> {
        let tx = self
            .jobs
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .take();
        let Some(tx) = tx else {
            let done = self.finished.lock().unwrap_or_else(PoisonError::into_inner);
            return done.as_ref().map(|d| d.0.clone()).unwrap_or_default();
        };
        let (reply, answer) = oneshot::channel();
        let done = if tx.send(Job::Finish { reply }).await.is_ok() {
            answer.await.unwrap_or_default()
        } else {
            Default::default()
        };
        let files = done.0.clone();
        *self.finished.lock().unwrap_or_else(PoisonError::into_inner) = Some(done);
        files
    }

    /// After [`Recorder::finish`]: every file finished this run with the SHA-256 of its
    /// finished bytes ([`Recordings::finish_bound`]); empty before.
    pub fn finished_files(&self) -> Vec<Finished> {
        self.finished
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .as_ref()
            .map(|d| d.1.clone())
            .unwrap_or_default()
    }

    /// How many jobs are waiting in the queue (for diagnostics).
    pub fn queued(&self) -> usize {
        self.sender()
            .map_or(0, |tx| tx.max_capacity() - tx.capacity())
    }

    fn sender(&self) -> Option<mpsc::Sender<Job>> {
        self.jobs
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .clone()
    }
}

impl Drop for Recorder {
    /// Closes the queue (when [`Recorder::finish`] was not called) and waits for the writer
    /// thread to write what was queued and finish the files.
    fn drop(&mut self) {
        self.jobs
            .get_mut()
            .unwrap_or_else(PoisonError::into_inner)
            .take();
        if let Some(thread) = self.thread.take() {
            if thread.join().is_err() {
                eprintln!("the recorder's thread panicked");
            }
        }
    }
}

/// The writer thread: jobs in queue order until a `Finish` job or until the queue closes
/// (every sender dropped), then the files are finished.
fn writer_thread(mut recordings: Recordings, mut jobs: mpsc::Receiver<Job>) {
    while let Some(job) = jobs.blocking_recv() {
        match job {
            Job::Record {
                kind,
                episode,
                reply,
            } => {
                // The caller may have gone (its task was cancelled): the episode is still
                // recorded.
                let _ = reply.send(recordings.record(kind, &episode));
            }
            Job::Finish { reply } => {
                // Jobs still queued behind it are dropped with the receiver: their callers
                // get "the recorder has finished".
                let _ = reply.send(recordings.finish_bound());
                return;
            }
        }
    }
    recordings.finish();
}
