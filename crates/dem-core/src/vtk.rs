//! Frames for ParaView: VTK XML PolyData (`.vtp`, arrays inline and
//! base64-encoded) built array by array, `.pvd` collections that give each
//! frame its time, and the frames of any [`Simulation`]: its elements as
//! points with the fields a cylinder glyph needs, and its bonds as lines.

use std::fmt::Write as _;

use crate::{body_x_axis, Simulation, Vec3};

/// One PolyData piece: points, optional vertices or lines, and arrays
/// attached to the whole frame (field data), the points or the cells.
#[derive(Clone, Debug, Default)]
pub struct PolyData {
    points: Vec<Vec3>,
    verts: bool,
    lines: Vec<Vec<u32>>,
    field: String,
    point: String,
    cell: String,
    point_vectors: Option<String>,
    cell_scalars: Option<String>,
    /// Name, VTK type and components of each point array, in order (for
    /// the parallel file that lists pieces).
    point_arrays: Vec<(String, &'static str, usize)>,
    /// Name and VTK type of each cell array, in order.
    cell_arrays: Vec<(String, &'static str)>,
}

impl PolyData {
    /// A piece whose points are `points` (Å), each drawn as a vertex.
    pub fn vertices(points: &[Vec3]) -> Self {
        Self { points: points.to_vec(), verts: true, ..Self::default() }
    }

    /// A piece whose cells are the lines `lines` between `points` (Å).
    pub fn lines(points: &[Vec3], lines: Vec<(u32, u32)>) -> Self {
        Self { points: points.to_vec(), lines: lines.into_iter().map(|(i, j)| vec![i, j]).collect(), ..Self::default() }
    }

    /// A piece whose cells are polylines through `points` (Å), each given
    /// by its point indices in order.
    pub fn polylines(points: Vec<Vec3>, lines: Vec<Vec<u32>>) -> Self {
        Self { points, lines, ..Self::default() }
    }

    /// Adds a one-value field array (VTK wants its tuple count).
    pub fn field_f64(&mut self, name: &str, value: f64) -> &mut Self {
        self.field += &tuple(f64s(name, 1, [value].into_iter()));
        self
    }

    /// Adds a one-value integer field array.
    pub fn field_i64(&mut self, name: &str, value: i64) -> &mut Self {
        self.field += &tuple(i64s(name, [value].into_iter()));
        self
    }

    /// Adds a point array of `components` values per point; the first
    /// 3-component point array is the piece's default vectors.
    pub fn point_f64s(&mut self, name: &str, components: usize, v: impl Iterator<Item = f64>) -> &mut Self {
        if components == 3 && self.point_vectors.is_none() {
            self.point_vectors = Some(name.to_string());
        }
        self.point += &f64s(name, components, v);
        self.point_arrays.push((name.to_string(), "Float64", components));
        self
    }

    /// Adds a point array of 3-vectors.
    pub fn point_vec3s<'a>(&mut self, name: &str, v: impl Iterator<Item = &'a Vec3>) -> &mut Self {
        self.point_f64s(name, 3, v.flat_map(|p| [p.x, p.y, p.z]))
    }

    /// Adds an integer point array.
    pub fn point_i32s(&mut self, name: &str, v: impl Iterator<Item = i32>) -> &mut Self {
        self.point += &i32s(name, v);
        self.point_arrays.push((name.to_string(), "Int32", 1));
        self
    }

    /// Adds a cell array (one value per line); the first is the piece's
    /// default scalars.
    pub fn cell_f64s(&mut self, name: &str, v: impl Iterator<Item = f64>) -> &mut Self {
        self.cell_scalars.get_or_insert_with(|| name.to_string());
        self.cell += &f64s(name, 1, v);
        self.cell_arrays.push((name.to_string(), "Float64"));
        self
    }

    /// Adds an integer cell array.
    pub fn cell_i32s(&mut self, name: &str, v: impl Iterator<Item = i32>) -> &mut Self {
        self.cell_scalars.get_or_insert_with(|| name.to_string());
        self.cell += &i32s(name, v);
        self.cell_arrays.push((name.to_string(), "Int32"));
        self
    }

    /// The piece as a `.vtp` file.
    pub fn to_vtp(&self) -> String {
        let (n, m) = (self.points.len(), self.lines.len());
        let nv = if self.verts { n } else { 0 };
        let mut s = String::from("<?xml version=\"1.0\"?>\n<VTKFile type=\"PolyData\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\">\n<PolyData>\n");
        if !self.field.is_empty() {
            let _ = write!(s, "<FieldData>\n{}</FieldData>\n", self.field);
        }
        let _ = writeln!(s, "<Piece NumberOfPoints=\"{n}\" NumberOfVerts=\"{nv}\" NumberOfLines=\"{m}\" NumberOfStrips=\"0\" NumberOfPolys=\"0\">");
        let _ = write!(
            s,
            "<Points>\n{}</Points>\n",
            f64s("position_A", 3, self.points.iter().flat_map(|p| [p.x, p.y, p.z]))
        );
        if self.verts {
            let _ =
                write!(s, "<Verts>\n{}{}</Verts>\n", i64s("connectivity", 0..n as i64), i64s("offsets", 1..=n as i64));
        }
        if !self.lines.is_empty() {
            let _ = write!(
                s,
                "<Lines>\n{}{}</Lines>\n",
                i64s("connectivity", self.lines.iter().flatten().map(|&i| i64::from(i))),
                i64s(
                    "offsets",
                    self.lines.iter().scan(0i64, |end, l| {
                        *end += l.len() as i64;
                        Some(*end)
                    })
                )
            );
        }
        if !self.point.is_empty() {
            let v = self.point_vectors.as_ref().map_or(String::new(), |v| format!(" Vectors=\"{v}\""));
            let _ = write!(s, "<PointData{v}>\n{}</PointData>\n", self.point);
        }
        if !self.cell.is_empty() {
            let c = self.cell_scalars.as_ref().map_or(String::new(), |c| format!(" Scalars=\"{c}\""));
            let _ = write!(s, "<CellData{c}>\n{}</CellData>\n", self.cell);
        }
        s += "</Piece>\n</PolyData>\n</VTKFile>\n";
        s
    }
}

/// The `.pvtp` file that makes the `.vtp` files `pieces` (names relative
/// to it) one dataset, with the point and cell arrays of `like`, a piece of them:
/// ParaView and VTK's readers load the pieces together.
pub fn parallel_file(like: &PolyData, pieces: &[String]) -> String {
    let mut s = String::from("<?xml version=\"1.0\"?>\n<VTKFile type=\"PPolyData\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\">\n<PPolyData GhostLevel=\"0\">\n");
    let v = like.point_vectors.as_ref().map_or(String::new(), |v| format!(" Vectors=\"{v}\""));
    let _ = writeln!(s, "<PPointData{v}>");
    for (name, ty, c) in &like.point_arrays {
        let _ = writeln!(s, "<PDataArray type=\"{ty}\" Name=\"{name}\" NumberOfComponents=\"{c}\"/>");
    }
    s += "</PPointData>\n";
    if !like.cell_arrays.is_empty() {
        let c = like.cell_scalars.as_ref().map_or(String::new(), |c| format!(" Scalars=\"{c}\""));
        let _ = writeln!(s, "<PCellData{c}>");
        for (name, ty) in &like.cell_arrays {
            let _ = writeln!(s, "<PDataArray type=\"{ty}\" Name=\"{name}\" NumberOfComponents=\"1\"/>");
        }
        s += "</PCellData>\n";
    }
    s += "<PPoints>\n<PDataArray type=\"Float64\" Name=\"position_A\" NumberOfComponents=\"3\"/>\n</PPoints>\n";
    for p in pieces {
        let _ = writeln!(s, "<Piece Source=\"{p}\"/>");
    }
    s += "</PPolyData>\n</VTKFile>\n";
    s
}

/// A `.pvd` collection listing `frames` as (time, file name relative to
/// the collection), in the order given.
pub fn collection<'a>(frames: impl Iterator<Item = (f64, &'a str)>) -> String {
    let mut s = String::from("<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"1.0\" byte_order=\"LittleEndian\">\n<Collection>\n");
    for (time, file) in frames {
        let _ = writeln!(s, "<DataSet timestep=\"{time}\" group=\"\" part=\"0\" file=\"{file}\"/>");
    }
    s += "</Collection>\n</VTKFile>\n";
    s
}

/// The elements of `sim` as vertices with what a cylinder glyph needs —
/// `axis` (unit, world: body x), `length_A` and `radius_A` (every element
/// the same, Å) — and `velocity_A_per_fs`, `angular_velocity_rad_per_fs`
/// and `tag` (the index of each element's tag); field data `TimeValue`
/// (ps, `time_ps`) and `step`. Add arrays to it before writing.
pub fn elements_frame(sim: &Simulation, length_a: f64, radius_a: f64, time_ps: f64) -> PolyData {
    let view = sim.view();
    let ids: Vec<usize> = (0..view.elements.len()).collect();
    elements_piece(view.elements, &ids, (length_a, radius_a), (time_ps, sim.step))
}

/// [`elements_frame`] of the elements `ids` of `el` (one rank's piece of
/// a frame): cylinders of `(length, radius)` (Å), at `(time, step)` (ps).
pub fn elements_piece(
    el: &crate::Elements,
    ids: &[usize],
    (length_a, radius_a): (f64, f64),
    (time_ps, step): (f64, u64),
) -> PolyData {
    let n = ids.len();
    let pos: Vec<Vec3> = ids.iter().map(|&i| el.pos[i]).collect();
    let axes: Vec<Vec3> = ids.iter().map(|&i| body_x_axis(&el.orient[i])).collect();
    let mut f = PolyData::vertices(&pos);
    f.field_f64("TimeValue", time_ps).field_i64("step", step as i64);
    f.point_vec3s("axis", axes.iter())
        .point_f64s("length_A", 1, std::iter::repeat_n(length_a, n))
        .point_f64s("radius_A", 1, std::iter::repeat_n(radius_a, n))
        .point_vec3s("velocity_A_per_fs", ids.iter().map(|&i| &el.vel[i]))
        .point_vec3s("angular_velocity_rad_per_fs", ids.iter().map(|&i| &el.omega[i]))
        .point_i32s("tag", ids.iter().map(|&i| i32::from(el.tag[i])));
    f
}

/// Every intact bond of every bond set of `sim` as a line, with cell array
/// `set` (the set's index); field data `TimeValue` (ps) and `step`.
pub fn bonds_frame(sim: &Simulation, time_ps: f64) -> PolyData {
    let view = sim.view();
    let mut lines = Vec::new();
    let mut set = Vec::new();
    for k in 0..sim.bond_set_count() {
        let pairs = view.bond_set(k).pairs();
        lines.extend_from_slice(pairs);
        set.extend(std::iter::repeat_n(k as i32, pairs.len()));
    }
    let mut f = PolyData::lines(&view.elements.pos, lines);
    f.field_f64("TimeValue", time_ps).field_i64("step", sim.step as i64);
    f.cell_i32s("set", set.into_iter());
    f
}

/// The elements of `sim` as CSV, one line per element: id, tag, position
/// (Å), axis (unit), velocity (Å/fs).
pub fn elements_csv(sim: &Simulation) -> String {
    let view = sim.view();
    let el = view.elements;
    let mut s = String::from("id,tag,x_A,y_A,z_A,axis_x,axis_y,axis_z,vx_A_per_fs,vy_A_per_fs,vz_A_per_fs\n");
    for i in 0..el.len() {
        let (p, a, v) = (el.pos[i], body_x_axis(&el.orient[i]), el.vel[i]);
        let _ = writeln!(
            s,
            "{i},{},{:.6},{:.6},{:.6},{:.9},{:.9},{:.9},{:.6e},{:.6e},{:.6e}",
            el.tag[i], p.x, p.y, p.z, a.x, a.y, a.z, v.x, v.y, v.z
        );
    }
    s
}

fn tuple(a: String) -> String {
    a.replacen(" NumberOfComponents=", " NumberOfTuples=\"1\" NumberOfComponents=", 1)
}

/// One inline binary array: base64 of its byte count (UInt64) and its
/// little-endian values.
fn data_array(name: &str, vtk_type: &str, components: usize, bytes: &[u8]) -> String {
    let mut raw = (bytes.len() as u64).to_le_bytes().to_vec();
    raw.extend_from_slice(bytes);
    format!(
        "<DataArray type=\"{vtk_type}\" Name=\"{name}\" NumberOfComponents=\"{components}\" format=\"binary\">{}</DataArray>\n",
        base64(&raw)
    )
}

fn f64s(name: &str, components: usize, v: impl Iterator<Item = f64>) -> String {
    let bytes: Vec<u8> = v.flat_map(f64::to_le_bytes).collect();
    data_array(name, "Float64", components, &bytes)
}

fn i32s(name: &str, v: impl Iterator<Item = i32>) -> String {
    let bytes: Vec<u8> = v.flat_map(i32::to_le_bytes).collect();
    data_array(name, "Int32", 1, &bytes)
}

fn i64s(name: &str, v: impl Iterator<Item = i64>) -> String {
    let bytes: Vec<u8> = v.flat_map(i64::to_le_bytes).collect();
    data_array(name, "Int64", 1, &bytes)
}

/// Standard base64 with padding.
pub fn base64(bytes: &[u8]) -> String {
    const ABC: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut out = String::with_capacity(bytes.len().div_ceil(3) * 4);
    for c in bytes.chunks(3) {
        let n =
            (u32::from(c[0]) << 16) | (u32::from(*c.get(1).unwrap_or(&0)) << 8) | u32::from(*c.get(2).unwrap_or(&0));
        for k in 0..4 {
            if k <= c.len() {
                out.push(ABC[((n >> (18 - 6 * k)) & 63) as usize] as char);
            } else {
                out.push('=');
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn base64_matches_the_standard_alphabet_and_padding() {
        assert_eq!(base64(b""), "");
        assert_eq!(base64(b"f"), "Zg==");
        assert_eq!(base64(b"fo"), "Zm8=");
        assert_eq!(base64(b"foo"), "Zm9v");
        assert_eq!(base64(b"foobar"), "Zm9vYmFy");
        assert_eq!(base64(&[0xff, 0xfe, 0x00]), "//4A");
    }

    #[test]
    fn a_piece_counts_its_points_vertices_and_lines() {
        let p = [Vec3::zeros(), Vec3::x(), Vec3::y()];
        let v = PolyData::vertices(&p).to_vtp();
        assert!(v.contains("NumberOfPoints=\"3\" NumberOfVerts=\"3\" NumberOfLines=\"0\""), "{v}");
        let l = PolyData::lines(&p, vec![(0, 1), (1, 2)]).to_vtp();
        assert!(l.contains("NumberOfVerts=\"0\" NumberOfLines=\"2\"") && l.contains("<Lines>"), "{l}");
    }
}
