//! Consumes the MPI world the process was started in (`mpirun -n N`) and
//! produces a [`Comm`] over it: the exchange is an `MPI_Alltoall` of the
//! message sizes followed by an `MPI_Alltoallv` of the bytes, called from
//! the main thread only (MPI is initialised with the funneled threading
//! level; the ranks' threads are rayon's). Built with the `mpi` feature.
//!
//! An MPI collective cannot be given a time limit, so a watchdog thread
//! bounds every wait: a rank that has waited [`wait_limit`] in one
//! exchange prints which and exits with code 3, and `mpirun` then stops
//! the whole job, as it does when a rank dies.

use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

use mpi::datatype::{Partition, PartitionMut};
use mpi::environment::Universe;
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
}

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

impl Comm for Mpi {
    fn rank(&self) -> usize {
        self.world.rank() as usize
    }

    fn size(&self) -> usize {
        self.world.size() as usize
    }

    fn exchange(&mut self, outgoing: Vec<Vec<u8>>) -> Vec<Vec<u8>> {
        let size = self.size();
        assert_eq!(outgoing.len(), size, "one message per rank");
        let now = self.epoch.elapsed().as_millis() as u64;
        self.waiting_since.store(now, Ordering::Relaxed);
        let send_counts: Vec<i32> = outgoing.iter().map(|m| count(m.len())).collect();
        let mut receive_counts = vec![0i32; size];
        self.world
            .all_to_all_into(&send_counts[..], &mut receive_counts[..]);
        // Never empty: two empty vectors share one dangling address, and
        // OpenMPI refuses a send buffer that is the receive buffer.
        let mut send: Vec<u8> = outgoing.concat();
        send.push(0);
        let total: usize = receive_counts.iter().map(|&c| c as usize).sum();
        let mut receive = vec![0u8; total + 1];
        let (send_at, receive_at) = (displacements(&send_counts), displacements(&receive_counts));
        {
            let send = Partition::new(&send[..], &send_counts[..], &send_at[..]);
            let mut into =
                PartitionMut::new(&mut receive[..], &receive_counts[..], &receive_at[..]);
            self.world.all_to_all_varcount_into(&send, &mut into);
        }
        self.waiting_since.store(u64::MAX, Ordering::Relaxed);
        receive_at
            .iter()
            .zip(&receive_counts)
            .map(|(&at, &n)| receive[at as usize..(at + n) as usize].to_vec())
            .collect()
    }
}
