//! Trajectories in GSD, HOOMD-blue's binary "General Simulation Data"
//! format (file layer 2.1, `hoomd` schema 1.4), which OVITO reads with
//! particle shapes per type, orientations, bond topology and per-particle
//! and per-bond logged arrays. A file is a header, a name list, an index
//! of chunks and the chunks' data; frames are appended, and a frame
//! counts once its index entries are written, so a killed writer leaves
//! the frames before it whole.

use std::fs::{File, OpenOptions};
use std::io::{self, Read, Seek, SeekFrom, Write};
use std::path::Path;

use crate::sim::RECORDS_PER_ROUND;
use crate::{Simulation, Vec3};

const MAGIC: u64 = 0x65DF_65DF_65DF_65DF;
const FILE_VERSION: u32 = (2 << 16) | 1;
const SCHEMA_VERSION: u32 = (1 << 16) | 4;
const HEADER_BYTES: u64 = 256;
const ENTRY_BYTES: u64 = 32;
/// Bytes of the name list; the format counts it in 64-byte units.
const NAMELIST_BYTES: u64 = 64 * 128;
const FIRST_INDEX_ENTRIES: u64 = 256;

/// A chunk's element type, as the format numbers them.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u8)]
pub enum Kind {
    /// Unsigned 8-bit integer.
    U8 = 1,
    /// Unsigned 32-bit integer.
    U32 = 3,
    /// Unsigned 64-bit integer.
    U64 = 4,
    /// Signed 8-bit integer (type names, shapes: text rows).
    I8 = 5,
    /// Signed 32-bit integer.
    I32 = 7,
    /// 32-bit float.
    F32 = 9,
    /// 64-bit float.
    F64 = 10,
}

impl Kind {
    /// Bytes per value.
    pub fn size(self) -> usize {
        match self {
            Kind::U8 | Kind::I8 => 1,
            Kind::U32 | Kind::I32 | Kind::F32 => 4,
            Kind::U64 | Kind::F64 => 8,
        }
    }

    fn from_code(code: u8) -> Option<Self> {
        [Kind::U8, Kind::U32, Kind::U64, Kind::I8, Kind::I32, Kind::F32, Kind::F64]
            .into_iter()
            .find(|k| *k as u8 == code)
    }
}

/// One named N×M array of a frame, little-endian.
#[derive(Clone, Debug, PartialEq)]
pub struct Chunk {
    /// Name, such as `particles/position`.
    pub name: String,
    /// Element type.
    pub kind: Kind,
    /// Rows.
    pub n: u64,
    /// Values per row.
    pub m: u32,
    /// The values' bytes.
    pub bytes: Vec<u8>,
}

/// The chunks of one frame, added by name.
#[derive(Clone, Debug, Default)]
pub struct Frame {
    chunks: Vec<Chunk>,
}

macro_rules! adder {
    ($(#[$doc:meta])* $fn:ident, $t:ty, $kind:expr) => {
        $(#[$doc])*
        pub fn $fn(&mut self, name: &str, m: u32, values: impl IntoIterator<Item = $t>) -> &mut Self {
            let bytes: Vec<u8> = values.into_iter().flat_map(|v| v.to_le_bytes()).collect();
            self.push(name, $kind, m, bytes)
        }
    };
}

impl Frame {
    adder!(
        /// Adds `m` unsigned bytes per row.
        u8s, u8, Kind::U8);
    adder!(
        /// Adds `m` u32 per row.
        u32s, u32, Kind::U32);
    adder!(
        /// Adds `m` u64 per row.
        u64s, u64, Kind::U64);
    adder!(
        /// Adds `m` i32 per row.
        i32s, i32, Kind::I32);
    adder!(
        /// Adds `m` f32 per row.
        f32s, f32, Kind::F32);
    adder!(
        /// Adds `m` f64 per row.
        f64s, f64, Kind::F64);

    /// Adds text rows (type names, shape definitions): one row per string,
    /// each zero-padded to the longest plus its terminator.
    pub fn strings(&mut self, name: &str, rows: &[String]) -> &mut Self {
        let m = rows.iter().map(String::len).max().unwrap_or(0) + 1;
        let mut bytes = vec![0u8; m * rows.len()];
        for (k, r) in rows.iter().enumerate() {
            bytes[k * m..k * m + r.len()].copy_from_slice(r.as_bytes());
        }
        self.push(name, Kind::I8, m as u32, bytes)
    }

    fn push(&mut self, name: &str, kind: Kind, m: u32, bytes: Vec<u8>) -> &mut Self {
        let n = (bytes.len() / (kind.size() * m.max(1) as usize)) as u64;
        self.chunks.retain(|c| c.name != name);
        self.chunks.push(Chunk { name: name.to_string(), kind, n, m, bytes });
        self
    }
}

/// One index entry: where a chunk of a frame is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct Entry {
    frame: u64,
    n: u64,
    location: u64,
    m: u32,
    id: u16,
    kind: u8,
}

impl Entry {
    fn to_bytes(self) -> [u8; 32] {
        let mut b = [0u8; 32];
        b[0..8].copy_from_slice(&self.frame.to_le_bytes());
        b[8..16].copy_from_slice(&self.n.to_le_bytes());
        b[16..24].copy_from_slice(&self.location.to_le_bytes());
        b[24..28].copy_from_slice(&self.m.to_le_bytes());
        b[28..30].copy_from_slice(&self.id.to_le_bytes());
        b[30] = self.kind;
        b
    }

    fn from_bytes(b: &[u8]) -> Self {
        let u64_at = |k: usize| u64::from_le_bytes(b[k..k + 8].try_into().expect("8 bytes"));
        Entry {
            frame: u64_at(0),
            n: u64_at(8),
            location: u64_at(16),
            m: u32::from_le_bytes(b[24..28].try_into().expect("4 bytes")),
            id: u16::from_le_bytes([b[28], b[29]]),
            kind: b[30],
        }
    }
}

/// A GSD file: its name list and index, read whole (they are small).
#[derive(Debug)]
pub struct Gsd {
    file: File,
    names: Vec<String>,
    index: Vec<Entry>,
    index_location: u64,
    index_entries: u64,
    namelist_location: u64,
}

fn corrupt(what: &str) -> io::Error {
    io::Error::new(io::ErrorKind::InvalidData, format!("not a GSD file this code wrote: {what}"))
}

impl Gsd {
    /// Creates `path` (replacing it) with no frames; `application` is
    /// recorded in the header.
    pub fn create(path: &Path, application: &str) -> io::Result<Self> {
        let index_location = HEADER_BYTES;
        let namelist_location = index_location + ENTRY_BYTES * FIRST_INDEX_ENTRIES;
        let mut bytes = header(index_location, FIRST_INDEX_ENTRIES, namelist_location, application);
        bytes.resize((namelist_location + NAMELIST_BYTES) as usize, 0);
        crate::io::atomic_write(path, &bytes)?;
        let file = OpenOptions::new().read(true).write(true).open(path)?;
        Ok(Self {
            file,
            names: Vec::new(),
            index: Vec::new(),
            index_location,
            index_entries: FIRST_INDEX_ENTRIES,
            namelist_location,
        })
    }

    /// Opens an existing file to read or append.
    pub fn open(path: &Path) -> io::Result<Self> {
        let mut file = OpenOptions::new().read(true).write(true).open(path)?;
        let mut h = [0u8; HEADER_BYTES as usize];
        file.read_exact(&mut h)?;
        let u64_at = |k: usize| u64::from_le_bytes(h[k..k + 8].try_into().expect("8 bytes"));
        if u64_at(0) != MAGIC {
            return Err(corrupt("magic number"));
        }
        let (index_location, index_entries) = (u64_at(8), u64_at(16));
        let (namelist_location, namelist_units) = (u64_at(24), u64_at(32));
        if namelist_units * 64 != NAMELIST_BYTES || index_entries == 0 {
            return Err(corrupt("name list or index size"));
        }
        let names = read_names(&mut file, namelist_location)?;
        let mut raw = vec![0u8; (index_entries * ENTRY_BYTES) as usize];
        file.seek(SeekFrom::Start(index_location))?;
        file.read_exact(&mut raw)?;
        let index: Vec<Entry> = raw.chunks_exact(32).map(Entry::from_bytes).take_while(|e| e.location != 0).collect();
        if index.iter().any(|e| e.id as usize >= names.len() || Kind::from_code(e.kind).is_none()) {
            return Err(corrupt("index entry"));
        }
        Ok(Self { file, names, index, index_location, index_entries, namelist_location })
    }

    /// Frames in the file.
    pub fn frames(&self) -> u64 {
        self.index.last().map_or(0, |e| e.frame + 1)
    }

    /// Chunk `name` of frame `frame`, read from the file.
    pub fn read(&mut self, frame: u64, name: &str) -> io::Result<Option<Chunk>> {
        let Some(id) = self.names.iter().position(|n| n == name) else { return Ok(None) };
        let Some(e) = self.index.iter().find(|e| e.frame == frame && e.id as usize == id).copied() else {
            return Ok(None);
        };
        let kind = Kind::from_code(e.kind).ok_or_else(|| corrupt("chunk type"))?;
        let mut bytes = vec![0u8; e.n as usize * e.m as usize * kind.size()];
        self.file.seek(SeekFrom::Start(e.location))?;
        self.file.read_exact(&mut bytes)?;
        Ok(Some(Chunk { name: name.to_string(), kind, n: e.n, m: e.m, bytes }))
    }

    /// Opens `path` to append after its frames through `step`: the
    /// frames a killed run wrote past its checkpoint (those from the
    /// first whose `configuration/step` exceeds `step`) are dropped by
    /// writing the kept ones into a new file, which replaces the old one.
    /// The file is then the same bytes as one written without the kill.
    pub fn open_through_step(path: &Path, step: u64) -> io::Result<Self> {
        let mut old = Self::open(path)?;
        let mut keep = 0;
        while keep < old.frames() {
            let s =
                old.read(keep, "configuration/step")?.map(|c| u64::from_le_bytes(c.bytes[..8].try_into().expect("8")));
            if s.is_none_or(|s| s > step) {
                break;
            }
            keep += 1;
        }
        if keep == old.frames() {
            return Ok(old);
        }
        let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        let tmp = path.with_file_name(format!(".{name}.rewrite{}", std::process::id()));
        let mut new = Self::create(&tmp, &old.application()?)?;
        // The names first, so the new file numbers them alike; then each
        // frame's chunks in the order of their data in the old file.
        let names = old.names.clone();
        for n in &names {
            new.name_id(n)?;
        }
        for frame in 0..keep {
            let mut entries: Vec<Entry> = old.index.iter().filter(|e| e.frame == frame).copied().collect();
            entries.sort_by_key(|e| e.location);
            let mut w = new.begin_frame()?;
            for e in entries {
                let c = old.read(frame, &names[e.id as usize])?.ok_or_else(|| corrupt("index entry"))?;
                w.chunk(&c.name, c.kind, c.m, &c.bytes)?;
            }
            w.finish()?;
        }
        new.file.sync_all()?;
        std::fs::rename(&tmp, path)?;
        Ok(new)
    }

    /// The application named in the header.
    fn application(&mut self) -> io::Result<String> {
        let mut field = [0u8; 64];
        self.file.seek(SeekFrom::Start(48))?;
        self.file.read_exact(&mut field)?;
        Ok(String::from_utf8_lossy(field.split(|&b| b == 0).next().unwrap_or(&[])).into_owned())
    }

    /// Appends `frame`: its chunks in name-id order (see [`FrameWriter`]).
    pub fn append(&mut self, frame: &Frame) -> io::Result<()> {
        let mut chunks: Vec<(u16, &Chunk)> = Vec::with_capacity(frame.chunks.len());
        for c in &frame.chunks {
            chunks.push((self.name_id(&c.name)?, c));
        }
        chunks.sort_by_key(|c| c.0);
        let mut w = self.begin_frame()?;
        for (_, c) in chunks {
            w.chunk(&c.name, c.kind, c.m, &c.bytes)?;
        }
        w.finish()
    }

    /// Starts appending a frame chunk by chunk, each chunk's rows as they
    /// come (a frame no process holds whole).
    pub fn begin_frame(&mut self) -> io::Result<FrameWriter<'_>> {
        let at = self.file.seek(SeekFrom::End(0))?;
        Ok(FrameWriter { number: self.frames(), gsd: self, at, entries: Vec::new(), buf: Vec::new() })
    }

    /// The id of `name`, adding it to the name list if new.
    fn name_id(&mut self, name: &str) -> io::Result<u16> {
        if let Some(k) = self.names.iter().position(|n| n == name) {
            return Ok(k as u16);
        }
        let used: usize = self.names.iter().map(|n| n.len() + 1).sum();
        if name.is_empty() || name.contains('\0') || (used + name.len() + 2) as u64 > NAMELIST_BYTES {
            return Err(io::Error::new(
                io::ErrorKind::InvalidInput,
                format!("GSD chunk name {name:?}: empty or no room left"),
            ));
        }
        let mut bytes = name.as_bytes().to_vec();
        bytes.push(0);
        self.file.seek(SeekFrom::Start(self.namelist_location + used as u64))?;
        self.file.write_all(&bytes)?;
        self.names.push(name.to_string());
        Ok((self.names.len() - 1) as u16)
    }

    /// Moves the index to the end of the file with room for twice `need`
    /// entries, then points the header at it.
    fn grow_index(&mut self, need: usize) -> io::Result<()> {
        let entries = (2 * need as u64).max(FIRST_INDEX_ENTRIES);
        let mut raw: Vec<u8> = self.index.iter().flat_map(|e| e.to_bytes()).collect();
        raw.resize((entries * ENTRY_BYTES) as usize, 0);
        let at = self.file.seek(SeekFrom::End(0))?;
        self.file.write_all(&raw)?;
        self.file.sync_data()?;
        self.file.seek(SeekFrom::Start(8))?;
        self.file.write_all(&[at.to_le_bytes(), entries.to_le_bytes()].concat())?;
        self.index_location = at;
        self.index_entries = entries;
        Ok(())
    }
}

/// A frame being appended ([`Gsd::begin_frame`]): chunks' data go to the
/// end of the file as they are written, in any order of names; the index
/// entries (sorted by name id, as the format asks) are written by
/// [`FrameWriter::finish`], which makes the frame count. A writer dropped
/// before then leaves the file's frames as they were.
pub struct FrameWriter<'a> {
    gsd: &'a mut Gsd,
    number: u64,
    /// Where the next byte goes in the file.
    at: u64,
    entries: Vec<Entry>,
    /// Bytes not yet written to the file.
    buf: Vec<u8>,
}

/// Bytes a [`FrameWriter`] gathers before writing them to the file.
const WRITE_BYTES: usize = 1 << 20;

impl FrameWriter<'_> {
    /// Adds the chunk `name` whose bytes are `bytes` (whole rows of `m`
    /// values of `kind`).
    pub fn chunk(&mut self, name: &str, kind: Kind, m: u32, bytes: &[u8]) -> io::Result<()> {
        self.stream(name, kind, m, |put| put(bytes))
    }

    /// Adds the chunk `name` of rows of `m` values of `kind`, whose bytes
    /// `fill` gives in pieces through the sink it is handed (rows may be
    /// split across pieces, but the chunk must end on a whole row).
    pub fn stream<F>(&mut self, name: &str, kind: Kind, m: u32, fill: F) -> io::Result<()>
    where
        F: FnOnce(&mut dyn FnMut(&[u8]) -> io::Result<()>) -> io::Result<()>,
    {
        let id = self.gsd.name_id(name)?;
        if self.entries.iter().any(|e| e.id == id) {
            return Err(io::Error::new(io::ErrorKind::InvalidInput, format!("GSD chunk {name:?} twice in a frame")));
        }
        let start = self.at;
        fill(&mut |bytes: &[u8]| {
            self.buf.extend_from_slice(bytes);
            self.at += bytes.len() as u64;
            if self.buf.len() >= WRITE_BYTES {
                self.flush()?;
            }
            Ok(())
        })?;
        let row = (kind.size() * m.max(1) as usize) as u64;
        if !(self.at - start).is_multiple_of(row) {
            return Err(io::Error::new(io::ErrorKind::InvalidInput, format!("GSD chunk {name:?}: not whole rows")));
        }
        self.entries.push(Entry {
            frame: self.number,
            n: (self.at - start) / row,
            location: start,
            m,
            id,
            kind: kind as u8,
        });
        Ok(())
    }

    /// Writes the gathered bytes where they go (a new name moves the
    /// file's cursor to the name list).
    fn flush(&mut self) -> io::Result<()> {
        let from = self.at - self.buf.len() as u64;
        self.gsd.file.seek(SeekFrom::Start(from))?;
        self.gsd.file.write_all(&self.buf)?;
        self.buf.clear();
        Ok(())
    }

    /// Writes the rest of the data, then the frame's index entries.
    pub fn finish(mut self) -> io::Result<()> {
        self.flush()?;
        let g = &mut *self.gsd;
        self.entries.sort_by_key(|e| e.id);
        if (g.index.len() + self.entries.len()) as u64 >= g.index_entries {
            g.grow_index(g.index.len() + self.entries.len())?;
        }
        let raw: Vec<u8> = self.entries.iter().flat_map(|e| e.to_bytes()).collect();
        g.file.seek(SeekFrom::Start(g.index_location + g.index.len() as u64 * ENTRY_BYTES))?;
        g.file.write_all(&raw)?;
        g.index.extend(self.entries);
        Ok(())
    }
}

fn header(index_location: u64, index_entries: u64, namelist_location: u64, application: &str) -> Vec<u8> {
    let mut h = Vec::with_capacity(HEADER_BYTES as usize);
    for v in [MAGIC, index_location, index_entries, namelist_location, NAMELIST_BYTES / 64] {
        h.extend_from_slice(&v.to_le_bytes());
    }
    h.extend_from_slice(&SCHEMA_VERSION.to_le_bytes());
    h.extend_from_slice(&FILE_VERSION.to_le_bytes());
    for text in [application, "hoomd"] {
        let mut field = [0u8; 64];
        let b = &text.as_bytes()[..text.len().min(63)];
        field[..b.len()].copy_from_slice(b);
        h.extend_from_slice(&field);
    }
    h.resize(HEADER_BYTES as usize, 0);
    h
}

fn read_names(file: &mut File, at: u64) -> io::Result<Vec<String>> {
    let mut raw = vec![0u8; NAMELIST_BYTES as usize];
    file.seek(SeekFrom::Start(at))?;
    file.read_exact(&mut raw)?;
    let mut names = Vec::new();
    for part in raw.split(|&b| b == 0) {
        if part.is_empty() {
            break;
        }
        names.push(String::from_utf8(part.to_vec()).map_err(|_| corrupt("chunk name"))?);
    }
    Ok(names)
}

/// Rim vertices of the prism a cylinder is drawn as.
pub const CYLINDER_SIDES: usize = 24;

/// A `ConvexPolyhedron` shape definition (GSD's JSON) for a cylinder of
/// length `length_a` and radius `radius_a` (Å) along the body x axis, so
/// that a particle's orientation is its element's own.
pub fn cylinder_shape(length_a: f64, radius_a: f64) -> String {
    let mut v = Vec::with_capacity(2 * CYLINDER_SIDES);
    for end in [-0.5, 0.5] {
        for k in 0..CYLINDER_SIDES {
            let phi = std::f64::consts::TAU * k as f64 / CYLINDER_SIDES as f64;
            v.push(format!("[{:.6},{:.6},{:.6}]", end * length_a, radius_a * phi.cos(), radius_a * phi.sin()));
        }
    }
    format!("{{\"type\":\"ConvexPolyhedron\",\"rounding_radius\":0.0,\"vertices\":[{}]}}", v.join(","))
}

/// A value type of GSD chunks.
pub trait Value: Copy {
    /// The chunk type of this value.
    const KIND: Kind;
    /// Appends the value's little-endian bytes.
    fn put(self, out: &mut Vec<u8>);
}

macro_rules! value {
    ($($t:ty => $kind:expr),*) => {$(
        impl Value for $t {
            const KIND: Kind = $kind;
            fn put(self, out: &mut Vec<u8>) {
                out.extend_from_slice(&self.to_le_bytes());
            }
        }
    )*};
}
value!(u8 => Kind::U8, u32 => Kind::U32, u64 => Kind::U64, i32 => Kind::I32, f32 => Kind::F32, f64 => Kind::F64);

/// A frame of a run that may be shared by ranks, written at rank 0 chunk by
/// chunk: a chunk of rows (one per element or bond) is made of every
/// rank's own rows, which rank 0 receives in row order a window at a time
/// and writes as they come ([`Simulation::records_to_root`]), so no rank
/// holds a whole chunk. Every rank makes the same calls in the same order
/// (they are collective when decomposed); only rank 0 is given the file.
pub struct SharedFrame<'s, 'g> {
    sim: &'s Simulation,
    writer: Option<FrameWriter<'g>>,
    /// Rank 0's first failure; it writes nothing after it.
    failed: Option<io::Error>,
}

impl<'s, 'g> SharedFrame<'s, 'g> {
    /// A frame of `sim` into `gsd` (Some at rank 0 alone).
    pub fn new(sim: &'s Simulation, gsd: Option<&'g mut Gsd>) -> Self {
        let (writer, failed) = match gsd.map(Gsd::begin_frame) {
            Some(Ok(w)) => (Some(w), None),
            Some(Err(e)) => (None, Some(e)),
            None => (None, None),
        };
        Self { sim, writer, failed }
    }

    /// Runs `write` on rank 0's writer unless it failed before.
    fn with_writer(&mut self, write: impl FnOnce(&mut FrameWriter<'g>) -> io::Result<()>) {
        if let (Some(w), None) = (self.writer.as_mut(), self.failed.as_ref()) {
            self.failed = write(w).err();
        }
    }

    /// A chunk rank 0 gives whole: `m` values per row (small chunks: the
    /// step, counts, the box; the other ranks' values are not read).
    pub fn whole<T: Value>(&mut self, name: &str, m: u32, values: impl IntoIterator<Item = T>) -> &mut Self {
        if self.writer.is_some() {
            let mut bytes = Vec::new();
            values.into_iter().for_each(|v| v.put(&mut bytes));
            self.with_writer(|w| w.chunk(name, T::KIND, m, &bytes));
        }
        self
    }

    /// Text rows rank 0 gives (type names, shape definitions): one row per
    /// string, each zero-padded to the longest plus its terminator.
    pub fn strings(&mut self, name: &str, rows: &[String]) -> &mut Self {
        let mut f = Frame::default();
        f.strings(name, rows);
        let c = &f.chunks[0];
        self.with_writer(|w| w.chunk(name, c.kind, c.m, &c.bytes));
        self
    }

    /// A chunk of `rows` rows of `m` values, each rank giving its own rows
    /// as (row, values), every row by exactly one rank.
    pub fn rows<T: Value, V>(
        &mut self,
        name: &str,
        m: u32,
        rows: u64,
        own: impl IntoIterator<Item = (u64, V)>,
    ) -> &mut Self
    where
        V: IntoIterator<Item = T>,
    {
        let mut records: Vec<(u64, Vec<u8>)> = own
            .into_iter()
            .map(|(k, v)| {
                let mut b = Vec::with_capacity(m as usize * T::KIND.size());
                v.into_iter().for_each(|x| x.put(&mut b));
                (k, b)
            })
            .collect();
        records.sort_unstable_by_key(|r| r.0);
        let (sim, writing) = (self.sim, self.writer.is_some() && self.failed.is_none());
        if !writing {
            // Sends its rows (or, at a failed rank 0, drops what comes).
            let _ = sim.records_to_root(0, (rows, RECORDS_PER_ROUND), &records, |_| Ok::<(), ()>(()));
            return self;
        }
        self.with_writer(|w| {
            w.stream(name, T::KIND, m, |put| sim.records_to_root(0, (rows, RECORDS_PER_ROUND), &records, put))
        });
        self
    }

    /// Ends the frame: at rank 0 its index entries are written, which make
    /// it count, or its first failure is returned.
    pub fn finish(self) -> io::Result<()> {
        match (self.failed, self.writer) {
            (Some(e), _) => Err(e),
            (None, Some(w)) => w.finish(),
            (None, None) => Ok(()),
        }
    }
}

/// What a frame of a simulation's elements needs beyond the simulation:
/// the particle types (names, one id per own element), the drawn cylinder
/// and the bonds to draw (type names; this rank's bonds).
#[derive(Clone, Debug, Default)]
pub struct Topology {
    /// Particle type names.
    pub types: Vec<String>,
    /// Type of each of this rank's own elements, in the order of
    /// [`Simulation::owned_ranges`].
    pub typeid: Vec<u32>,
    /// Element length, Å, drawn as a cylinder along the axis.
    pub length_a: f64,
    /// Element radius, Å.
    pub radius_a: f64,
    /// Bond type names.
    pub bond_types: Vec<String>,
    /// The bonds this rank gives: (row in the frame's bond list, type,
    /// global ids of its two elements).
    pub bonds: Vec<(u64, u32, [u32; 2])>,
    /// Bonds of the whole frame (every row given by one rank).
    pub bond_rows: u64,
}

/// The rows of this rank's own elements: (global id, value), in the order
/// of [`Simulation::owned_ranges`] (the order of [`Topology::typeid`]).
pub fn own_rows<'a, T: 'a>(sim: &'a Simulation, f: impl Fn(usize) -> T + 'a) -> impl Iterator<Item = (u64, T)> + 'a {
    sim.owned_ranges().into_iter().flatten().map(move |l| (sim.global_id(l) as u64, f(l)))
}

/// A `hoomd` frame of `sim` into `frame`: step, a box enclosing every
/// element about the origin (the format's boxes are centred and periodic,
/// so it is twice the farthest element's reach, and no bond crosses it),
/// the particles (in global id order) with `top`'s types and cylinder
/// shape, position (Å), orientation (w, x, y, z; body x is the element
/// axis), velocity (Å/fs), and `top`'s bonds. Values are stored as 32-bit
/// floats, as the schema asks. Add `log/particles/…` and `log/bonds/…`
/// chunks after it, then finish the frame.
pub fn elements_frame(sim: &Simulation, top: &Topology, frame: &mut SharedFrame) {
    let el = &sim.elements;
    let reach = top.length_a + top.radius_a;
    let own = sim.owned_ranges();
    let local = own.iter().flat_map(|r| el.pos[r.clone()].iter()).fold(Vec3::repeat(1.0), |m, p| m.sup(&p.abs()));
    let half = Vec3::from_fn(|a, _| sim.max_across_ranks(local[a])).add_scalar(reach);
    let f32s = |v: Vec3| [v.x, v.y, v.z].map(|x| x as f32);
    let n = sim.global_len() as u64;
    frame
        .whole("configuration/step", 1, [sim.step])
        .whole("configuration/dimensions", 1, [3u8])
        .whole("configuration/box", 1, [2.0 * half.x, 2.0 * half.y, 2.0 * half.z, 0.0, 0.0, 0.0].map(|v| v as f32))
        .whole("particles/N", 1, [n as u32])
        .strings("particles/types", &top.types)
        .strings("particles/type_shapes", &vec![cylinder_shape(top.length_a, top.radius_a); top.types.len()])
        .rows("particles/typeid", 1, n, own_rows(sim, |_| ()).zip(&top.typeid).map(|((g, ()), &t)| (g, [t])))
        .rows("particles/position", 3, n, own_rows(sim, |l| f32s(el.pos[l])))
        .rows(
            "particles/orientation",
            4,
            n,
            own_rows(sim, |l| {
                let q = el.orient[l].quaternion();
                [q.w, q.i, q.j, q.k].map(|v| v as f32)
            }),
        )
        .rows("particles/velocity", 3, n, own_rows(sim, |l| f32s(el.vel[l])))
        .whole("bonds/N", 1, [top.bond_rows as u32])
        .strings("bonds/types", &top.bond_types)
        .rows("bonds/typeid", 1, top.bond_rows, top.bonds.iter().map(|&(k, t, _)| (k, [t])))
        .rows("bonds/group", 2, top.bond_rows, top.bonds.iter().map(|&(k, _, ij)| (k, ij)));
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tmp(name: &str) -> std::path::PathBuf {
        let d = std::env::temp_dir().join(format!("dem-core-gsd-{}-{name}", std::process::id()));
        let _ = std::fs::remove_file(&d);
        d
    }

    fn frame(step: u64, n: usize) -> Frame {
        let mut f = Frame::default();
        f.u64s("configuration/step", 1, [step])
            .f32s("particles/position", 3, (0..3 * n).map(|k| k as f32 + step as f32))
            .strings("particles/types", &["free".into(), "grip".into()]);
        f
    }

    #[test]
    fn frames_read_back_as_written_across_index_growth_and_reopening() {
        let path = tmp("roundtrip");
        let mut g = Gsd::create(&path, "test").unwrap();
        // 3 chunks a frame: 200 frames outgrow the first index twice.
        for s in 0..100 {
            g.append(&frame(s * 10, 5)).unwrap();
        }
        drop(g);
        let mut g = Gsd::open(&path).unwrap();
        for s in 100..200 {
            g.append(&frame(s * 10, 5)).unwrap();
        }
        let mut g = Gsd::open(&path).unwrap();
        assert_eq!(g.frames(), 200);
        for s in [0u64, 99, 100, 199] {
            let c = g.read(s, "particles/position").unwrap().unwrap();
            assert_eq!((c.kind, c.n, c.m), (Kind::F32, 5, 3));
            assert_eq!(f32::from_le_bytes(c.bytes[4..8].try_into().unwrap()), 1.0 + (s * 10) as f32);
            assert_eq!(g.read(s, "particles/types").unwrap().unwrap().bytes, b"free\0grip\0");
        }
        assert!(g.read(0, "particles/velocity").unwrap().is_none());
        let _ = std::fs::remove_file(&path);
    }

    #[test]
    fn a_resumed_file_is_the_bytes_of_one_never_killed() {
        let (whole, cut) = (tmp("whole"), tmp("cut"));
        // 100 frames of 3 chunks outgrow the first index; the cut is after that.
        let steps: Vec<u64> = (0..100).map(|k| 400 * k).collect();
        let mut g = Gsd::create(&whole, "test").unwrap();
        steps.iter().for_each(|&s| g.append(&frame(s, 2)).unwrap());
        let mut g = Gsd::create(&cut, "test").unwrap();
        steps[..95].iter().for_each(|&s| g.append(&frame(s, 2)).unwrap());
        drop(g);
        let mut g = Gsd::open_through_step(&cut, 400 * 90 - 1).unwrap();
        assert_eq!(g.frames(), 90);
        steps[90..].iter().for_each(|&s| g.append(&frame(s, 2)).unwrap());
        assert_eq!(std::fs::read(&cut).unwrap(), std::fs::read(&whole).unwrap());
        let _ = (std::fs::remove_file(&whole), std::fs::remove_file(&cut));
    }

    /// Frame 0 registers every name mid-frame (the cursor moves to the name
    /// list between flushes); 300,000 rows outgrow the write buffer.
    #[test]
    fn a_frame_written_in_pieces_is_the_bytes_of_one_appended_whole() {
        let (whole, streamed) = (tmp("append"), tmp("stream"));
        let mut a = Gsd::create(&whole, "test").unwrap();
        let mut b = Gsd::create(&streamed, "test").unwrap();
        for s in 0..3 {
            let f = frame(s, 300_000);
            a.append(&f).unwrap();
            let mut w = b.begin_frame().unwrap();
            for c in &f.chunks {
                w.stream(&c.name, c.kind, c.m, |put| c.bytes.chunks(7).try_for_each(put)).unwrap();
            }
            w.finish().unwrap();
        }
        drop((a, b));
        assert!(std::fs::read(&whole).unwrap() == std::fs::read(&streamed).unwrap(), "the files differ");
        let _ = (std::fs::remove_file(&whole), std::fs::remove_file(&streamed));
    }

    /// Chunks written out of name order (a name first met in a later frame)
    /// read back, and a resume's rewrite keeps their bytes.
    #[test]
    fn a_rewrite_keeps_frames_written_out_of_name_order() {
        let write = |path: &Path, steps: &[u64]| {
            let mut g = if path.exists() { Gsd::open(path).unwrap() } else { Gsd::create(path, "test").unwrap() };
            for &s in steps {
                let mut w = g.begin_frame().unwrap();
                if s > 0 {
                    w.chunk("log/late", Kind::F64, 1, &(s as f64).to_le_bytes()).unwrap();
                }
                w.chunk("configuration/step", Kind::U64, 1, &s.to_le_bytes()).unwrap();
                w.finish().unwrap();
            }
        };
        let (whole, cut) = (tmp("order-whole"), tmp("order-cut"));
        write(&whole, &[0, 10, 20, 30]);
        write(&cut, &[0, 10, 20, 30]);
        let mut g = Gsd::open_through_step(&cut, 15).unwrap();
        assert_eq!(g.frames(), 2);
        assert_eq!(g.read(1, "log/late").unwrap().unwrap().bytes, 10f64.to_le_bytes());
        drop(g);
        write(&cut, &[20, 30]);
        assert!(std::fs::read(&whole).unwrap() == std::fs::read(&cut).unwrap(), "the resumed file differs");
        let mut g = Gsd::open(&cut).unwrap();
        let mut w = g.begin_frame().unwrap();
        let half = w.stream("particles/position", Kind::F32, 3, |put| put(&[0u8; 8]));
        assert_eq!(half.unwrap_err().kind(), io::ErrorKind::InvalidInput, "a chunk of part of a row");
        let _ = (std::fs::remove_file(&whole), std::fs::remove_file(&cut));
    }

    #[test]
    fn other_files_are_refused() {
        let path = tmp("other");
        std::fs::write(&path, vec![7u8; 600]).unwrap();
        assert_eq!(Gsd::open(&path).unwrap_err().kind(), io::ErrorKind::InvalidData);
        let _ = std::fs::remove_file(&path);
    }

    #[test]
    fn the_cylinder_lies_along_body_x() {
        let s = cylinder_shape(10.0, 2.0);
        assert!(s.starts_with("{\"type\":\"ConvexPolyhedron\""));
        assert!(s.contains("[-5.000000,2.000000,0.000000]") && s.contains("[5.000000,2.000000,0.000000]"));
        assert_eq!(s.matches('[').count(), 2 * CYLINDER_SIDES + 1);
    }
}
