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
        let names = old.names.clone();
        for frame in 0..keep {
            let mut f = Frame::default();
            // In name-id order, so the new file numbers the names alike.
            for n in &names {
                if let Some(c) = old.read(frame, n)? {
                    f.chunks.push(c);
                }
            }
            new.append(&f)?;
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

    /// Appends `frame`: its data at the end of the file, then its index
    /// entries (sorted by name id, as the format asks), which make it count.
    pub fn append(&mut self, frame: &Frame) -> io::Result<()> {
        let number = self.frames();
        let mut chunks: Vec<(u16, &Chunk)> = Vec::with_capacity(frame.chunks.len());
        for c in &frame.chunks {
            chunks.push((self.name_id(&c.name)?, c));
        }
        chunks.sort_by_key(|c| c.0);
        let mut at = self.file.seek(SeekFrom::End(0))?;
        let mut entries = Vec::with_capacity(chunks.len());
        let mut data = Vec::new();
        for (id, c) in chunks {
            entries.push(Entry { frame: number, n: c.n, location: at, m: c.m, id, kind: c.kind as u8 });
            data.extend_from_slice(&c.bytes);
            at += c.bytes.len() as u64;
        }
        self.file.write_all(&data)?;
        if (self.index.len() + entries.len()) as u64 >= self.index_entries {
            self.grow_index(self.index.len() + entries.len())?;
        }
        let raw: Vec<u8> = entries.iter().flat_map(|e| e.to_bytes()).collect();
        self.file.seek(SeekFrom::Start(self.index_location + self.index.len() as u64 * ENTRY_BYTES))?;
        self.file.write_all(&raw)?;
        self.index.extend(entries);
        Ok(())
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

/// What a frame of a simulation's elements needs beyond the simulation:
/// the particle types (names, one id per element), the drawn cylinder and
/// the bonds to draw (type names, one type and element pair per bond).
#[derive(Clone, Debug, Default)]
pub struct Topology {
    /// Particle type names.
    pub types: Vec<String>,
    /// Type of each element.
    pub typeid: Vec<u32>,
    /// Element length and radius, Å, drawn as a cylinder along the axis.
    pub length_a: f64,
    /// Element radius, Å.
    pub radius_a: f64,
    /// Bond type names.
    pub bond_types: Vec<String>,
    /// Type of each bond.
    pub bond_typeid: Vec<u32>,
    /// Element pairs of the bonds.
    pub bonds: Vec<(u32, u32)>,
}

/// A `hoomd` frame of `sim`: step, a box enclosing every element about the
/// origin (the format's boxes are centred and periodic, so it is twice the
/// farthest element's reach, and no bond crosses it), the particles with
/// `top`'s types and cylinder shape, position (Å), orientation (w, x, y, z;
/// body x is the element axis), velocity (Å/fs), and `top`'s bonds.
/// Values are stored as 32-bit floats, as the schema asks. Add
/// `log/particles/…` and `log/bonds/…` arrays to it before appending.
pub fn elements_frame(sim: &Simulation, top: &Topology) -> Frame {
    let view = sim.view();
    let el = view.elements;
    let reach = top.length_a + top.radius_a;
    let half = el.pos.iter().fold(Vec3::repeat(1.0), |m, p| m.sup(&p.abs())).add_scalar(reach);
    let mut f = Frame::default();
    f.u64s("configuration/step", 1, [sim.step])
        .u8s("configuration/dimensions", 1, [3])
        .f32s("configuration/box", 1, [2.0 * half.x, 2.0 * half.y, 2.0 * half.z, 0.0, 0.0, 0.0].map(|v| v as f32))
        .u32s("particles/N", 1, [el.len() as u32])
        .strings("particles/types", &top.types)
        .strings("particles/type_shapes", &vec![cylinder_shape(top.length_a, top.radius_a); top.types.len()])
        .u32s("particles/typeid", 1, top.typeid.iter().copied())
        .f32s("particles/position", 3, el.pos.iter().flat_map(|p| [p.x, p.y, p.z]).map(|v| v as f32))
        .f32s(
            "particles/orientation",
            4,
            el.orient
                .iter()
                .flat_map(|q| {
                    let q = q.quaternion();
                    [q.w, q.i, q.j, q.k]
                })
                .map(|v| v as f32),
        )
        .f32s("particles/velocity", 3, el.vel.iter().flat_map(|v| [v.x, v.y, v.z]).map(|v| v as f32))
        .u32s("bonds/N", 1, [top.bonds.len() as u32])
        .strings("bonds/types", &top.bond_types)
        .u32s("bonds/typeid", 1, top.bond_typeid.iter().copied())
        .u32s("bonds/group", 2, top.bonds.iter().flat_map(|&(i, j)| [i, j]));
    f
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
