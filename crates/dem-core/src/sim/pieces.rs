//! Checkpoints in pieces, so that no rank ever holds more than its part.
//!
//! Each rank writes the blocks it owns into its own piece file; rank 0
//! writes a head that holds the run's scalars, the caller's bytes and one
//! entry per block (its piece, place, checksum and centroid). A run resumes
//! from them on any number of ranks, or on one process: each rank reads
//! the head, shares the blocks out by their centroids, and reads only the
//! sections of the blocks it takes.
//!
//! A block's section holds its elements' full records (with their positions
//! at the last neighbour rebuild) and every bond touching one of them, so a
//! bond between two blocks is in both sections. The pieces lie in the
//! folder [`pieces_dir`] names, as `step{S}_rank{R}.bin`: a new checkpoint
//! writes its pieces first and replaces the head last, so the head on disk
//! always names pieces that exist; pieces it does not name are removed once
//! it is written.

use std::fs::File;
use std::io::{Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::ranks::{domain_of, BondInflow};
use super::snapshot::Scalars;
use super::{Part, SimError, Simulation};
use crate::checkpoint::{self, fnv1a64};
use crate::domain::{unpack_elements, Comm, Decomposition, Packer, Unpacker};
use crate::{io, Vec3, BLOCK_ELEMENTS};

/// The folder of the pieces of the checkpoint whose head is `path`: the
/// head's name with the extension `pieces` (`checkpoint.bin` →
/// `checkpoint.pieces`).
pub fn pieces_dir(path: &Path) -> PathBuf {
    path.with_extension("pieces")
}

/// The caller's bytes saved with the checkpoint whose head is `path`
/// (reading the head only), for checking a run before restoring it.
pub fn checkpoint_user(path: &Path) -> Result<Vec<u8>, SimError> {
    read_head(path).map(|h| h.user)
}

/// Where one block's section lies, and what it must hash to.
#[derive(Serialize, Deserialize, Clone, Copy)]
struct BlockEntry {
    piece: u32,
    offset: u64,
    len: u64,
    hash: u64,
    /// Mean of the block's positions at the last neighbour rebuild (or at
    /// the save, before any), Å: what the blocks are shared out by.
    centroid: [f64; 3],
}

/// Everything of a checkpoint but the blocks' sections.
#[derive(Serialize, Deserialize)]
struct Head {
    scalars: Scalars,
    /// Whether the sections hold positions at the last rebuild.
    with_ref: bool,
    n_global: u64,
    /// eV·fs²/Å², as the saving run summed it.
    total_mass: f64,
    tag_names: Vec<String>,
    /// Per bond list: intact bonds of the whole run.
    bond_totals: Vec<u64>,
    /// Per bond list: its state without bonds (the broken log).
    bond_logs: Vec<Vec<u8>>,
    /// Piece file names, by the rank that wrote each.
    pieces: Vec<String>,
    blocks: Vec<BlockEntry>,
    user: Vec<u8>,
}

fn fail(path: &Path, msg: impl Into<String>) -> SimError {
    SimError::Checkpoint { path: path.display().to_string(), msg: msg.into() }
}

/// Reads and checks the head at `path`.
fn read_head(path: &Path) -> Result<Head, SimError> {
    let bytes = std::fs::read(path).map_err(|source| SimError::Io { path: path.display().to_string(), source })?;
    let payload = checkpoint::unwrap(&bytes).map_err(|m| fail(path, m))?;
    let (head, _): (Head, usize) = bincode::serde::decode_from_slice(payload, bincode::config::standard())
        .map_err(|e| fail(path, e.to_string()))?;
    let blocks = (head.n_global as usize).div_ceil(BLOCK_ELEMENTS);
    if head.blocks.len() != blocks || head.blocks.iter().any(|b| b.piece as usize >= head.pieces.len()) {
        return Err(fail(
            path,
            format!("{} block entries for {} elements, or a piece out of range", head.blocks.len(), head.n_global),
        ));
    }
    Ok(head)
}

/// The sections of `blocks` (ascending), each checked against its hash.
fn read_sections(path: &Path, head: &Head, blocks: &[usize]) -> Result<Vec<Vec<u8>>, SimError> {
    let dir = pieces_dir(path);
    let mut open: Option<(u32, PathBuf, File)> = None;
    let mut out = Vec::with_capacity(blocks.len());
    for &b in blocks {
        let e = head.blocks[b];
        if open.as_ref().is_none_or(|o| o.0 != e.piece) {
            let p = dir.join(&head.pieces[e.piece as usize]);
            let f = File::open(&p).map_err(|source| SimError::Io { path: p.display().to_string(), source })?;
            open = Some((e.piece, p, f));
        }
        let (_, p, f) = open.as_mut().expect("a piece open");
        let mut buf = vec![0; e.len as usize];
        f.seek(SeekFrom::Start(e.offset))
            .and_then(|_| f.read_exact(&mut buf))
            .map_err(|err| fail(p, format!("block {b} at byte {} of {} bytes: {err} (truncated?)", e.offset, e.len)))?;
        if fnv1a64(&buf) != e.hash {
            return Err(fail(p, format!("block {b} corrupt: checksum mismatch")));
        }
        out.push(buf);
    }
    Ok(out)
}

/// The first failure any rank met, as every rank's result (a collective
/// call when `comm` is given).
fn agree<T>(comm: Option<&dyn Comm>, mine: Result<T, SimError>, path: &Path) -> Result<T, SimError> {
    let Some(c) = comm else { return mine };
    let said = mine.as_ref().err().map_or(String::new(), |e| e.to_string());
    let all = c.all_gather(said.as_bytes());
    match mine {
        Err(e) => Err(e),
        Ok(x) => match all.iter().position(|m| !m.is_empty()) {
            None => Ok(x),
            Some(r) => Err(fail(path, format!("rank {r}: {}", String::from_utf8_lossy(&all[r])))),
        },
    }
}

impl Simulation {
    /// Saves the state (and the caller's `user` bytes) as a checkpoint:
    /// the head at `path`, written by rank 0, and this rank's piece in
    /// [`pieces_dir`]. A collective call when decomposed (every rank at
    /// the same step, with the same `path`); every rank returns the first
    /// failure of any. Each file is written atomically.
    pub fn save_checkpoint(&self, path: &Path, user: &[u8]) -> Result<(), SimError> {
        let (rank, _) = self.rank();
        let dir = pieces_dir(path);
        let name = format!("step{}_rank{rank}.bin", self.step);
        let (piece, table) = self.own_sections();
        let file = dir.join(&name);
        // Not made again with its parents: an output folder removed under a run is an error.
        let wrote = io::create_subdir_no_link(&dir)
            .and_then(|()| io::atomic_write(&file, &piece))
            .map_err(|source| SimError::Io { path: file.display().to_string(), source });
        let mut p = Packer::default();
        match &wrote {
            Ok(()) => {
                p.u32(1);
                p.bytes(name.as_bytes());
                p.0.extend_from_slice(&table);
            }
            Err(e) => {
                p.u32(0);
                p.bytes(e.to_string().as_bytes());
            }
        }
        let tables = match self.domain.as_deref() {
            Some(d) => {
                d.comm.all_to_all((0..d.comm.size()).map(|r| if r == 0 { p.0.clone() } else { Vec::new() }).collect())
            }
            None => vec![p.0],
        };
        let result = if rank == 0 { self.write_head(path, user, &tables) } else { wrote };
        agree(self.domain.as_deref().map(|d| d.comm.as_ref()), result, path)
    }

    /// This rank's piece (the sections of its blocks, ascending) and its
    /// entries of the head's table: block id, offset, length, hash, centroid.
    fn own_sections(&self) -> (Vec<u8>, Vec<u8>) {
        let blocks = self.owned_blocks();
        let at = self.neighbours.reference_positions();
        let with_ref = at.len() == self.elements.len();
        let by = if with_ref { at } else { &self.elements.pos };
        let mut touching: Vec<Vec<Vec<u32>>> = vec![vec![Vec::new(); self.bonds.len()]; blocks.len()];
        for (s, list) in self.bonds.iter().enumerate() {
            for (k, &(i, j)) in list.pairs().iter().enumerate() {
                let [bi, bj] = [i, j].map(|e| self.global_id(e as usize) / BLOCK_ELEMENTS);
                let ends = [bi, bj];
                for b in &ends[..if bi == bj { 1 } else { 2 }] {
                    if let Ok(x) = blocks.binary_search(b) {
                        touching[x][s].push(k as u32);
                    }
                }
            }
        }
        let n = self.global_len();
        let (mut piece, mut table) = (Vec::new(), Packer::default());
        table.u32(blocks.len() as u32);
        for (&b, ks) in blocks.iter().zip(&touching) {
            let ids: Vec<usize> = (b * BLOCK_ELEMENTS..n.min((b + 1) * BLOCK_ELEMENTS))
                .map(|g| self.local_index(g).expect("an own element is stored"))
                .collect();
            let mut p = Packer::default();
            self.pack_elements(&mut p, &ids, with_ref);
            self.pack_bonds(&mut p, ks);
            let centroid = ids.iter().map(|&l| by[l]).sum::<Vec3>() / ids.len() as f64;
            table.u32(b as u32);
            table.u64(piece.len() as u64);
            table.u64(p.0.len() as u64);
            table.u64(fnv1a64(&p.0));
            table.vec3(&centroid);
            piece.extend_from_slice(&p.0);
        }
        (piece, table.0)
    }

    /// Rank 0: writes the head from every rank's table, then removes the
    /// pieces it does not name.
    fn write_head(&self, path: &Path, user: &[u8], tables: &[Vec<u8>]) -> Result<(), SimError> {
        let mut blocks: Vec<Option<BlockEntry>> = vec![None; self.global_len().div_ceil(BLOCK_ELEMENTS)];
        let mut pieces = Vec::new();
        for (r, t) in tables.iter().enumerate() {
            let mut u = Unpacker::new(t);
            let ok = u.u32() == 1;
            let text = String::from_utf8_lossy(u.bytes()).into_owned();
            if !ok {
                return Err(fail(path, format!("rank {r}: {text}")));
            }
            pieces.push(text);
            for _ in 0..u.u32() {
                let b = u.u32() as usize;
                let (offset, len, hash) = (u.u64(), u.u64(), u.u64());
                let c = u.vec3();
                let e = BlockEntry { piece: r as u32, offset, len, hash, centroid: [c.x, c.y, c.z] };
                if blocks[b].replace(e).is_some() {
                    return Err(fail(path, format!("block {b} saved by two ranks")));
                }
            }
        }
        let blocks = blocks
            .into_iter()
            .enumerate()
            .map(|(b, e)| e.ok_or_else(|| fail(path, format!("block {b} saved by no rank"))))
            .collect::<Result<Vec<_>, _>>()?;
        let bond_logs = self.bonds.iter().map(|b| b.cloned_empty().save_state()).collect::<Result<Vec<_>, _>>();
        let head = Head {
            scalars: self.scalars(&[]),
            with_ref: self.neighbours.reference_positions().len() == self.elements.len(),
            n_global: self.global_len() as u64,
            total_mass: self.total_mass(),
            tag_names: self.elements.tag_names.clone(),
            bond_totals: (0..self.bonds.len()).map(|k| self.intact_bonds(k) as u64).collect(),
            bond_logs: bond_logs.map_err(|m| fail(path, m))?,
            pieces,
            blocks,
            user: user.to_vec(),
        };
        let payload =
            bincode::serde::encode_to_vec(&head, bincode::config::standard()).map_err(|e| fail(path, e.to_string()))?;
        io::atomic_write(path, &checkpoint::wrap(&payload))
            .map_err(|source| SimError::Io { path: path.display().to_string(), source })?;
        remove_unnamed_pieces(&pieces_dir(path), &head.pieces);
        Ok(())
    }

    /// Restores on one process the checkpoint whose head is `path` (every
    /// block, from pieces written by any number of ranks) into a
    /// simulation built with the same laws and bond lists (law parameters
    /// stay the ones built); returns the user bytes.
    pub fn load_checkpoint(&mut self, path: &Path) -> Result<Vec<u8>, SimError> {
        let head = read_head(path)?;
        self.check_fits(&head, path)?;
        let all: Vec<usize> = (0..head.blocks.len()).collect();
        let sections = read_sections(path, &head, &all)?;
        self.take_scalars(&head);
        self.domain = None;
        let n = head.n_global as usize;
        self.elements = self.elements.select(&vec![None; n]);
        let mut at = vec![Vec3::zeros(); if head.with_ref { n } else { 0 }];
        let mut inflow = BondInflow::new(self.bonds.len());
        for s in &sections {
            let mut u = Unpacker::new(s);
            unpack_elements(&mut u, &mut self.elements, &mut at, |g| g as usize, head.with_ref);
            inflow.read(&mut u);
        }
        inflow.settle();
        for (s, list) in self.bonds.iter_mut().enumerate() {
            inflow.install(s, list.as_mut(), |g| g);
        }
        *self.neighbours.reference_positions_mut() = at;
        self.restart_list(head.with_ref);
        Ok(head.user)
    }

    /// Restores this rank's part of the checkpoint whose head is `path`,
    /// from pieces written by any number of ranks (a collective call: every
    /// rank of `comm` calls it, and then all step together). The blocks go
    /// to the ranks `decomposition` makes of their centroids (Å); a rank
    /// reads only its own blocks' sections, and then takes its ghosts from
    /// their owners. The simulation must be built with the same laws and
    /// bond lists; returns the user bytes. Every rank returns the first
    /// failure of any.
    pub fn load_checkpoint_part(
        &mut self,
        comm: Box<dyn Comm>,
        path: &Path,
        decomposition: impl FnOnce(&[Vec3]) -> Box<dyn Decomposition>,
    ) -> Result<Vec<u8>, SimError> {
        let me = comm.rank() as u32;
        let read = read_head(path).and_then(|head| {
            self.check_fits(&head, path)?;
            let centroids: Vec<Vec3> = head.blocks.iter().map(|b| Vec3::from(b.centroid)).collect();
            let decomp = decomposition(&centroids);
            let owner: Vec<u32> = centroids.iter().map(|c| decomp.owner(c) as u32).collect();
            let mine: Vec<u32> = (0..owner.len() as u32).filter(|&b| owner[b as usize] == me).collect();
            let ids: Vec<usize> = mine.iter().map(|&b| b as usize).collect();
            let sections = read_sections(path, &head, &ids)?;
            Ok((head, decomp, owner, mine, sections))
        });
        let (head, decomposition, block_owner, mine, sections) = agree(Some(comm.as_ref()), read, path)?;
        self.take_scalars(&head);
        self.elements = self.elements.select(&[]);
        let part = Part {
            n_global: head.n_global as usize,
            block_owner,
            bond_ids: vec![Vec::new(); self.bonds.len()],
            bond_totals: head.bond_totals.iter().map(|&t| t as usize).collect(),
            block_counts: Vec::new(),
            total_mass: head.total_mass,
            decomposition,
        };
        self.domain = Some(Box::new(domain_of(comm, part, Vec::new())));
        let mut inflow = BondInflow::new(self.bonds.len());
        for mut u in self.relayout(mine, &sections, head.with_ref) {
            inflow.read(&mut u);
        }
        self.set_up_ghosts(head.with_ref, inflow);
        self.restart_list(head.with_ref);
        Ok(head.user)
    }

    /// Refuses a head whose bond lists are not this simulation's.
    fn check_fits(&self, head: &Head, path: &Path) -> Result<(), SimError> {
        if head.bond_logs.len() != self.bonds.len() {
            return Err(fail(
                path,
                format!("{} bond lists saved, model has {}", head.bond_logs.len(), self.bonds.len()),
            ));
        }
        for (list, log) in self.bonds.iter().zip(&head.bond_logs) {
            list.cloned_empty().load_state(log).map_err(|m| fail(path, m))?;
        }
        Ok(())
    }

    /// Takes the head's scalars, tags and broken logs; the bond lists are
    /// left without bonds and the view dropped.
    fn take_scalars(&mut self, head: &Head) {
        self.take(&head.scalars);
        self.elements.tag_names = head.tag_names.clone();
        for (list, log) in self.bonds.iter_mut().zip(&head.bond_logs) {
            list.load_state(log).expect("a broken log check_fits read");
        }
    }

    /// The pair list as the last build made it, or a fresh start when the
    /// checkpoint was saved before the first build.
    fn restart_list(&mut self, with_ref: bool) {
        if with_ref {
            self.relist();
        } else {
            self.invalidate();
        }
    }
}

/// Removes from `dir` the piece files (`step…_rank….bin`) not in `keep`,
/// and temporaries a killed writer left.
fn remove_unnamed_pieces(dir: &Path, keep: &[String]) {
    io::remove_stale_temporaries(dir);
    let Ok(entries) = std::fs::read_dir(dir) else { return };
    for e in entries.flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        if name.starts_with("step") && name.ends_with(".bin") && !keep.contains(&name) {
            let _ = std::fs::remove_file(e.path());
        }
    }
}
