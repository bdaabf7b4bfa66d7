//! One outcome for all the ranks of a run. A refusal that only one rank
//! sees (rank 0 alone checks and locks the output folder) must end every
//! rank, or the others wait in their first collective for ever.

use dem_core::domain::Comm;

/// How many of a run's `ranks` processes run on this machine, as the MPI
/// launcher says (Open MPI's `OMPI_COMM_WORLD_LOCAL_SIZE`, MPICH's
/// `MPI_LOCALNRANKS`); all of them when it does not say.
pub fn ranks_here(ranks: usize) -> usize {
    ["OMPI_COMM_WORLD_LOCAL_SIZE", "MPI_LOCALNRANKS"]
        .iter()
        .find_map(|k| std::env::var(k).ok()?.parse().ok())
        .map_or(ranks, |n: usize| n.clamp(1, ranks.max(1)))
}

/// A setup that failed on some rank: the exit code every rank leaves with,
/// and the message for the one rank that prints it (the first that failed).
#[derive(Debug, PartialEq)]
pub struct Refusal {
    /// What to print on this rank, if anything.
    pub message: Option<String>,
    /// The exit code (nonzero).
    pub code: u8,
}

/// Every rank's setup outcome, agreed in one all-gather: all ranks go on
/// only if all succeeded; otherwise each gets the first failing rank's exit
/// code, and only that rank the message. Without `comm` (one process) the
/// outcome is this process's.
pub fn agree<T>(comm: Option<&dyn Comm>, setup: Result<T, (String, u8)>) -> Result<T, Refusal> {
    let mine = setup.as_ref().err().map_or(0, |(_, code)| (*code).max(1));
    let Some(c) = comm else {
        return setup.map_err(|(message, _)| Refusal { message: Some(message), code: mine });
    };
    let codes = c.all_gather(&[mine]);
    let first = codes.iter().position(|v| v.first().is_some_and(|&x| x != 0));
    match (setup, first) {
        (Ok(t), None) => Ok(t),
        (setup, Some(r)) => {
            let message = setup.err().filter(|_| r == c.rank()).map(|(m, _)| m);
            Err(Refusal { message, code: codes[r][0] })
        }
        (Err(_), None) => unreachable!("a failing rank sent a nonzero code"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use dem_core::domain::ThreadComm;

    /// `agree` on `n` thread ranks, rank r's setup given by `setup(r)`.
    fn on_ranks(n: usize, setup: fn(usize) -> Result<(), (String, u8)>) -> Vec<Result<(), Refusal>> {
        std::thread::scope(|s| {
            let hs: Vec<_> = ThreadComm::group(n)
                .into_iter()
                .map(|c| s.spawn(move || agree(Some(&c as &dyn Comm), setup(c.rank()))))
                .collect();
            hs.into_iter().map(|h| h.join().unwrap()).collect()
        })
    }

    #[test]
    fn a_refusal_on_one_rank_ends_every_rank_with_one_message() {
        // Rank 0 refuses its output folder; ranks 1 and 2 are ready.
        let out = on_ranks(3, |r| if r == 0 { Err(("folder holds a run".to_string(), 2)) } else { Ok(()) });
        assert_eq!(out[0], Err(Refusal { message: Some("folder holds a run".into()), code: 2 }));
        assert_eq!(out[1], Err(Refusal { message: None, code: 2 }));
        assert_eq!(out[2], Err(Refusal { message: None, code: 2 }));
        // All ready: all go on.
        assert!(on_ranks(2, |_| Ok(())).iter().all(Result::is_ok));
    }
}
