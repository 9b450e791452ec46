//! Readers for gmsh `.msh` meshes, producing a [`MeshSource`].
//!
//! [`read_msh`] detects the format version from the `$MeshFormat` header:
//! * MSH 4.1, ASCII or binary, is parsed by the `mshio` crate (module `v4`); `mshio` skips
//!   `$PhysicalNames`, which this module parses itself (that section is text even in binary
//!   files);
//! * MSH 2.2 (and the identical 2.0/2.1 layouts), ASCII or binary, is parsed by a small
//!   reader of our own (module `v2`).
//!
//! What is taken from the file:
//! * cells: the 3-node triangles (gmsh element type 2), whatever physical group they are in;
//! * boundary segments: the 2-node lines (type 1) that belong to a physical group; the
//!   segment's tag is the group's name from `$PhysicalNames` (or its number as a string when
//!   it has no name). Lines in no physical group are ignored, as are points (type 15).
//!   A line in several physical groups takes the first one listed;
//! * every other element type (quadrangles, second-order elements, volumes) is an error:
//!   only 3-node triangles are supported.
//!
//! Every error names the file and where the problem is: the line number in ASCII files,
//! the byte offset in binary files, or the element tag. Malformed input never panics
//! (`mshio` is run under [`std::panic::catch_unwind`] because it may panic on garbage).
//!
//! [`load_mesh`] chains [`read_msh`], the cache-friendly cell order of [`crate::mesh_order`]
//! and [`Mesh::build`]; [`mesh_info`] formats the summary
//! printed by `lahar mesh-info FILE`.

use std::collections::HashMap;
use std::fmt;
use std::path::Path;

use thiserror::Error;

use crate::mesh::{BuildReport, Mesh, MeshError, MeshSource};
use crate::mesh_order::CellOrder;

mod info;
mod v2;
mod v4;

pub use info::mesh_info;

/// Where in a file a problem was found.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Location {
    /// 1-based line number (ASCII files).
    Line(usize),
    /// Byte offset from the start of the file (binary files).
    Byte(usize),
    /// Not known (data already decoded, e.g. by `mshio`); the message names the element.
    NotTracked,
}

impl fmt::Display for Location {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Location::Line(n) => write!(f, ", line {n}"),
            Location::Byte(b) => write!(f, ", byte offset {b}"),
            Location::NotTracked => Ok(()),
        }
    }
}

/// Why a gmsh file could not be read. Every variant names the file; `at` is printed right
/// after the file name (`"mesh.msh, line 12: ..."`).
#[derive(Debug, Error)]
pub enum GmshError {
    /// The file could not be opened or read.
    #[error("{file}: cannot read the mesh file: {source}")]
    Io {
        /// mesh file
        file: String,
        /// the underlying error
        source: std::io::Error,
    },
    /// The file does not start with a `$MeshFormat` section.
    #[error("{file}: not a gmsh mesh file: expected `$MeshFormat` on line 1, found {found}")]
    NotGmsh {
        /// mesh file
        file: String,
        /// what the first line holds
        found: String,
    },
    /// The MSH version is not one this reader handles.
    #[error("{file}{at}: MSH format version {version} is not supported; expected 4.1 or 2.2 (convert with `gmsh FILE -save -format msh41`)")]
    UnsupportedVersion {
        /// mesh file
        file: String,
        /// location of the version line
        at: Location,
        /// the version as written in the file
        version: String,
    },
    /// A feature of the format that the reader does not handle (e.g. 4-byte floats).
    #[error("{file}{at}: unsupported MSH feature: {what}")]
    Unsupported {
        /// mesh file
        file: String,
        /// location
        at: Location,
        /// what is not supported
        what: String,
    },
    /// The file ends in the middle of a section.
    #[error("{file}{at}: the file ends unexpectedly (truncated?); expected {expected}")]
    Truncated {
        /// mesh file
        file: String,
        /// where the missing data should start
        at: Location,
        /// what was expected there
        expected: String,
    },
    /// Something other than what the format prescribes.
    #[error("{file}{at}: expected {expected}, found {found}")]
    Malformed {
        /// mesh file
        file: String,
        /// location
        at: Location,
        /// what the format prescribes there
        expected: String,
        /// what the file holds
        found: String,
    },
    /// An element references a node tag that is not in `$Nodes`.
    #[error(
        "{file}{at}: element {element} references node {node}, which is not in the $Nodes section"
    )]
    UnknownNode {
        /// mesh file
        file: String,
        /// location of the element
        at: Location,
        /// element tag
        element: u64,
        /// node tag
        node: u64,
    },
    /// An element type other than 3-node triangles, 2-node lines and points.
    #[error("{file}{at}: element {element} is a {name} (gmsh element type {element_type}); only 3-node triangles are supported (plus 2-node boundary lines and points, which are ignored); re-mesh with Mesh.ElementOrder = 1 and without recombination")]
    UnsupportedElement {
        /// mesh file
        file: String,
        /// location of the element
        at: Location,
        /// element tag
        element: u64,
        /// gmsh element type number
        element_type: i64,
        /// human-readable name of the type
        name: String,
    },
    /// `mshio` rejected the MSH 4.1 data.
    #[error("{file}{at}: invalid MSH 4.1 data in {context}: {problem}")]
    Msh41 {
        /// mesh file
        file: String,
        /// location of the problem
        at: Location,
        /// which part of the file was being read
        context: String,
        /// what was wrong
        problem: String,
    },
    /// `mshio` panicked (it does on some kinds of garbage).
    #[error(
        "{file}: the MSH 4.1 parser failed on malformed data (the file is corrupt or truncated)"
    )]
    ParserPanic {
        /// mesh file
        file: String,
    },
}

/// Error of [`load_mesh`]: reading the file or building the geometry. Both name the file.
#[derive(Debug, Error)]
pub enum LoadMeshError {
    /// The file could not be read.
    #[error(transparent)]
    Read(#[from] GmshError),
    /// The geometry could not be built (degenerate or non-manifold triangles, no triangles).
    #[error(transparent)]
    Build(#[from] MeshError),
}

/// Read a gmsh mesh file (MSH 4.1 or 2.2, ASCII or binary).
pub fn read_msh(path: &Path) -> Result<MeshSource, GmshError> {
    let file = path.display().to_string();
    let bytes = std::fs::read(path).map_err(|source| GmshError::Io {
        file: file.clone(),
        source,
    })?;
    parse_msh(&bytes, &file)
}

/// Parse the bytes of a gmsh mesh file; `name` is used as the file name in messages and as
/// [`MeshSource::origin_name`].
pub fn parse_msh(bytes: &[u8], name: &str) -> Result<MeshSource, GmshError> {
    let mut cur = Cursor::new(bytes, name);
    let result = parse_header(&mut cur).and_then(|header| match header.version {
        (4, 1) => v4::parse(bytes, name, &header, cur),
        (2, 0..=2) => v2::parse(name, &header, cur),
        _ => unsupported_version(name, &header),
    });
    result.map_err(|e| truncation_if_cut(bytes, e))
}

/// Start offset and 1-based number of the last non-blank line.
fn last_line(bytes: &[u8]) -> (usize, usize) {
    let body = bytes.trim_ascii_end();
    let start = body.iter().rposition(|&b| b == b'\n').map_or(0, |i| i + 1);
    let number = 1 + body[..start].iter().filter(|&&b| b == b'\n').count();
    (start, number)
}

/// Does the file end with a complete `$End<Name>` line closing a `$<Name>` section, as a
/// complete mesh file does? (Checked on the text only; a cut file almost never passes.)
fn ends_complete(bytes: &[u8]) -> bool {
    let (start, _) = last_line(bytes);
    let last = bytes.trim_ascii_end()[start..].trim_ascii();
    let Some(name) = last.strip_prefix(b"$End").filter(|n| !n.is_empty()) else {
        return false;
    };
    let mut opening = Vec::with_capacity(name.len() + 2);
    opening.push(b'$');
    opening.extend_from_slice(name);
    bytes[..start]
        .split(|&b| b == b'\n')
        .any(|l| l.trim_ascii() == opening.as_slice())
}

/// A "malformed" last line of a file that is cut short is reported as a truncation.
fn truncation_if_cut(bytes: &[u8], e: GmshError) -> GmshError {
    match e {
        GmshError::Malformed {
            file,
            at,
            expected,
            found,
        } if !ends_complete(bytes) => {
            let (start, number) = last_line(bytes);
            let on_last_line = match at {
                Location::Line(n) => n >= number,
                Location::Byte(b) => b >= start,
                Location::NotTracked => false,
            };
            if on_last_line {
                GmshError::Truncated {
                    file,
                    at,
                    expected: format!("{expected} (found only {found})"),
                }
            } else {
                GmshError::Malformed {
                    file,
                    at,
                    expected,
                    found,
                }
            }
        }
        e => e,
    }
}

fn unsupported_version(name: &str, header: &Header) -> Result<MeshSource, GmshError> {
    Err(GmshError::UnsupportedVersion {
        file: name.to_string(),
        at: header.version_at,
        version: header.version_text.clone(),
    })
}

/// Read a gmsh file and build its finite-volume geometry, cells renumbered along the
/// Hilbert curve of their centroids ([`CellOrder::Hilbert`], cache-friendly for the solvers;
/// each cell keeps its element tag in [`Mesh::element_tag`]).
pub fn load_mesh(path: &Path) -> Result<(Mesh, BuildReport), LoadMeshError> {
    load_mesh_in_order(path, CellOrder::Hilbert)
}

/// [`load_mesh`] with the cells numbered in the given order.
pub fn load_mesh_in_order(
    path: &Path,
    order: CellOrder,
) -> Result<(Mesh, BuildReport), LoadMeshError> {
    let src = order.apply(read_msh(path)?);
    Ok(Mesh::build(&src)?)
}

/// The `$MeshFormat` header.
#[derive(Debug, Clone)]
struct Header {
    /// (major, minor) version.
    version: (u32, u32),
    /// The version as written.
    version_text: String,
    /// Where the version line is.
    version_at: Location,
    /// Binary (file-type 1) or ASCII (0).
    binary: bool,
    /// Byte order of binary data.
    little_endian: bool,
}

/// Parse `$MeshFormat ... $EndMeshFormat`, leaving the cursor after it.
fn parse_header(cur: &mut Cursor) -> Result<Header, GmshError> {
    let first = loop {
        match cur.next_line() {
            None => {
                return Err(GmshError::NotGmsh {
                    file: cur.file.to_string(),
                    found: "an empty file".into(),
                })
            }
            Some(l) if l.iter().all(u8::is_ascii_whitespace) => continue,
            Some(l) => break l,
        }
    };
    let first_text = String::from_utf8_lossy(first);
    let first_text = first_text.trim_start_matches('\u{feff}').trim();
    if first_text != "$MeshFormat" {
        return Err(GmshError::NotGmsh {
            file: cur.file.to_string(),
            found: quote_found(first),
        });
    }
    let (at, line) = cur.text_line("the format line `version file-type data-size`")?;
    let mut toks = line.split_ascii_whitespace();
    let version_text = toks.next().unwrap_or("").to_string();
    let version = parse_version(&version_text).ok_or_else(|| GmshError::Malformed {
        file: cur.file.to_string(),
        at,
        expected: "a version number like 4.1 or 2.2".into(),
        found: quote_found(line.as_bytes()),
    })?;
    let supported = version == (4, 1) || (version.0 == 2 && version.1 <= 2);
    if !supported {
        return Err(GmshError::UnsupportedVersion {
            file: cur.file.to_string(),
            at,
            version: version_text,
        });
    }
    let file_type: i64 = parse_token(
        toks.next(),
        cur.file,
        at,
        "file-type 0 (ASCII) or 1 (binary)",
    )?;
    let data_size: i64 = parse_token(toks.next(), cur.file, at, "data-size 8")?;
    if file_type != 0 && file_type != 1 {
        return Err(cur.malformed(
            at,
            "file-type 0 (ASCII) or 1 (binary)",
            &file_type.to_string(),
        ));
    }
    if data_size != 8 {
        return Err(GmshError::Unsupported {
            file: cur.file.to_string(),
            at,
            what: format!("data-size {data_size}; only 8-byte floating-point values are supported"),
        });
    }
    let binary = file_type == 1;
    let mut little_endian = true;
    if binary {
        cur.binary = true;
        let at = cur.at();
        let one = cur.take(4, "the binary integer 1 (byte-order mark)")?;
        let one: [u8; 4] = [one[0], one[1], one[2], one[3]];
        if i32::from_le_bytes(one) == 1 {
            little_endian = true;
        } else if i32::from_be_bytes(one) == 1 {
            little_endian = false;
        } else {
            return Err(cur.malformed(
                at,
                "the binary integer 1 (byte-order mark)",
                &format!("bytes {one:02x?}"),
            ));
        }
    }
    cur.expect_end("$EndMeshFormat")?;
    Ok(Header {
        version,
        version_text,
        version_at: at,
        binary,
        little_endian,
    })
}

fn parse_version(s: &str) -> Option<(u32, u32)> {
    let (major, minor) = s.split_once('.')?;
    Some((major.parse().ok()?, minor.parse().ok()?))
}

/// Physical-group names by (dimension, tag).
type PhysicalNames = HashMap<(i32, i64), String>;

/// Parse the body of `$PhysicalNames` (the cursor is after the section header) up to and
/// including `$EndPhysicalNames`. Lines are `dim tag "name"`.
fn parse_physical_names(cur: &mut Cursor) -> Result<PhysicalNames, GmshError> {
    let (at, line) = cur.text_line("the number of physical names")?;
    let n: usize = parse_token(
        line.split_ascii_whitespace().next(),
        cur.file,
        at,
        "the number of physical names",
    )?;
    let mut names = PhysicalNames::new();
    for _ in 0..n {
        let what = "a physical name `dimension tag \"name\"`";
        let (at, line) = cur.text_line(what)?;
        let line = line.trim();
        let (dim, rest) = line.split_once(char::is_whitespace).unwrap_or((line, ""));
        let rest = rest.trim_start();
        let (tag, name) = rest.split_once(char::is_whitespace).unwrap_or((rest, ""));
        let dim: i32 = parse_token(Some(dim), cur.file, at, what)?;
        let tag: i64 = parse_token(Some(tag), cur.file, at, what)?;
        let name = name.trim();
        let name = name
            .strip_prefix('"')
            .and_then(|s| s.strip_suffix('"'))
            .unwrap_or(name);
        if !name.is_empty() {
            names.insert((dim, tag), name.to_string());
        }
    }
    cur.expect_end("$EndPhysicalNames")?;
    Ok(names)
}

/// The boundary tag of a line in physical group `tag`: its name, or the number as text.
fn line_group_name(names: &PhysicalNames, tag: i64) -> String {
    names
        .get(&(1, tag))
        .cloned()
        .unwrap_or_else(|| tag.to_string())
}

/// Human-readable name of a gmsh element type.
pub fn element_type_name(element_type: i64) -> String {
    let name = match element_type {
        1 => "2-node line",
        2 => "3-node triangle",
        3 => "4-node quadrangle",
        4 => "4-node tetrahedron",
        5 => "8-node hexahedron",
        6 => "6-node prism",
        7 => "5-node pyramid",
        8 => "3-node second-order line",
        9 => "6-node second-order triangle",
        10 => "9-node second-order quadrangle",
        11 => "10-node second-order tetrahedron",
        12 => "27-node second-order hexahedron",
        13 => "18-node second-order prism",
        14 => "14-node second-order pyramid",
        15 => "1-node point",
        16 => "8-node second-order quadrangle",
        17 => "20-node second-order hexahedron",
        18 => "15-node second-order prism",
        19 => "13-node second-order pyramid",
        20 => "9-node third-order incomplete triangle",
        21 => "10-node third-order triangle",
        22 => "12-node fourth-order incomplete triangle",
        23 => "15-node fourth-order triangle",
        24 => "15-node fifth-order incomplete triangle",
        25 => "21-node fifth-order triangle",
        26 => "4-node third-order line",
        27 => "5-node fourth-order line",
        28 => "6-node fifth-order line",
        29 => "20-node third-order tetrahedron",
        30 => "35-node fourth-order tetrahedron",
        31 => "56-node fifth-order tetrahedron",
        _ => return format!("element of type {element_type}"),
    };
    name.to_string()
}

/// Number of nodes of the element types that have a fixed count (needed to walk binary
/// MSH 2.2 element blocks).
fn element_node_count(element_type: i64) -> Option<usize> {
    Some(match element_type {
        1 => 2,
        2 => 3,
        3 => 4,
        4 => 4,
        5 => 8,
        6 => 6,
        7 => 5,
        8 => 3,
        9 => 6,
        10 => 9,
        11 => 10,
        12 => 27,
        13 => 18,
        14 => 14,
        15 => 1,
        16 => 8,
        17 => 20,
        18 => 15,
        19 => 13,
        20 => 9,
        21 => 10,
        22 => 12,
        23 => 15,
        24 => 15,
        25 => 21,
        26 => 4,
        27 => 5,
        28 => 6,
        29 => 20,
        30 => 35,
        31 => 56,
        _ => return None,
    })
}

/// A short printable excerpt of file content for error messages.
fn quote_found(bytes: &[u8]) -> String {
    const MAX: usize = 60;
    let text = String::from_utf8_lossy(&bytes[..bytes.len().min(MAX)]);
    let text: String = text
        .chars()
        .map(|c| if c.is_control() { '�' } else { c })
        .collect();
    if bytes.is_empty() {
        "an empty line".to_string()
    } else if bytes.len() > MAX {
        format!("`{text}…`")
    } else {
        format!("`{text}`")
    }
}

/// Parse one whitespace-separated token.
fn parse_token<T: std::str::FromStr>(
    tok: Option<&str>,
    file: &str,
    at: Location,
    expected: &str,
) -> Result<T, GmshError> {
    match tok {
        None => Err(GmshError::Malformed {
            file: file.to_string(),
            at,
            expected: expected.to_string(),
            found: "the end of the line".into(),
        }),
        Some(t) => t.parse().map_err(|_| GmshError::Malformed {
            file: file.to_string(),
            at,
            expected: expected.to_string(),
            found: quote_found(t.as_bytes()),
        }),
    }
}

/// Reading position in a mesh file: text lines and (in binary files) raw bytes.
struct Cursor<'a> {
    bytes: &'a [u8],
    pos: usize,
    /// 1-based number of the next line (meaningful in ASCII files).
    line: usize,
    /// Binary file: locations are byte offsets.
    binary: bool,
    file: &'a str,
}

impl<'a> Cursor<'a> {
    fn new(bytes: &'a [u8], file: &'a str) -> Self {
        Self {
            bytes,
            pos: 0,
            line: 1,
            binary: false,
            file,
        }
    }

    /// Location of the next thing to be read.
    fn at(&self) -> Location {
        if self.binary {
            Location::Byte(self.pos)
        } else {
            Location::Line(self.line)
        }
    }

    fn at_eof(&self) -> bool {
        self.pos >= self.bytes.len()
    }

    /// The next raw line without its `\n` / `\r\n`, or `None` at the end of the file.
    fn next_line(&mut self) -> Option<&'a [u8]> {
        if self.at_eof() {
            return None;
        }
        let rest = &self.bytes[self.pos..];
        let (line, advance) = match rest.iter().position(|&b| b == b'\n') {
            Some(i) => (&rest[..i], i + 1),
            None => (rest, rest.len()),
        };
        self.pos += advance;
        self.line += 1;
        Some(line.strip_suffix(b"\r").unwrap_or(line))
    }

    /// The next line as text, with its location; end of file is a truncation error.
    fn text_line(&mut self, expected: &str) -> Result<(Location, &'a str), GmshError> {
        let at = self.at();
        let line = self
            .next_line()
            .ok_or_else(|| self.truncated(at, expected))?;
        let text = std::str::from_utf8(line)
            .map_err(|_| self.malformed(at, expected, &quote_found(line)))?;
        Ok((at, text))
    }

    /// Skip blank lines (e.g. the newline ending binary data), then require `end`.
    fn expect_end(&mut self, end: &str) -> Result<(), GmshError> {
        loop {
            let at = self.at();
            let expected = format!("`{end}`");
            let line = self
                .next_line()
                .ok_or_else(|| self.truncated(at, &expected))?;
            if line.iter().all(u8::is_ascii_whitespace) {
                continue;
            }
            if line.trim_ascii() == end.as_bytes() {
                return Ok(());
            }
            return Err(self.malformed(at, &expected, &quote_found(line)));
        }
    }

    /// Skip to the line after `$End<name>`.
    fn skip_section(&mut self, name: &str) -> Result<(), GmshError> {
        let end = format!("$End{name}");
        let at = self.at();
        while let Some(line) = self.next_line() {
            if line.trim_ascii() == end.as_bytes() {
                return Ok(());
            }
        }
        Err(self.truncated(at, &format!("`{end}` closing the section `${name}`")))
    }

    /// `n` raw bytes.
    fn take(&mut self, n: usize, expected: &str) -> Result<&'a [u8], GmshError> {
        if self.bytes.len() - self.pos < n {
            return Err(self.truncated(self.at(), expected));
        }
        let s = &self.bytes[self.pos..self.pos + n];
        self.pos += n;
        Ok(s)
    }

    fn truncated(&self, at: Location, expected: &str) -> GmshError {
        GmshError::Truncated {
            file: self.file.to_string(),
            at,
            expected: expected.to_string(),
        }
    }

    fn malformed(&self, at: Location, expected: &str, found: &str) -> GmshError {
        GmshError::Malformed {
            file: self.file.to_string(),
            at,
            expected: expected.to_string(),
            found: found.to_string(),
        }
    }
}

/// Decoder of the 4-byte integers and 8-byte floats of binary sections.
#[derive(Clone, Copy)]
struct Binary {
    little_endian: bool,
}

impl Binary {
    fn i32(self, b: &[u8]) -> i32 {
        let a = [b[0], b[1], b[2], b[3]];
        if self.little_endian {
            i32::from_le_bytes(a)
        } else {
            i32::from_be_bytes(a)
        }
    }
    fn f64(self, b: &[u8]) -> f64 {
        let a = [b[0], b[1], b[2], b[3], b[4], b[5], b[6], b[7]];
        if self.little_endian {
            f64::from_le_bytes(a)
        } else {
            f64::from_be_bytes(a)
        }
    }
}

/// Walk the sections after `$MeshFormat` with `on_section(name, cursor)`; the callback
/// either consumes the section up to its `$End` line (returning `true`) or leaves it to be
/// skipped (`false`).
fn for_each_section<'a>(
    cur: &mut Cursor<'a>,
    mut on_section: impl FnMut(&str, &mut Cursor<'a>) -> Result<bool, GmshError>,
) -> Result<(), GmshError> {
    loop {
        let at = cur.at();
        let Some(line) = cur.next_line() else {
            return Ok(());
        };
        let line_trim = line.trim_ascii();
        if line_trim.is_empty() {
            continue;
        }
        let name = match line_trim.strip_prefix(b"$") {
            Some(name) if !name.starts_with(b"End") && !name.is_empty() => name,
            _ => {
                return Err(cur.malformed(
                    at,
                    "a section header such as `$Nodes` or `$Elements`",
                    &quote_found(line),
                ))
            }
        };
        let Ok(name) = std::str::from_utf8(name) else {
            return Err(cur.malformed(at, "a section header such as `$Nodes`", &quote_found(line)));
        };
        if !on_section(name, cur)? {
            cur.skip_section(name)?;
        }
    }
}
