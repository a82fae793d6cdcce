//! Consumes the MPI world the process was started in (`mpirun -n N`) and
//! produces a [`Comm`] over it, called from the main thread only (MPI is
//! initialised with the funneled threading level; the ranks' threads are
//! rayon's). Built with the `mpi` feature.
//!
//! The exchange talks only to the ranks it has bytes for: the sparse
//! exchange NBX (Hoefler, Siebert & Lumsdaine 2010, "Scalable
//! communication protocols for dynamic sparse data exchange", PPoPP).
//! Each non-empty message goes out as a synchronous send; the rank
//! receives whatever is addressed to it while its sends are pending; once
//! all are matched it enters a non-blocking barrier, and it is done when
//! the barrier completes, since then every rank's sends were matched. The
//! rounds alternate between two tags, so a message of the next round,
//! from a rank that has left this one, is never taken for this round's.
//! Sharing (every rank's message to every rank) is an `MPI_Allgather` of
//! the sizes and an `MPI_Allgatherv` of the bytes.
//!
//! An MPI call cannot be given a time limit, so a watchdog thread
//! bounds every wait: a rank that has waited [`wait_limit`] in one
//! exchange prints which and exits with code 3, and `mpirun` then stops
//! the whole job, as it does when a rank dies.

use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

use mpi::Tag;
use mpi::datatype::PartitionMut;
use mpi::environment::Universe;
use mpi::point_to_point::MatchedReceiveVec;
use mpi::topology::SimpleCommunicator;
use mpi::traits::*;

use super::comm::{Comm, wait_limit};

/// The MPI world as a [`Comm`].
pub struct Mpi {
    /// Kept for its drop, which finalises MPI.
    _universe: Universe,
    world: SimpleCommunicator,
    /// Milliseconds since `epoch` at which the current exchange began, or
    /// `u64::MAX` outside exchanges (read by the watchdog).
    waiting_since: Arc<AtomicU64>,
    epoch: Instant,
    /// Exchanges so far (their parity picks the tag, [`TAGS`]).
    rounds: u64,
}

/// The tags of even and odd exchanges.
const TAGS: [Tag; 2] = [0x5350, 0x5351];

impl std::fmt::Debug for Mpi {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Mpi")
            .field("rank", &self.world.rank())
            .field("size", &self.world.size())
            .finish()
    }
}

impl Mpi {
    /// Initialises MPI (funneled threads), or `None` when it is already
    /// initialised or the library refuses.
    pub fn init() -> Option<Mpi> {
        let (universe, _level) = mpi::initialize_with_threading(mpi::Threading::Funneled)?;
        let world = universe.world();
        let mpi = Mpi {
            _universe: universe,
            world,
            waiting_since: Arc::new(AtomicU64::new(u64::MAX)),
            epoch: Instant::now(),
            rounds: 0,
        };
        mpi.start_watchdog();
        Some(mpi)
    }

    fn start_watchdog(&self) {
        let (since, epoch, rank) = (
            Arc::clone(&self.waiting_since),
            self.epoch,
            self.world.rank(),
        );
        let limit = wait_limit();
        std::thread::spawn(move || {
            loop {
                std::thread::sleep(Duration::from_millis(100));
                let began = since.load(Ordering::Relaxed);
                let now = epoch.elapsed().as_millis() as u64;
                if began != u64::MAX && now.saturating_sub(began) > limit.as_millis() as u64 {
                    eprintln!(
                        "sparsph: rank {rank}: the other ranks did not reach an exchange within \
                         {:.1} s (a rank died or hangs); stopping the job",
                        limit.as_secs_f64()
                    );
                    std::process::exit(3);
                }
            }
        });
    }
}

/// A message size as MPI counts it.
fn count(n: usize) -> i32 {
    i32::try_from(n).expect("an exchange message under 2 GiB")
}

/// The displacements of messages of `counts` laid end to end.
fn displacements(counts: &[i32]) -> Vec<i32> {
    counts
        .iter()
        .scan(0i32, |at, &c| {
            let d = *at;
            *at += c;
            Some(d)
        })
        .collect()
}

impl Mpi {
    /// Marks the start (`true`) or the end of a wait for the watchdog.
    fn waiting(&self, now: bool) {
        let at = match now {
            true => self.epoch.elapsed().as_millis() as u64,
            false => u64::MAX,
        };
        self.waiting_since.store(at, Ordering::Relaxed);
    }

    /// NBX (see the module): sends the non-empty `outgoing` messages
    /// (this rank's own excluded) and fills `incoming` by sender.
    fn sparse_exchange(&mut self, outgoing: &[Vec<u8>], incoming: &mut [Vec<u8>]) {
        let tag = TAGS[(self.rounds % 2) as usize];
        self.rounds += 1;
        let (me, world) = (self.world.rank() as usize, &self.world);
        mpi::request::scope(|scope| {
            let mut sends: Vec<_> = outgoing
                .iter()
                .enumerate()
                .filter(|&(r, m)| r != me && !m.is_empty())
                .map(|(r, m)| {
                    world
                        .process_at_rank(r as i32)
                        .immediate_synchronous_send_with_tag(scope, &m[..], tag)
                })
                .collect();
            let mut barrier = None;
            loop {
                let probed = world.any_process().immediate_matched_probe_with_tag(tag);
                let received = probed.is_some();
                if let Some(message) = probed {
                    let (bytes, status) = message.matched_receive_vec::<u8>();
                    incoming[status.source_rank() as usize] = bytes;
                }
                barrier = match barrier {
                    None => {
                        sends = sends.into_iter().filter_map(|s| s.test().err()).collect();
                        sends.is_empty().then(|| world.immediate_barrier())
                    }
                    Some(b) => match b.test() {
                        Ok(_) => break,
                        Err(b) => Some(b),
                    },
                };
                if !received {
                    // Oversubscribed ranks share cores: let the others run.
                    std::thread::yield_now();
                }
            }
        });
    }
}

impl Comm for Mpi {
    fn rank(&self) -> usize {
        self.world.rank() as usize
    }

    fn size(&self) -> usize {
        self.world.size() as usize
    }

    fn exchange(&mut self, mut outgoing: Vec<Vec<u8>>) -> Vec<Vec<u8>> {
        let size = self.size();
        assert_eq!(outgoing.len(), size, "one message per rank");
        let mut incoming = vec![Vec::new(); size];
        let me = self.rank();
        incoming[me] = std::mem::take(&mut outgoing[me]);
        self.waiting(true);
        self.sparse_exchange(&outgoing, &mut incoming);
        self.waiting(false);
        incoming
    }

    fn share(&mut self, message: Vec<u8>) -> Vec<Vec<u8>> {
        let size = self.size();
        self.waiting(true);
        let mut counts = vec![0i32; size];
        self.world
            .all_gather_into(&count(message.len()), &mut counts[..]);
        // Never empty: two empty vectors share one dangling address, and
        // OpenMPI refuses a send buffer that is the receive buffer.
        let mut send = message;
        send.push(0);
        let total: usize = counts.iter().map(|&c| c as usize).sum();
        let mut receive = vec![0u8; total + 1];
        let at = displacements(&counts);
        {
            let mut into = PartitionMut::new(&mut receive[..], &counts[..], &at[..]);
            self.world
                .all_gather_varcount_into(&send[..send.len() - 1], &mut into);
        }
        self.waiting(false);
        at.iter()
            .zip(&counts)
            .map(|(&a, &n)| receive[a as usize..(a + n) as usize].to_vec())
            .collect()
    }
}
