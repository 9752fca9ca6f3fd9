//! A futex wake-up for iceoryx2 events, and the iceoryx2 service variant
//! that uses it ([`Service`]).
//!
//! iceoryx2 0.10's inter-process event (`ipc::Service`) wakes a listener
//! with a datagram on a unix socket: every wake-up is a `sendto` (an skb
//! allocated and queued), and every wait a `setsockopt` for the timeout plus
//! a `recvfrom`. On the critical path of a step (one wake-up per dependency
//! level, SPEC §3) that was ~25% of the machine in a packed n = 150 swarm
//! (`perf record -a`, see the README's Speed section). Its semaphore
//! variant would block on a futex, but its timed wait under the monotonic
//! clock is an adaptive spin/sleep poll.
//!
//! This trigger keeps everything iceoryx2 does around the wake-up (event ids
//! in the shared counting bit set, the notification state machine, service
//! discovery, node monitoring) and replaces only the wake-up itself: the
//! event's management block in shared memory holds a sequence word `seq`
//! and a count of sleeping waiters. A notifier increments `seq` and, only if
//! someone sleeps, calls `FUTEX_WAKE` on it; a listener that saw no change
//! of `seq` since its last wait announces itself and sleeps in
//! `FUTEX_WAIT(seq, seen, timeout)` (a shared, not process-private, futex:
//! the word lives in a mapping every process of the run shares). The
//! announce-then-recheck order (all `SeqCst`) means either the notifier
//! sees the sleeper or the sleeper sees the new `seq`: no wake-up is lost.
//!
//! Interoperability: publish-subscribe services of [`Service`] are the
//! same files and layouts as `ipc::Service`'s (only the event trigger
//! differs), so the iceoryx2 CLI and Python bindings read the state
//! broadcast and list every service as before; attaching an
//! `ipc::Service` listener or notifier to a `swarm/wake/*` service is not
//! supported (its management block has a different layout).
//!
//! Linux only (the futex system call).

use core::fmt::Debug;
use core::mem::MaybeUninit;
use core::ptr::NonNull;
use core::time::Duration;
use std::sync::atomic::Ordering;
use std::time::Instant;

use iceoryx2::prelude::ZeroCopySend;
use iceoryx2_bb_concurrency::atomic::AtomicU32;
use iceoryx2_bb_elementary_traits::testing::abandonable::Abandonable;
use iceoryx2_bb_lock_free::mpmc::counting_bit_set::RelocatableCountingBitSet;
use iceoryx2_cal::dynamic_storage::{self, DynamicStorage};
use iceoryx2_cal::event::common::EventImpl;
use iceoryx2_cal::event::event_state::EventState;
use iceoryx2_cal::event::trigger::{Configuration, HandlerInterface, State, WaiterInterface};
use iceoryx2_cal::event::{
    FileName, ListenerCreateError, ListenerWaitError, NotifierNotifyError, NotifierOpenError, Path,
};
use iceoryx2_cal::named_concept::{NamedConceptPathHintRemoveError, NamedConceptRemoveError};

/// Marks a management block the listener has finished initialising.
const READY: u32 = 0x5357_4654; // "SWFT"

/// The futex trigger's part of an event's management block (in shared memory).
#[derive(Debug, ZeroCopySend)]
#[repr(C)]
pub struct FutexMgmt {
    /// Incremented by every wake-up; the futex word.
    seq: AtomicU32,
    /// Listeners sleeping (or about to) in `FUTEX_WAIT` on `seq`.
    sleepers: AtomicU32,
    /// [`READY`] once initialised.
    ready: AtomicU32,
}

fn futex_word(a: &AtomicU32) -> *mut u32 {
    // `AtomicU32` is a transparent wrapper of `core::sync::atomic::AtomicU32`,
    // which has the size and alignment of a `u32`.
    a as *const AtomicU32 as *mut u32
}

/// `FUTEX_WAIT` (shared) while `*word == expected`, for at most `timeout`.
/// Returns the errno on failure (`EAGAIN`: the word changed, `ETIMEDOUT`,
/// `EINTR`: a signal).
fn futex_wait(word: &AtomicU32, expected: u32, timeout: Option<Duration>) -> Result<(), i32> {
    let ts = timeout.map(|t| libc::timespec {
        tv_sec: t.as_secs().min(i64::MAX as u64) as libc::time_t,
        tv_nsec: t.subsec_nanos() as libc::c_long,
    });
    let ts_ptr = ts
        .as_ref()
        .map_or(core::ptr::null(), |t| t as *const libc::timespec);
    // SAFETY: the word is a valid, aligned u32 in a mapping that outlives
    // the call; FUTEX_WAIT only reads it; the timespec (if any) is valid.
    let r = unsafe {
        libc::syscall(
            libc::SYS_futex,
            futex_word(word),
            libc::FUTEX_WAIT,
            expected,
            ts_ptr,
            core::ptr::null::<u32>(),
            0u32,
        )
    };
    if r == 0 {
        Ok(())
    } else {
        Err(std::io::Error::last_os_error()
            .raw_os_error()
            .unwrap_or(libc::EINVAL))
    }
}

/// `FUTEX_WAKE` (shared) of every sleeper on `word`.
fn futex_wake(word: &AtomicU32) -> Result<(), i32> {
    // SAFETY: as in `futex_wait`; FUTEX_WAKE does not touch the word.
    let r = unsafe {
        libc::syscall(
            libc::SYS_futex,
            futex_word(word),
            libc::FUTEX_WAKE,
            i32::MAX,
            core::ptr::null::<libc::timespec>(),
            core::ptr::null::<u32>(),
            0u32,
        )
    };
    if r >= 0 {
        Ok(())
    } else {
        Err(std::io::Error::last_os_error()
            .raw_os_error()
            .unwrap_or(libc::EINVAL))
    }
}

/// A pointer to an event's [`FutexMgmt`] in shared memory, held by the
/// handle and the waiter.
#[derive(Debug)]
struct MgmtRef(NonNull<FutexMgmt>);

// SAFETY: the block is only accessed through atomics; the mapping it lives
// in is owned by the iceoryx2 listener/notifier that owns the holder of this
// pointer and outlives every use of it.
unsafe impl Send for MgmtRef {}
// SAFETY: as above.
unsafe impl Sync for MgmtRef {}

impl MgmtRef {
    fn get(&self) -> &FutexMgmt {
        // SAFETY: see the `Send` impl.
        unsafe { self.0.as_ref() }
    }
}

/// The notifier side: wakes the listener of one event service.
#[derive(Debug)]
pub struct FutexHandle {
    mgmt: MgmtRef,
}

impl Abandonable for FutexHandle {
    unsafe fn abandon_in_place(_this: NonNull<Self>) {}
}

impl<E: EventState, Storage: DynamicStorage<State<E, FutexMgmt>>>
    HandlerInterface<E, FutexMgmt, Storage> for FutexHandle
{
    fn open(
        _name: &FileName,
        _config: &Configuration,
        mgmt: &FutexMgmt,
    ) -> Result<Self, NotifierOpenError> {
        if mgmt.ready.load(Ordering::Acquire) != READY {
            return Err(NotifierOpenError::InitializationNotYetFinalized);
        }
        Ok(Self {
            mgmt: MgmtRef(NonNull::from(mgmt)),
        })
    }

    fn notify(&self) -> Result<(), NotifierNotifyError> {
        let m = self.mgmt.get();
        m.seq.fetch_add(1, Ordering::SeqCst);
        if m.sleepers.load(Ordering::SeqCst) > 0 {
            futex_wake(&m.seq).map_err(|_| NotifierNotifyError::InternalFailure)?;
        }
        Ok(())
    }
}

/// The listener side: sleeps until a notifier bumps the sequence word.
#[derive(Debug)]
pub struct FutexWaiter {
    mgmt: MgmtRef,
    /// The value of `seq` when this listener last consumed wake-ups.
    seen: AtomicU32,
}

impl Abandonable for FutexWaiter {
    unsafe fn abandon_in_place(_this: NonNull<Self>) {}
}

impl FutexWaiter {
    /// Consumes pending wake-ups.
    fn consume(&self) {
        let now = self.mgmt.get().seq.load(Ordering::SeqCst);
        self.seen.store(now, Ordering::Relaxed);
    }

    /// Sleeps until a wake-up or `deadline` (`None`: no deadline).
    fn wait_until(&self, deadline: Option<Instant>) -> Result<(), ListenerWaitError> {
        let m = self.mgmt.get();
        loop {
            let seen = self.seen.load(Ordering::Relaxed);
            let now = m.seq.load(Ordering::SeqCst);
            if now != seen {
                self.seen.store(now, Ordering::Relaxed);
                return Ok(());
            }
            let timeout = match deadline {
                Some(d) => {
                    let left = d.saturating_duration_since(Instant::now());
                    if left.is_zero() {
                        return Ok(());
                    }
                    Some(left)
                }
                None => None,
            };
            // Announce, then re-check: a notifier that bumped `seq` before
            // seeing us is caught by the re-check (FUTEX_WAIT compares too).
            m.sleepers.fetch_add(1, Ordering::SeqCst);
            let r = if m.seq.load(Ordering::SeqCst) == seen {
                futex_wait(&m.seq, seen, timeout)
            } else {
                Ok(())
            };
            m.sleepers.fetch_sub(1, Ordering::SeqCst);
            match r {
                Ok(()) | Err(libc::EAGAIN) | Err(libc::ETIMEDOUT) => {}
                Err(libc::EINTR) => return Err(ListenerWaitError::InterruptSignal),
                Err(_) => return Err(ListenerWaitError::InternalFailure),
            }
        }
    }
}

impl<E: EventState, Storage: DynamicStorage<State<E, FutexMgmt>>>
    WaiterInterface<E, FutexMgmt, Storage> for FutexWaiter
{
    const IS_FILE_DESCRIPTOR_BASED: bool = false;

    unsafe fn remove(
        _name: &FileName,
        _config: &Configuration,
    ) -> Result<bool, NamedConceptRemoveError> {
        // Nothing outside the event's management block.
        Ok(true)
    }

    fn remove_path_hint(_value: &Path) -> Result<(), NamedConceptPathHintRemoveError> {
        Ok(())
    }

    fn create(
        _name: &FileName,
        _config: &Configuration,
        mgmt: &mut MaybeUninit<FutexMgmt>,
    ) -> Result<Self, ListenerCreateError> {
        let m = mgmt.write(FutexMgmt {
            seq: AtomicU32::new(0),
            sleepers: AtomicU32::new(0),
            ready: AtomicU32::new(0),
        });
        m.ready.store(READY, Ordering::Release);
        Ok(Self {
            mgmt: MgmtRef(NonNull::from(&*m)),
            seen: AtomicU32::new(0),
        })
    }

    fn try_wait(&self) -> Result<(), ListenerWaitError> {
        self.consume();
        Ok(())
    }

    fn timed_wait(&self, timeout: Duration) -> Result<(), ListenerWaitError> {
        self.wait_until(Instant::now().checked_add(timeout))
    }

    fn blocking_wait(&self) -> Result<(), ListenerWaitError> {
        self.wait_until(None)
    }

    fn empty_buffer(&self) -> Result<(), ListenerWaitError> {
        self.consume();
        Ok(())
    }
}

/// The event concept: iceoryx2's shared counting bit set of event ids,
/// woken by a futex.
pub type FutexEvent = EventImpl<
    RelocatableCountingBitSet,
    FutexMgmt,
    dynamic_storage::posix_shared_memory::Storage<State<RelocatableCountingBitSet, FutexMgmt>>,
    FutexHandle,
    FutexWaiter,
>;

/// iceoryx2's inter-process service (`ipc::Service`) with the futex
/// wake-up ([`FutexEvent`]) in place of the unix-datagram one; everything
/// else is `ipc::Service`'s.
#[derive(Debug, Clone)]
pub struct Service {}

impl iceoryx2::service::Service for Service {
    type StaticStorage = iceoryx2_cal::static_storage::recommended::Ipc;
    type ConfigSerializer = iceoryx2_cal::serialize::recommended::Recommended;
    type PersistentDynamicStorage<T: Debug + Send + Sync + ZeroCopySend + 'static> =
        dynamic_storage::recommended::PersistentIpc<T>;
    type Bag = iceoryx2_cal::bag::recommended::Recommended;
    type DynamicStorage<T: Debug + Send + Sync + ZeroCopySend + 'static> =
        dynamic_storage::recommended::Ipc<T>;
    type ServiceNameHasher = iceoryx2_cal::hash::recommended::Recommended;
    type SharedMemory = iceoryx2_cal::shared_memory::recommended::Ipc<
        iceoryx2_cal::shm_allocator::pool_allocator::PoolAllocator,
    >;
    type ResizableSharedMemory = iceoryx2_cal::resizable_shared_memory::recommended::Ipc<
        iceoryx2_cal::shm_allocator::pool_allocator::PoolAllocator,
    >;
    type Connection = iceoryx2_cal::zero_copy_connection::recommended::Ipc;
    type Event = FutexEvent;
    type Monitoring = iceoryx2_cal::monitoring::recommended::Ipc;
    type Reactor = iceoryx2_cal::reactor::recommended::Ipc;
    type ArcThreadSafetyPolicy<T: Send + Debug + Abandonable> =
        iceoryx2_cal::arc_sync_policy::single_threaded::SingleThreaded<T>;
    type BlackboardMgmt<KeyType: Send + Sync + Debug + ZeroCopySend + 'static> =
        dynamic_storage::recommended::Ipc<KeyType>;
    type BlackboardPayload = iceoryx2_cal::shared_memory::recommended::Ipc<
        iceoryx2_cal::shm_allocator::bump_allocator::BumpAllocator,
    >;
    type UniqueId = iceoryx2::unique_id_generator::unique_system_id::UniqueSystemId;
}

impl iceoryx2::service::internal::ServiceInternal<Service> for Service {}

#[cfg(test)]
mod tests {
    use super::Service;
    use crate::RunNamespace;
    use core::time::Duration;
    use iceoryx2::prelude::*;
    use std::time::Instant;

    /// Removes the namespace's files once every node of the test is gone.
    fn finish(ns: &RunNamespace) {
        ns.remove_files().expect("remove files");
        assert!(ns.leftover_files().is_empty(), "{:?}", ns.leftover_files());
    }

    fn node(ns: &RunNamespace) -> Node<Service> {
        NodeBuilder::new()
            .config(ns.config())
            .create::<Service>()
            .expect("node")
    }

    fn listener(node: &Node<Service>, name: &str) -> iceoryx2::port::listener::Listener<Service> {
        node.service_builder(&ServiceName::new(name).expect("name"))
            .event()
            .event_id_max_value(7)
            .open_or_create()
            .expect("service")
            .listener_builder()
            .create()
            .expect("listener")
    }

    fn notifier(node: &Node<Service>, name: &str) -> iceoryx2::port::notifier::Notifier<Service> {
        node.service_builder(&ServiceName::new(name).expect("name"))
            .event()
            .event_id_max_value(7)
            .open_or_create()
            .expect("service")
            .notifier_builder()
            .create()
            .expect("notifier")
    }

    #[test]
    fn notifications_sent_before_the_wait_are_kept_with_their_ids() {
        let ns = RunNamespace::unique("futex-ids");
        {
            let node = node(&ns);
            let l = listener(&node, "t/a");
            let n = notifier(&node, "t/a");
            n.notify_with_custom_event_id(EventId::new(2))
                .expect("notify");
            n.notify_with_custom_event_id(EventId::new(5))
                .expect("notify");
            let mut ids = Vec::new();
            l.timed_wait(|id| ids.push(id.id.as_value()), Duration::from_secs(5))
                .expect("wait");
            ids.sort_unstable();
            assert_eq!(ids, vec![2, 5]);
            // Consumed: a second look finds nothing.
            let mut more = 0;
            l.try_wait(|_| more += 1).expect("try_wait");
            assert_eq!(more, 0);
        }
        finish(&ns);
    }

    #[test]
    fn a_wait_without_a_notification_returns_empty_after_its_timeout() {
        let ns = RunNamespace::unique("futex-timeout");
        {
            let node = node(&ns);
            let l = listener(&node, "t/b");
            let t = Instant::now();
            let mut got = 0;
            l.timed_wait(|_| got += 1, Duration::from_millis(30))
                .expect("wait");
            assert_eq!(got, 0);
            assert!(
                t.elapsed() >= Duration::from_millis(30),
                "{:?}",
                t.elapsed()
            );
        }
        finish(&ns);
    }

    #[test]
    fn ping_pong_between_two_threads_loses_no_wake_up() {
        // Each side sleeps in the futex until the other wakes it; every wait
        // is bounded by 5 s, so one lost wake-up shows up as a timed-out
        // wait (the round trip itself takes microseconds).
        const TRIPS: usize = 5000;
        let ns = RunNamespace::unique("futex-pingpong");
        {
            let cfg = ns.config().clone();
            let echo = std::thread::spawn(move || {
                let node = NodeBuilder::new()
                    .config(&cfg)
                    .create::<Service>()
                    .expect("node");
                let l = listener(&node, "t/ping");
                let n = notifier(&node, "t/pong");
                let mut timeouts = 0;
                let mut answered = 0;
                while answered < TRIPS {
                    let mut got = 0;
                    l.timed_wait(|_| got += 1, Duration::from_secs(5))
                        .expect("wait");
                    if got == 0 {
                        timeouts += 1;
                        if timeouts > 2 {
                            break;
                        }
                        continue;
                    }
                    answered += 1;
                    n.notify().expect("notify");
                }
                (answered, timeouts)
            });
            let node = node(&ns);
            let l = listener(&node, "t/pong");
            let n = loop {
                // The echo thread creates `t/ping`'s listener; wait for it.
                match node
                    .service_builder(&ServiceName::new("t/ping").expect("name"))
                    .event()
                    .open()
                {
                    Ok(s) if s.dynamic_config().number_of_listeners() == 1 => {
                        break s.notifier_builder().create().expect("notifier")
                    }
                    _ => std::thread::sleep(Duration::from_millis(1)),
                }
            };
            let mut timeouts = 0;
            for _ in 0..TRIPS {
                n.notify().expect("notify");
                let mut got = 0;
                l.timed_wait(|_| got += 1, Duration::from_secs(5))
                    .expect("wait");
                if got == 0 {
                    timeouts += 1;
                    break;
                }
            }
            let (answered, echo_timeouts) = echo.join().expect("echo thread");
            assert_eq!((timeouts, echo_timeouts, answered), (0, 0, TRIPS));
        }
        finish(&ns);
    }

    #[test]
    fn a_plain_ipc_service_notifier_reaches_no_one_and_breaks_nothing() {
        // The management blocks differ. iceoryx2 lets an `ipc::Service`
        // notifier port open the service, but its connection to the
        // listener (a unix socket that does not exist) fails: its wake-ups
        // reach no listener, and the futex words stay intact.
        let ns = RunNamespace::unique("futex-foreign");
        {
            let node = node(&ns);
            let l = listener(&node, "t/c");
            let plain = NodeBuilder::new()
                .config(ns.config())
                .create::<ipc::Service>()
                .expect("node");
            if let Ok(svc) = plain
                .service_builder(&ServiceName::new("t/c").expect("name"))
                .event()
                .open()
            {
                if let Ok(foreign) = svc.notifier_builder().create() {
                    for _ in 0..10 {
                        let reached = foreign.notify_with_custom_event_id(EventId::new(3));
                        assert!(!matches!(reached, Ok(k) if k > 0), "{reached:?}");
                    }
                }
            }
            let mut got = 0;
            l.timed_wait(|_| got += 1, Duration::from_millis(20))
                .expect("wait");
            assert_eq!(got, 0, "a foreign wake-up arrived");
            let own = notifier(&node, "t/c");
            own.notify_with_custom_event_id(EventId::new(4))
                .expect("notify");
            let mut ids = Vec::new();
            l.timed_wait(|id| ids.push(id.id.as_value()), Duration::from_secs(5))
                .expect("wait");
            assert_eq!(ids, vec![4]);
        }
        finish(&ns);
    }
}
