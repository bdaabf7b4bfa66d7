//! [`Comm`] over MPI (the `mpi` feature: rsmpi on the system's MPI library).

use mpi::datatype::{Partition, PartitionMut};
use mpi::environment::Universe;
use mpi::topology::SimpleCommunicator;
use mpi::traits::*;
use mpi::Count;

use crate::domain::Comm;

/// The world communicator of an MPI run. It holds no handle: each call
/// takes MPI's world communicator, so it may live in a simulation that
/// rayon's workers share (only the stepping thread calls MPI; it is
/// initialised with funnelled threading).
pub struct MpiComm(());

/// Initialises MPI; the universe must live until the end of the program
/// (dropping it finalises MPI). None when MPI is already initialised.
pub fn init() -> Option<(Universe, MpiComm)> {
    let (universe, _) = mpi::initialize_with_threading(mpi::Threading::Funneled)?;
    return_freed_buffers();
    Some((universe, MpiComm(())))
}

/// Has glibc give every freed block of 128 KiB or more back to the system.
/// A rank allocates its messages anew at every step and rebuild; with
/// glibc's default, which raises that threshold as large blocks are
/// freed, those blocks stay resident after use and a rank's resident set
/// grew by 40 to 80 MB over its data on the fibre (docs/scaling.md).
#[allow(unsafe_code)]
fn return_freed_buffers() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: mallopt only sets allocator parameters, under glibc's own lock.
    unsafe {
        libc::mallopt(libc::M_MMAP_THRESHOLD, 128 << 10);
        libc::mallopt(libc::M_TRIM_THRESHOLD, 128 << 10);
    }
}

impl MpiComm {
    /// Another handle on the world communicator (for a caller's own
    /// collectives besides a simulation's).
    pub fn world_comm() -> MpiComm {
        MpiComm(())
    }
}

/// Ends every rank of the run at once with exit code `code` (MPI_Abort):
/// for a failure one rank meets during a run, which the other ranks would
/// otherwise wait on in their next collective for ever.
pub fn abort(code: i32) -> ! {
    world().abort(code)
}

fn world() -> SimpleCommunicator {
    SimpleCommunicator::world()
}

fn displacements(counts: &[Count]) -> Vec<Count> {
    counts
        .iter()
        .scan(0, |acc, &c| {
            let d = *acc;
            *acc += c;
            Some(d)
        })
        .collect()
}

/// A buffer of `len` zero bytes whose pointer is a real allocation even
/// when empty: an empty Vec<u8>'s dangling pointer is 0x1, which OpenMPI
/// takes for MPI_IN_PLACE.
fn buffer(len: usize) -> Vec<u8> {
    let mut v = Vec::with_capacity(len.max(1));
    v.resize(len, 0);
    v
}

/// `data` in a buffer from [`buffer`].
fn owned(data: &[u8]) -> Vec<u8> {
    let mut v = buffer(0);
    v.extend_from_slice(data);
    v
}

/// `buf` cut into consecutive parts of `counts` bytes. Cut from the end,
/// each part copied out and `buf` shrunk after it, so that a large
/// receive (a whole run gathered at one rank) is held about once, not
/// twice.
fn split(mut buf: Vec<u8>, counts: &[Count]) -> Vec<Vec<u8>> {
    let mut parts: Vec<Vec<u8>> = counts
        .iter()
        .rev()
        .map(|&c| {
            let v = buf.split_off(buf.len() - c as usize);
            buf.shrink_to_fit();
            v
        })
        .collect();
    parts.reverse();
    parts
}

/// The parts of `data` in one buffer (a real allocation even when empty,
/// as [`buffer`]'s), each part freed once copied.
fn concat(data: Vec<Vec<u8>>) -> Vec<u8> {
    let mut v = Vec::with_capacity(data.iter().map(Vec::len).sum::<usize>().max(1));
    for d in data {
        v.extend_from_slice(&d);
    }
    v
}

impl Comm for MpiComm {
    fn rank(&self) -> usize {
        world().rank() as usize
    }

    fn size(&self) -> usize {
        world().size() as usize
    }

    fn all_gather(&self, data: &[u8]) -> Vec<Vec<u8>> {
        let mut counts = vec![0 as Count; self.size()];
        world().all_gather_into(&(data.len() as Count), &mut counts[..]);
        let displs = displacements(&counts);
        let mut buf = buffer(counts.iter().map(|&c| c as usize).sum());
        let data = owned(data);
        {
            let mut part = PartitionMut::new(&mut buf[..], counts.clone(), &displs[..]);
            world().all_gather_varcount_into(&data[..], &mut part);
        }
        split(buf, &counts)
    }

    fn all_to_all(&self, data: Vec<Vec<u8>>) -> Vec<Vec<u8>> {
        let send_counts: Vec<Count> = data.iter().map(|d| d.len() as Count).collect();
        let mut recv_counts = vec![0 as Count; self.size()];
        world().all_to_all_into(&send_counts[..], &mut recv_counts[..]);
        let send = concat(data);
        let (sd, rd) = (displacements(&send_counts), displacements(&recv_counts));
        let mut buf = buffer(recv_counts.iter().map(|&c| c as usize).sum());
        {
            let spart = Partition::new(&send[..], send_counts, &sd[..]);
            let mut rpart = PartitionMut::new(&mut buf[..], recv_counts.clone(), &rd[..]);
            world().all_to_all_varcount_into(&spart, &mut rpart);
        }
        split(buf, &recv_counts)
    }
}
