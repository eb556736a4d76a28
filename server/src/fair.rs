//! Fair sharing of the CPU between renders: least attained service, tile by tile.
//!
//! Every render runs on its own small rayon pool (one thread per core), so renders never queue
//! behind each other's bands inside one shared pool. What bounds the CPU is a fixed number of
//! *tokens* (one per core): a pool thread holds a token while it renders a band, gives it back at
//! the band's end ([`Job::band_done`]), and before each tile it asks the [`Scheduler`] again
//! ([`Job::go_on`]; the core's [`voxcast_core::Gate`]).
//! When another render is waiting and has received less CPU time so far, the thread hands its
//! token over and waits. A render that has just arrived has received nothing, so a cheap render
//! takes the CPU from an expensive one within one tile (an 8x8 block of rays) and finishes at
//! about its idle latency; renders of equal age share the CPU equally. Only an RGBO build
//! (Levoy's T1) runs outside the tokens, on its render's pool.
//!
//! The same check stops a render: its deadline passed, its client left (the handler's future was
//! dropped, see [`CancelOnDrop`]), or the service is shutting down. The core then ends the frame
//! with [`voxcast_core::RenderError::Cancelled`] within one tile.

use std::collections::BTreeMap;
use std::sync::atomic::{AtomicBool, AtomicU8, Ordering};
use std::sync::{Arc, Condvar, Mutex, MutexGuard, PoisonError};
use std::time::{Duration, Instant};

/// Why a render was stopped.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CancelReason {
    Deadline,
    ClientGone,
    Shutdown,
}

impl CancelReason {
    pub const ALL: [Self; 3] = [Self::Deadline, Self::ClientGone, Self::Shutdown];

    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Self::Deadline => "deadline",
            Self::ClientGone => "client_gone",
            Self::Shutdown => "shutdown",
        }
    }
}

#[derive(Debug)]
struct Rec {
    /// CPU time its tiles have held tokens for.
    attained: Duration,
    /// Its threads waiting for a token.
    waiting: usize,
    /// Per pool thread: since when it holds a token.
    held: Vec<Option<Instant>>,
}

#[derive(Debug)]
struct State {
    free: usize,
    next_id: u64,
    renders: BTreeMap<u64, Rec>,
}

impl State {
    /// Whether a waiting render other than `id` has received less (ties: the older first): then
    /// `id` hands over the token it holds.
    fn someone_ahead(&self, id: u64) -> bool {
        self.ahead(id, |r| r.waiting > 0)
    }

    /// Whether a render other than `id` that has received less is waiting or rendering: then
    /// `id` leaves a free token to it (a thread of the cheap render that ends a band takes its
    /// token back at once instead of losing it to the expensive render for a tile).
    fn someone_ahead_active(&self, id: u64) -> bool {
        self.ahead(id, |r| r.waiting > 0 || r.held.iter().any(Option::is_some))
    }

    fn ahead(&self, id: u64, active: impl Fn(&Rec) -> bool) -> bool {
        let Some(me) = self.renders.get(&id) else { return false };
        self.renders.iter().any(|(&other, r)| other != id && active(r) && (r.attained, other) < (me.attained, id))
    }
}

/// Hands out CPU tokens to the tiles of concurrent renders.
#[derive(Debug)]
pub struct Scheduler {
    state: Mutex<State>,
    wake: Condvar,
    tokens: usize,
    /// Set when the service is told to stop: every render ends at its next tile.
    shutdown: AtomicBool,
}

impl Scheduler {
    /// `tokens` tiles may render at once (at least 1; one per core).
    #[must_use]
    pub fn new(tokens: usize) -> Self {
        let tokens = tokens.max(1);
        Self {
            state: Mutex::new(State { free: tokens, next_id: 0, renders: BTreeMap::new() }),
            wake: Condvar::new(),
            tokens,
            shutdown: AtomicBool::new(false),
        }
    }

    fn lock(&self) -> MutexGuard<'_, State> {
        self.state.lock().unwrap_or_else(PoisonError::into_inner)
    }

    /// Threads per render pool (= tokens).
    #[must_use]
    pub fn tokens(&self) -> usize {
        self.tokens
    }

    /// Stops every render at its next tile, and every later one at its first.
    pub fn shut_down(&self) {
        self.shutdown.store(true, Ordering::SeqCst);
        self.wake.notify_all();
    }

    #[must_use]
    pub fn is_shut_down(&self) -> bool {
        self.shutdown.load(Ordering::SeqCst)
    }

    /// Renders registered now.
    #[must_use]
    pub fn active(&self) -> usize {
        self.lock().renders.len()
    }

    /// Registers a render with `threads` pool threads, its deadline and its cancel flag.
    #[must_use]
    pub fn job(self: &Arc<Self>, threads: usize, deadline: Instant, cancel: Arc<AtomicBool>) -> Job {
        let mut st = self.lock();
        let id = st.next_id;
        st.next_id += 1;
        st.renders.insert(id, Rec { attained: Duration::ZERO, waiting: 0, held: vec![None; threads.max(1)] });
        drop(st);
        Job { sched: self.clone(), id, deadline, cancel, reason: AtomicU8::new(0) }
    }
}

/// One render's registration; its tokens go back when it is dropped.
#[derive(Debug)]
pub struct Job {
    sched: Arc<Scheduler>,
    id: u64,
    deadline: Instant,
    cancel: Arc<AtomicBool>,
    /// 0, or 1 + the index of the [`CancelReason`] that stopped it.
    reason: AtomicU8,
}

impl Job {
    /// Why it must stop now, if it must.
    fn must_stop(&self) -> Option<CancelReason> {
        if self.sched.is_shut_down() {
            Some(CancelReason::Shutdown)
        } else if Instant::now() >= self.deadline {
            Some(CancelReason::Deadline)
        } else if self.cancel.load(Ordering::SeqCst) {
            Some(CancelReason::ClientGone)
        } else {
            None
        }
    }

    fn stop(&self, why: CancelReason) -> bool {
        let code = CancelReason::ALL.iter().position(|r| *r == why).map_or(0, |i| i as u8 + 1);
        let _ = self.reason.compare_exchange(0, code, Ordering::SeqCst, Ordering::SeqCst);
        false
    }

    /// Why the render was stopped, once [`Job::go_on`] said no.
    #[must_use]
    pub fn reason(&self) -> Option<CancelReason> {
        let code = self.reason.load(Ordering::SeqCst);
        CancelReason::ALL.get(usize::from(code).checked_sub(1)?).copied()
    }

    /// Called by the core before every tile, on a thread of this render's pool: `false` stops the
    /// frame; otherwise returns once this thread holds a token, after lending it to a render that
    /// has received less CPU time, if one waits.
    pub fn go_on(&self) -> bool {
        if let Some(why) = self.must_stop() {
            return self.stop(why);
        }
        let sched = &*self.sched;
        let mut st = sched.lock();
        let now = Instant::now();
        let ahead = st.someone_ahead(self.id);
        let Some(me) = st.renders.get_mut(&self.id) else { return self.stop(CancelReason::Shutdown) };
        let i = rayon::current_thread_index().unwrap_or(0) % me.held.len();
        if let Some(since) = me.held[i].take() {
            me.attained += now.saturating_duration_since(since);
            if !ahead {
                me.held[i] = Some(now);
                return true;
            }
            st.free += 1;
            sched.wake.notify_all();
        }
        if let Some(me) = st.renders.get_mut(&self.id) {
            me.waiting += 1;
        }
        loop {
            if let Some(why) = self.must_stop() {
                if let Some(me) = st.renders.get_mut(&self.id) {
                    me.waiting -= 1;
                }
                drop(st);
                sched.wake.notify_all();
                return self.stop(why);
            }
            if st.free > 0 && !st.someone_ahead_active(self.id) {
                break;
            }
            // Bounded wait: a deadline or a cancel flag is noticed within 20 ms.
            st = sched.wake.wait_timeout(st, Duration::from_millis(20)).unwrap_or_else(PoisonError::into_inner).0;
        }
        st.free -= 1;
        if let Some(me) = st.renders.get_mut(&self.id) {
            me.waiting -= 1;
            me.held[i] = Some(Instant::now());
        }
        drop(st);
        // Another waiter may be next in line for a token that is still free.
        sched.wake.notify_all();
        true
    }
}

impl Job {
    /// The thread ends a band: its token (if it holds one) goes back, so a thread that rayon
    /// leaves idle never sits on a token.
    pub fn band_done(&self) {
        let mut st = self.sched.lock();
        let Some(me) = st.renders.get_mut(&self.id) else { return };
        let i = rayon::current_thread_index().unwrap_or(0) % me.held.len();
        if let Some(since) = me.held[i].take() {
            me.attained += since.elapsed();
            st.free += 1;
            drop(st);
            self.sched.wake.notify_all();
        }
    }
}

impl voxcast_core::Gate for Job {
    fn go_on(&self) -> bool {
        Job::go_on(self)
    }

    fn band_done(&self) {
        Job::band_done(self);
    }
}

impl Drop for Job {
    fn drop(&mut self) {
        let mut st = self.sched.lock();
        if let Some(rec) = st.renders.remove(&self.id) {
            st.free += rec.held.iter().filter(|h| h.is_some()).count();
        }
        drop(st);
        self.sched.wake.notify_all();
    }
}

/// Sets its flag when dropped: held by a request's handler, so a render learns that its client
/// left or that the deadline answered first (both drop the handler's future).
#[derive(Debug)]
pub struct CancelOnDrop(pub Arc<AtomicBool>);

impl Drop for CancelOnDrop {
    fn drop(&mut self) {
        self.0.store(true, Ordering::SeqCst);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_waiting_newcomer_takes_the_token_from_an_older_render() {
        let sched = Arc::new(Scheduler::new(1));
        let far = Instant::now() + Duration::from_secs(60);
        let old = sched.job(1, far, Arc::default());
        assert!(old.go_on());
        std::thread::sleep(Duration::from_millis(5));
        let new = Arc::new(sched.job(1, far, Arc::default()));
        let waiter = {
            let new = new.clone();
            std::thread::spawn(move || new.go_on())
        };
        // The newcomer waits for the token; the old render's next tile hands it over and waits.
        while sched.lock().renders.get(&1).is_none_or(|r| r.waiting == 0) {
            std::thread::yield_now();
        }
        let old_thread = {
            let sched = sched.clone();
            std::thread::spawn(move || {
                let r = old.go_on();
                drop(old);
                (r, sched.active())
            })
        };
        assert!(waiter.join().unwrap());
        drop(new);
        let (resumed, _) = old_thread.join().unwrap();
        assert!(resumed);
    }

    #[test]
    fn cancel_flag_deadline_and_shutdown_stop_with_their_reason() {
        let sched = Arc::new(Scheduler::new(2));
        let flag = Arc::new(AtomicBool::new(false));
        let gone = sched.job(1, Instant::now() + Duration::from_secs(60), flag.clone());
        assert!(gone.go_on());
        drop(CancelOnDrop(flag));
        assert!(!gone.go_on());
        assert_eq!(gone.reason(), Some(CancelReason::ClientGone));
        let late = sched.job(1, Instant::now(), Arc::default());
        assert!(!late.go_on());
        assert_eq!(late.reason(), Some(CancelReason::Deadline));
        let job = sched.job(1, Instant::now() + Duration::from_secs(60), Arc::default());
        sched.shut_down();
        assert!(!job.go_on());
        assert_eq!(job.reason(), Some(CancelReason::Shutdown));
        drop((gone, job, late));
        assert_eq!(sched.active(), 0);
        assert_eq!(sched.lock().free, 2, "every token came back");
    }
}
