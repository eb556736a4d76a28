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
//! Renders come in two lanes, chosen at admission by their predicted time ([`Lane`]). Cheap
//! renders share their tokens by least attained service, as above, and go before expensive ones,
//! except that the expensive lane is guaranteed [`Scheduler::reserved`] tokens (half of them,
//! rounded down) whenever it wants them: a flood of cheap renders, each newer than any expensive
//! one, would otherwise take every token for as long as it lasts, and no expensive render would
//! end. Expensive renders go earliest deadline first among themselves, so they finish one after
//! another as the admission's sum of predictions assumes, instead of all sharing the CPU and all
//! missing their deadlines together.
//!
//! An expensive render may carry its predicted CPU time ([`Job::needing`], re-read at every
//! check, so it follows what the cost model learns meanwhile). Before each of its tiles, and
//! while it waits for a token, the scheduler checks that it can still end in time: the predicted
//! CPU time left of it and of every expensive render with an earlier deadline, on the cores the
//! lane can count on now (its reservation while cheap renders are registered, every core
//! otherwise), must end before its deadline. When the renders ahead turned out slower than admission
//! predicted, the renders that can no longer make it stop at once ([`CancelReason::Late`],
//! answered 503 like a refusal at admission), usually before their first tile, instead of
//! holding the CPU until their deadline and failing anyway.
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
    /// Predicted to end past its deadline, behind the expensive renders before it.
    Late,
    ClientGone,
    Shutdown,
}

impl CancelReason {
    pub const ALL: [Self; 4] = [Self::Deadline, Self::Late, Self::ClientGone, Self::Shutdown];

    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Self::Deadline => "deadline",
            Self::Late => "late",
            Self::ClientGone => "client_gone",
            Self::Shutdown => "shutdown",
        }
    }
}

/// Which lane a render was admitted to.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Lane {
    /// Predicted shorter than the cheap-render threshold: least attained service first.
    Cheap,
    /// The rest: earliest deadline first, with tokens reserved for the lane.
    Expensive,
}

#[derive(Debug)]
struct Rec {
    lane: Lane,
    deadline: Instant,
    /// CPU time its tiles have held tokens for.
    attained: Duration,
    /// Its threads waiting for a token.
    waiting: usize,
    /// Per pool thread: since when it holds a token.
    held: Vec<Option<Instant>>,
    /// Predicted CPU time in all ([`Job::needing`]); `None`: not predicted.
    need: Option<Duration>,
}

impl Rec {
    /// CPU time received by `now`, the tiles rendering now included.
    fn attained_by(&self, now: Instant) -> Duration {
        self.attained + self.held.iter().flatten().map(|since| now.saturating_duration_since(*since)).sum::<Duration>()
    }
}

#[derive(Debug)]
struct State {
    free: usize,
    next_id: u64,
    /// Tokens the expensive lane may always have (see [`Scheduler::reserved`]).
    reserved: usize,
    renders: BTreeMap<u64, Rec>,
}

impl State {
    /// Whether a waiting render other than `id` goes before it: then `id` hands over the token
    /// it holds.
    fn someone_ahead(&self, id: u64) -> bool {
        self.ahead(id, true, |r| r.waiting > 0)
    }

    /// Whether a render other than `id` that goes before it is waiting or rendering: then `id`
    /// leaves a free token to it (a thread of the cheap render that ends a band takes its token
    /// back at once instead of losing it to the expensive render for a tile).
    fn someone_ahead_active(&self, id: u64) -> bool {
        self.ahead(id, false, |r| r.waiting > 0 || r.held.iter().any(Option::is_some))
    }

    /// Tokens the renders of the expensive lane hold now.
    fn expensive_held(&self) -> usize {
        self.renders.values().filter(|r| r.lane == Lane::Expensive).map(|r| r.held.iter().flatten().count()).sum()
    }

    /// Whether `other` goes before `me` for a token (`holding`: `me` holds the token in question).
    /// One order at a time, so no two renders each wait for the other: the expensive lane goes
    /// first while it holds less than its reservation (an expensive holder: up to it), the cheap
    /// lane first otherwise; within the cheap lane the one that has received less goes first,
    /// within the expensive lane the earliest deadline.
    fn before(&self, (o, other): (u64, &Rec), (m, me): (u64, &Rec), holding: bool) -> bool {
        match (other.lane, me.lane) {
            (Lane::Cheap, Lane::Cheap) => (other.attained, o) < (me.attained, m),
            (Lane::Expensive, Lane::Expensive) => (other.deadline, o) < (me.deadline, m),
            (Lane::Expensive, Lane::Cheap) => self.expensive_held() < self.reserved,
            (Lane::Cheap, Lane::Expensive) => {
                let held = self.expensive_held();
                let within = if holding { held <= self.reserved } else { held < self.reserved };
                !within
            }
        }
    }

    /// Whether expensive render `id`, after the predicted CPU time left of itself and of the
    /// expensive renders with earlier deadlines on the lane's `cores`, ends past its deadline.
    fn late(&self, id: u64, now: Instant, cores: usize) -> bool {
        let Some(me) = self.renders.get(&id) else { return false };
        if me.lane != Lane::Expensive || me.need.is_none() {
            return false;
        }
        // Its own work left is among the renders selected (its deadline and id are its own).
        let ahead = |o: u64, r: &Rec| (r.deadline, o) <= (me.deadline, id);
        !self.ends_in_time(now, me.deadline, cores, Duration::ZERO, ahead)
    }

    /// Whether `need` of CPU time, after the predicted work left of the expensive renders that
    /// `ahead` selects, ends by `deadline` on `cores`.
    fn ends_in_time(
        &self,
        now: Instant,
        deadline: Instant,
        cores: usize,
        need: Duration,
        ahead: impl Fn(u64, &Rec) -> bool,
    ) -> bool {
        let left = self
            .renders
            .iter()
            .filter(|&(&o, r)| r.lane == Lane::Expensive && ahead(o, r))
            .map(|(_, r)| r.need.map_or(Duration::ZERO, |n| n.saturating_sub(r.attained_by(now))))
            .fold(need, Duration::saturating_add);
        let on_cores = left / u32::try_from(cores.max(1)).unwrap_or(u32::MAX);
        now.checked_add(on_cores).is_some_and(|end| end <= deadline)
    }

    /// Gives back the token that this pool thread of render `id` holds, if it holds one (its time
    /// goes to the render's attained service); whether it did.
    fn give_back(&mut self, id: u64) -> bool {
        let Some(me) = self.renders.get_mut(&id) else { return false };
        let i = rayon::current_thread_index().unwrap_or(0) % me.held.len();
        let Some(since) = me.held[i].take() else { return false };
        me.attained += since.elapsed();
        self.free += 1;
        true
    }

    fn ahead(&self, id: u64, holding: bool, active: impl Fn(&Rec) -> bool) -> bool {
        let Some(me) = self.renders.get(&id) else { return false };
        self.renders.iter().any(|(&other, r)| other != id && active(r) && self.before((other, r), (id, me), holding))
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
            state: Mutex::new(State { free: tokens, next_id: 0, reserved: tokens / 2, renders: BTreeMap::new() }),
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

    /// Tokens the expensive lane is guaranteed whenever it wants them: half, rounded down (none
    /// with one token, where cheap renders always go first).
    #[must_use]
    pub fn reserved(&self) -> usize {
        self.tokens / 2
    }

    /// The cores an expensive render can count on under any load: the reservation, or every
    /// token when there is no reservation.
    #[must_use]
    pub fn expensive_cores(&self) -> usize {
        self.reserved().max(1).min(self.tokens)
    }

    /// Whether an expensive render with `deadline` and `need` of CPU time, registered now, would
    /// end in time behind the expensive renders registered with earlier deadlines (the check that
    /// stops a late render, [`CancelReason::Late`], made at admission).
    #[must_use]
    pub fn fits(&self, deadline: Instant, need: Duration) -> bool {
        let st = self.lock();
        st.ends_in_time(Instant::now(), deadline, self.cores_now(&st), need, |_, r| r.deadline <= deadline)
    }

    /// The cores the expensive lane can count on now: its reservation while a cheap render is
    /// registered, every token otherwise (the late check and admission use it).
    fn cores_now(&self, st: &State) -> usize {
        if st.renders.values().any(|r| r.lane == Lane::Cheap) { self.expensive_cores() } else { self.tokens }
    }

    /// Renders registered now.
    #[must_use]
    pub fn active(&self) -> usize {
        self.lock().renders.len()
    }

    /// Registers a render of `lane` with `threads` pool threads, its deadline and its cancel flag.
    #[must_use]
    pub fn job(self: &Arc<Self>, lane: Lane, threads: usize, deadline: Instant, cancel: Arc<AtomicBool>) -> Job {
        let mut st = self.lock();
        let id = st.next_id;
        st.next_id += 1;
        let held = vec![None; threads.max(1)];
        st.renders.insert(id, Rec { lane, deadline, attained: Duration::ZERO, waiting: 0, held, need: None });
        drop(st);
        Job { sched: self.clone(), id, deadline, cancel, reason: AtomicU8::new(0), need: None }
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
    /// Its predicted CPU time in all, asked again at every check ([`Job::needing`]).
    need: Option<Need>,
}

/// A render's predicted CPU time in all, as the cost model predicts it now.
pub struct Need(pub Box<dyn Fn() -> Duration + Send + Sync>);

impl std::fmt::Debug for Need {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_tuple("Need").field(&(self.0)()).finish()
    }
}

impl Job {
    /// Gives the render its predicted CPU time, asked again before every tile: an expensive
    /// render that can no longer end before its deadline stops ([`CancelReason::Late`]).
    #[must_use]
    pub fn needing(mut self, need: Need) -> Self {
        let first = (need.0)();
        if let Some(me) = self.sched.lock().renders.get_mut(&self.id) {
            me.need = Some(first);
        }
        self.need = Some(need);
        self
    }

    /// Refreshes its predicted CPU time (under the lock `st`) and says whether it is late.
    fn is_late(&self, st: &mut State) -> bool {
        let Some(need) = &self.need else { return false };
        if self.reason().is_some() {
            return false;
        }
        if let Some(me) = st.renders.get_mut(&self.id) {
            me.need = Some((need.0)());
        }
        let cores = self.sched.cores_now(st);
        st.late(self.id, Instant::now(), cores)
    }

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

    /// Stops a late render: the token its thread holds goes back at once.
    fn stop_late(&self, mut st: MutexGuard<'_, State>) -> bool {
        if let Some(me) = st.renders.get_mut(&self.id) {
            // It no longer holds up the renders behind it.
            me.need = None;
        }
        st.give_back(self.id);
        drop(st);
        self.sched.wake.notify_all();
        self.stop(CancelReason::Late)
    }

    fn stop(&self, why: CancelReason) -> bool {
        let code = CancelReason::ALL.iter().position(|r| *r == why).map_or(0, |i| i as u8 + 1);
        let _ = self.reason.compare_exchange(0, code, Ordering::SeqCst, Ordering::SeqCst);
        false
    }

    /// CPU time its tiles have held tokens for so far: the render's own work, whatever the load
    /// (time spent waiting for a token is not in it).
    #[must_use]
    pub fn attained(&self) -> Duration {
        let st = self.sched.lock();
        st.renders.get(&self.id).map_or(Duration::ZERO, |me| me.attained_by(Instant::now()))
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
        if self.reason().is_some() {
            // Another thread of the render stopped it.
            return false;
        }
        if let Some(why) = self.must_stop() {
            return self.stop(why);
        }
        let sched = &*self.sched;
        let mut st = sched.lock();
        if self.is_late(&mut st) {
            return self.stop_late(st);
        }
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
            if self.is_late(&mut st) {
                if let Some(me) = st.renders.get_mut(&self.id) {
                    me.waiting -= 1;
                }
                return self.stop_late(st);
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
        if st.give_back(self.id) {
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
        let old = sched.job(Lane::Cheap, 1, far, Arc::default());
        assert!(old.go_on());
        std::thread::sleep(Duration::from_millis(5));
        let new = Arc::new(sched.job(Lane::Cheap, 1, far, Arc::default()));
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
        let gone = sched.job(Lane::Cheap, 1, Instant::now() + Duration::from_secs(60), flag.clone());
        assert!(gone.go_on());
        drop(CancelOnDrop(flag));
        assert!(!gone.go_on());
        assert_eq!(gone.reason(), Some(CancelReason::ClientGone));
        let late = sched.job(Lane::Cheap, 1, Instant::now(), Arc::default());
        assert!(!late.go_on());
        assert_eq!(late.reason(), Some(CancelReason::Deadline));
        let job = sched.job(Lane::Cheap, 1, Instant::now() + Duration::from_secs(60), Arc::default());
        sched.shut_down();
        assert!(!job.go_on());
        assert_eq!(job.reason(), Some(CancelReason::Shutdown));
        drop((gone, job, late));
        assert_eq!(sched.active(), 0);
        assert_eq!(sched.lock().free, 2, "every token came back");
    }

    fn seconds(s: u64) -> Need {
        Need(Box::new(move || Duration::from_secs(s)))
    }

    #[test]
    fn an_expensive_render_that_can_no_longer_end_in_time_stops_late() {
        let sched = Arc::new(Scheduler::new(2));
        let now = Instant::now();
        let at = |s: u64| now + Duration::from_secs(s);
        // A cheap render registered: the expensive lane counts on its one reserved core.
        let flood = sched.job(Lane::Cheap, 1, at(1000), Arc::default());
        let first = sched.job(Lane::Expensive, 2, at(600), Arc::default()).needing(seconds(500));
        assert!(first.go_on(), "500 s of work before a deadline in 600 s");
        // Behind 500 s of the earlier deadline's work on the lane's one core, 300 s more end
        // past a deadline in 700 s: stopped before its first tile.
        let behind = sched.job(Lane::Expensive, 2, at(700), Arc::default()).needing(seconds(300));
        assert!(!behind.go_on());
        assert_eq!(behind.reason(), Some(CancelReason::Late));
        // Once the first has received 450 s, a render of 400 s fits (the one stopped late no
        // longer counts: with its 300 s it would not).
        set_attained(&sched, first.id, 450_000);
        let fits = sched.job(Lane::Expensive, 2, at(700), Arc::default()).needing(seconds(400));
        assert!(!fits.is_late(&mut sched.lock()), "50 s left ahead and 400 s of its own fit in 700 s");
        // A cheap or unpredicted render is never late.
        let cheap = sched.job(Lane::Cheap, 2, at(1), Arc::default());
        assert!(!cheap.is_late(&mut sched.lock()));
        let unpredicted = sched.job(Lane::Expensive, 2, at(1), Arc::default());
        assert!(!unpredicted.is_late(&mut sched.lock()));
        drop((first, behind, fits, cheap, unpredicted, flood));
        assert_eq!(sched.lock().free, 2, "every token came back");
    }

    #[test]
    fn admission_asks_the_same_question_as_the_late_check() {
        let sched = Arc::new(Scheduler::new(2));
        let now = Instant::now();
        let at = |s: u64| now + Duration::from_secs(s);
        // With no cheap render registered the lane counts on both cores: 1000 s in 600 s fits.
        assert!(sched.fits(at(600), Duration::from_secs(1000)));
        assert!(!sched.fits(at(600), Duration::from_secs(1300)));
        let flood = sched.job(Lane::Cheap, 1, at(1000), Arc::default());
        assert!(sched.fits(at(600), Duration::from_secs(500)), "nothing ahead");
        assert!(!sched.fits(at(600), Duration::from_secs(700)), "alone past its deadline");
        let first = sched.job(Lane::Expensive, 2, at(600), Arc::default()).needing(seconds(500));
        assert!(!sched.fits(at(700), Duration::from_secs(300)), "500 s ahead and 300 s of its own");
        assert!(sched.fits(at(900), Duration::from_secs(300)));
        assert!(sched.fits(at(550), Duration::from_secs(300)), "a render with an earlier deadline goes first");
        set_attained(&sched, first.id, 450_000);
        assert!(sched.fits(at(700), Duration::from_secs(300)), "50 s left ahead");
        drop((first, flood));
    }

    #[test]
    fn a_render_follows_its_prediction_as_it_changes() {
        let sched = Arc::new(Scheduler::new(2));
        let need = Arc::new(std::sync::atomic::AtomicU64::new(100));
        let read = need.clone();
        let job = sched
            .job(Lane::Expensive, 1, Instant::now() + Duration::from_secs(600), Arc::default())
            .needing(Need(Box::new(move || Duration::from_secs(read.load(Ordering::SeqCst)))));
        assert!(job.go_on(), "100 s of 600");
        need.store(1300, Ordering::SeqCst);
        assert!(!job.go_on(), "the model now predicts 1300 s, 650 s on both cores: it stops at the next tile");
        assert_eq!(job.reason(), Some(CancelReason::Late));
        need.store(100, Ordering::SeqCst);
        assert!(!job.go_on(), "a stopped render stays stopped on every thread");
        assert_eq!(sched.lock().free, 2, "its token went back when it stopped");
        drop(job);
        assert_eq!(sched.lock().free, 2);
    }

    #[test]
    fn a_prediction_beyond_any_clock_is_late_and_does_not_panic() {
        let sched = Arc::new(Scheduler::new(2));
        let job = sched
            .job(Lane::Expensive, 1, Instant::now() + Duration::from_secs(600), Arc::default())
            .needing(Need(Box::new(|| Duration::MAX)));
        let other = sched
            .job(Lane::Expensive, 1, Instant::now() + Duration::from_secs(900), Arc::default())
            .needing(Need(Box::new(|| Duration::MAX)));
        assert!(!other.go_on());
        assert!(!job.go_on());
        assert_eq!((job.reason(), other.reason()), (Some(CancelReason::Late), Some(CancelReason::Late)));
    }

    /// Spins until render `id` has a thread waiting for a token.
    fn until_waiting(sched: &Scheduler, id: u64) {
        while sched.lock().renders.get(&id).is_none_or(|r| r.waiting == 0) {
            std::thread::yield_now();
        }
    }

    /// Sets the CPU time render `id` has received (instead of sleeping for it).
    fn set_attained(sched: &Scheduler, id: u64, ms: u64) {
        if let Some(r) = sched.lock().renders.get_mut(&id) {
            r.attained = Duration::from_millis(ms);
        }
    }

    #[test]
    fn the_expensive_lane_keeps_its_reserved_token_against_newer_cheap_renders() {
        let sched = Arc::new(Scheduler::new(2));
        assert_eq!((sched.reserved(), sched.expensive_cores()), (1, 1));
        let far = Instant::now() + Duration::from_secs(60);
        let expensive = sched.job(Lane::Expensive, 1, far, Arc::default());
        assert!(expensive.go_on());
        set_attained(&sched, 0, 200);
        let cheap = sched.job(Lane::Cheap, 1, far, Arc::default());
        assert!(cheap.go_on());
        set_attained(&sched, 1, 100);
        // A newcomer has received nothing: by attained service alone it goes first.
        let newcomer = Arc::new(sched.job(Lane::Cheap, 1, far, Arc::default()));
        let waiter = {
            let newcomer = newcomer.clone();
            std::thread::spawn(move || newcomer.go_on())
        };
        until_waiting(&sched, 2);
        // The expensive render holds the lane's one reserved token, so it keeps it; the older
        // cheap render gives its own up.
        assert!(expensive.go_on());
        assert!(expensive.go_on());
        assert_eq!(sched.lock().renders.get(&2).map(|r| r.waiting), Some(1), "the newcomer still waits");
        let cheap_thread = std::thread::spawn(move || {
            let r = cheap.go_on();
            drop(cheap);
            r
        });
        assert!(waiter.join().unwrap(), "the newcomer got the cheap render's token");
        drop(newcomer);
        assert!(cheap_thread.join().unwrap());
        assert!(expensive.attained() >= Duration::from_millis(200));
    }

    #[test]
    fn a_cheap_render_takes_a_token_beyond_the_reservation() {
        let sched = Arc::new(Scheduler::new(2));
        let far = Instant::now() + Duration::from_secs(60);
        // An expensive render on both tokens (two pool threads: held entries 0 and 1).
        let expensive = sched.job(Lane::Expensive, 2, far, Arc::default());
        {
            let mut st = sched.lock();
            st.free = 0;
            let now = Instant::now();
            st.renders.get_mut(&0).unwrap().held = vec![Some(now), Some(now)];
        }
        set_attained(&sched, 0, 100);
        let cheap = Arc::new(sched.job(Lane::Cheap, 1, far, Arc::default()));
        let waiter = {
            let cheap = cheap.clone();
            std::thread::spawn(move || cheap.go_on())
        };
        until_waiting(&sched, 1);
        // The expensive thread at index 0 ends a tile: two tokens is past the reservation, and
        // the cheap newcomer has received less, so the token goes to it.
        let handed = std::thread::spawn(move || {
            let r = expensive.go_on();
            drop(expensive);
            r
        });
        assert!(waiter.join().unwrap());
        drop(cheap);
        assert!(handed.join().unwrap());
    }

    #[test]
    fn expensive_renders_go_earliest_deadline_first() {
        let sched = Arc::new(Scheduler::new(1));
        let now = Instant::now();
        let first = sched.job(Lane::Expensive, 1, now + Duration::from_secs(60), Arc::default());
        assert!(first.go_on());
        set_attained(&sched, 0, 100);
        let later = Arc::new(sched.job(Lane::Expensive, 1, now + Duration::from_secs(61), Arc::default()));
        let waiter = {
            let later = later.clone();
            std::thread::spawn(move || later.go_on())
        };
        until_waiting(&sched, 1);
        // By attained service the newcomer would take the token; by deadline the first keeps it.
        assert!(first.go_on());
        assert!(first.go_on());
        assert_eq!(sched.lock().renders.get(&1).map(|r| r.waiting), Some(1), "the later render still waits");
        drop(first);
        assert!(waiter.join().unwrap());
        drop(later);
        assert_eq!(sched.lock().free, 1);
    }

    /// Found in the mixed overload: a cheap render deferred to a waiting expensive one (neither
    /// had received anything), which deferred to an earlier expensive one by deadline, which
    /// deferred to the cheap render: a free token that nobody took, and cheap renders waiting
    /// until their deadline. One order at a time: the cheap render takes it.
    #[test]
    fn a_free_token_goes_to_someone_when_both_lanes_wait() {
        let sched = Arc::new(Scheduler::new(2));
        let now = Instant::now();
        let first = sched.job(Lane::Expensive, 1, now + Duration::from_secs(60), Arc::default());
        assert!(first.go_on());
        set_attained(&sched, 0, 100);
        let second = Arc::new(sched.job(Lane::Expensive, 1, now + Duration::from_secs(61), Arc::default()));
        let second_waits = {
            let second = second.clone();
            std::thread::spawn(move || second.go_on())
        };
        until_waiting(&sched, 1);
        let cheap = sched.job(Lane::Cheap, 1, now + Duration::from_secs(60), Arc::default());
        assert!(cheap.go_on(), "the cheap render takes the free token");
        assert_eq!(sched.lock().renders.get(&1).map(|r| r.waiting), Some(1), "the second expensive render waits");
        drop(cheap);
        drop(first);
        assert!(second_waits.join().unwrap());
        drop(second);
        assert_eq!(sched.lock().free, 2);
    }
}
